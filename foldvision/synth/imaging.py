"""How the camera sees a scene: one frozen object, turned into the renderer's options.

Physics (the sheet's shape, its motion) and imaging (scale, contrast, blur, noise) are kept
apart so that the same fold can be filmed by any camera.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .options import Camera, Distractors, Lighting, Noise, Table


@dataclass(frozen=True)
class Imaging:
    """Camera and lighting of a synthetic scene.

    ``thickness_px=None`` draws the sheet at its physical thickness (h / mm_per_px); a number
    overrides it (useful to test a thick band at a small scale). ``polarity`` is "dark" (a
    back-lit or dark sheet on a bright background) or "bright". Noise: shot noise at
    ``full_well`` electrons for full scale plus read noise ``noise_pct`` % of the contrast.
    ``exposure`` is the shutter-open fraction of the frame interval (motion blur).
    """

    size: tuple[int, int] = (720, 1280)
    mm_per_px: float = 0.2
    thickness_px: float | None = None
    polarity: str = "dark"
    background: float = 0.78
    contrast: float = 0.55
    table_intensity: float = 0.42
    table_texture: float = 0.015
    tilt_deg: float = 0.0
    psf_sigma_px: float = 0.7
    noise_pct: float = 1.0
    full_well: float | None = 20000.0
    gradient: float = 0.08
    vignetting: float = 0.08
    fibres: int = 0
    dust: int = 0
    shadow_depth: float = 0.0
    exposure: float = 0.5
    dtype: str = "uint8"
    channels: int = 1
    baseline_frac: float = 0.8   # row of the lower layer, as a fraction of the height

    def __post_init__(self):
        if self.polarity not in ("dark", "bright"):
            raise ValueError(f"Imaging.polarity must be 'dark' or 'bright', got {self.polarity!r}")
        if not (len(self.size) == 2 and all(int(v) >= 16 for v in self.size)):
            raise ValueError(f"Imaging.size must be (height, width) of at least 16 px, got {self.size!r}")
        if not self.mm_per_px > 0:
            raise ValueError(f"Imaging.mm_per_px must be positive, got {self.mm_per_px!r}")
        if self.dtype not in ("uint8", "uint16"):
            raise ValueError(f"Imaging.dtype must be 'uint8' or 'uint16', got {self.dtype!r}")
        if not 0 < self.exposure <= 1:
            raise ValueError(f"Imaging.exposure must lie in (0, 1], got {self.exposure!r}")

    @property
    def sheet_intensity(self) -> float:
        sign = -1.0 if self.polarity == "dark" else 1.0
        return float(np.clip(self.background + sign * self.contrast, 0.0, 1.0))

    def sheet_thickness_px(self, thickness_mm: float | None) -> float:
        if self.thickness_px is not None:
            return float(self.thickness_px)
        if thickness_mm is None:
            raise ValueError("the sheet's thickness is unknown: give Imaging.thickness_px "
                             "or the sheet's physical thickness")
        return float(thickness_mm / self.mm_per_px)

    def options(self, table_row: float | None) -> dict:
        """Keyword options for :func:`~foldvision.synth.render.render_frame`."""
        h, w = self.size
        table = None if table_row is None else Table(
            y_px=table_row, intensity=self.table_intensity, texture=self.table_texture)
        distract = None
        if self.fibres or self.dust or self.shadow_depth:
            distract = Distractors(fibres=self.fibres, dust=self.dust,
                                   shadow_depth=self.shadow_depth)
        return dict(
            size=(int(h), int(w)),
            lighting=Lighting(background=self.background, gradient=self.gradient,
                              vignetting=self.vignetting),
            table=table,
            camera=Camera(tilt_deg=self.tilt_deg, psf_sigma_px=self.psf_sigma_px),
            noise=Noise(full_well=self.full_well, read_pct=self.noise_pct,
                        contrast=self.contrast) if (self.noise_pct or self.full_well) else None,
            distractors=distract,
            dtype=np.uint8 if self.dtype == "uint8" else np.uint16,
            channels=self.channels,
        )

    def as_dict(self) -> dict:
        d = asdict(self)
        d["size"] = list(self.size)
        return {k: v for k, v in d.items() if v is not None}
