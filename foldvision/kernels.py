"""The per-frame kernel interface: what a measurement kernel returns to the pipeline.

Kernels take a grey float image (``io.to_gray_float``) and keyword options, never a Scene,
and return one of these frozen results in *pixels* (x = column, y = row, origin at the
centre of pixel (0, 0)). The pipeline calibrates to millimetres. Every field that a kernel
could not measure is NaN and ``status`` says why; a kernel never raises on a bad frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

NAN = float("nan")


@dataclass(frozen=True)
class Table:
    """The substrate line: the lower layer's centreline (from which heights are measured)."""

    row0: float            # its row at column 0
    slope: float           # d row / d column (tan of the tilt)
    thickness_px: float    # sheet thickness across the line
    blur_px: float         # Gaussian sigma of its edges
    polarity: int          # -1: sheet darker than the background, +1: brighter
    rms_px: float          # scatter of the per-column estimates about the line
    levels: tuple = (NAN, NAN, NAN)        # background, sheet, table grey levels (medians)
    layer_columns: tuple = (NAN, NAN)      # first and last column where the lower layer shows

    def height(self, xy: np.ndarray) -> np.ndarray:
        """Height above the line (px, positive up), perpendicular to it."""
        xy = np.asarray(xy, float)
        return (self.row0 + self.slope * xy[..., 0] - xy[..., 1]) / np.hypot(1.0, self.slope)

    def along(self, xy: np.ndarray) -> np.ndarray:
        """Position along the line (px), from the foot of the perpendicular at column 0."""
        xy = np.asarray(xy, float)
        return (xy[..., 0] + self.slope * (xy[..., 1] - self.row0)) / np.hypot(1.0, self.slope)

    def point(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The image point (x, y) at ``u`` along the line and ``v`` above it: the inverse of
        :meth:`along` and :meth:`height`."""
        c = 1.0 / np.hypot(1.0, self.slope)
        sc = self.slope * c                    # tangent (c, sc), normal (sc, -c)
        return np.stack([u * c + v * sc, self.row0 + u * sc + v * -c], -1)


@dataclass(frozen=True)
class FoldFrameResult:
    """One fold frame, measured. Lengths in px; ``*_err`` are one-sigma uncertainties."""

    status: str                      # "ok" or a short reason ("no_sheet", "no_table", ...)
    message: str
    table: Table | None = None
    centerline: np.ndarray | None = None   # (n, 2) x, y from lift-off to the end, sub-pixel
    s_px: np.ndarray | None = None         # arc length along it
    theta: np.ndarray | None = None        # tangent angle, radians, in the table frame
    kappa_per_px: np.ndarray | None = None
    H_px: float = NAN
    H_err: float = NAN
    b_px: float = NAN
    b_err: float = NAN
    delta_px: float = NAN
    delta_err: float = NAN
    area_px2: float = NAN
    area_err: float = NAN
    end_angle_deg: float = NAN
    dead_length_px: float = NAN
    liftoff_xy: tuple = (NAN, NAN)
    liftoff_err: float = NAN         # along the table
    touchdown_xy: tuple = (NAN, NAN)
    touchdown_err: float = NAN
    tip_xy: tuple = (NAN, NAN)
    contact_method: str = ""
    extras: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"
