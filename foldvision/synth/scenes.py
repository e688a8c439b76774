"""Whole synthetic scenes: a folder with scene.toml, frames, truth.csv (and centrelines).

Each builder takes the physics (material or l_eg, gaps, motion) and an :class:`Imaging`,
renders every frame from the theory's exact shapes, and commits the folder atomically
(:class:`~foldvision.synth.writer.SceneWriter`). Scene-level truth that a report must
recover (mu of a gap sweep, C of an unfolding clip) is written under ``[meta]`` of
scene.toml, which the pipeline carries along but never reads.
"""
from __future__ import annotations

import shlex
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from ..theory.material import elastogravity_length
from .fold_scenes import fold_for_gap, fold_layout, render_fold_frame, sweep_gaps
from .imaging import Imaging
from .simulated_motion import SimulatedUnfoldFrames, make_motion
from .unfold_scenes import UnfoldFrames, clip_times
from .writer import SceneWriter


@dataclass(frozen=True)
class Material:
    """A sheet's material and size (SI), from which l_eg follows."""

    youngs_modulus_Pa: float
    thickness_m: float
    density_kg_m3: float
    poisson_ratio: float = 0.3
    width_m: float = 0.06
    length_m: float | None = None

    @property
    def l_eg_mm(self) -> float:
        return 1e3 * elastogravity_length(self.youngs_modulus_Pa, self.thickness_m,
                                          self.density_kg_m3, self.poisson_ratio)

    def sheet_table(self) -> dict:
        d = {"youngs_modulus_Pa": self.youngs_modulus_Pa, "thickness_m": self.thickness_m,
             "density_kg_m3": self.density_kg_m3, "poisson_ratio": self.poisson_ratio,
             "width_m": self.width_m}
        if self.length_m is not None:
            d["length_m"] = self.length_m
        return d


def _meta(command: str | None, seed: int, imaging: Imaging, **extra) -> dict:
    meta = {"generator": f"foldvision {__version__} synth", "seed": seed}
    if command:
        meta["command"] = command
    meta.update({k: v for k, v in extra.items() if v is not None})
    meta.update({f"imaging_{k}": v for k, v in imaging.as_dict().items()})
    return meta


def fold_scene(out, gaps_over_l, *, material: Material | None = None,
               l_eg_mm: float | None = None, thickness_mm: float | None = None,
               imaging: Imaging = Imaging(), seed: int = 0, command: str | None = None,
               extra_meta: dict | None = None) -> Path:
    """A fold scene: one frame per gap (in l_eg), all filmed with the same camera.

    Give the sheet either as a ``material`` (l_eg and thickness follow) or as ``l_eg_mm``
    (and ``thickness_mm`` unless the imaging fixes the drawn thickness).
    """
    gaps = np.atleast_1d(np.asarray(gaps_over_l, dtype=float))
    if material is not None:
        l_eg_mm, thickness_mm = material.l_eg_mm, material.thickness_m * 1e3
        sheet = material.sheet_table()
    elif l_eg_mm is not None:
        sheet = {"l_eg_mm": float(l_eg_mm)}
    else:
        raise ValueError("give the sheet's material or its l_eg_mm")
    t_mm = thickness_mm if thickness_mm is not None else imaging.sheet_thickness_px(None) * imaging.mm_per_px
    end_height = t_mm / l_eg_mm
    sols = [fold_for_gap(g, end_height) for g in gaps]
    # one camera for the whole scene: lay it out for the widest fold
    widest = max(sols, key=lambda s: float(s.x.max()) - min(float(s.x.min()), -s.delta))
    layout = fold_layout(widest, l_eg_mm, imaging)
    doc = {"kind": "fold", "frames": "*.png", "camera": {"mm_per_px": imaging.mm_per_px},
           "sheet": sheet,
           "meta": _meta(command, seed, imaging, end_height_over_l=end_height,
                         **(extra_meta or {}))}
    w = SceneWriter(out, doc, comment="synthetic fold scene made by foldvision synth; truth in truth.csv",
                    expected_frames=len(gaps))
    rng = np.random.default_rng(seed)
    try:
        for i, sol in enumerate(sols):
            img, row, cl = render_fold_frame(sol, l_eg_mm, imaging, thickness_mm=thickness_mm,
                                             layout=layout, rng=rng, frame=i)
            w.add_frame(img, row, cl)
    except BaseException:
        w.abort()
        raise
    return w.commit()


def gap_sweep_scene(out, *, material: Material, mu: float, start: float = 2.3,
                    n_frames: int = 10, imaging: Imaging = Imaging(), seed: int = 0,
                    command: str | None = None) -> Path:
    """A quasi-static gap sweep at decreasing gap, ending at the slip gap of ``mu``.

    The last frame is the last stable state: a report recovers mu from its gap.
    """
    e = material.thickness_m * 1e3 / material.l_eg_mm
    gaps, last = sweep_gaps(mu, start=start, n_frames=n_frames, end_height=e)
    return fold_scene(out, gaps, material=material, imaging=imaging, seed=seed, command=command,
                      extra_meta={"sweep_mu": mu, "last_stable_delta_over_l": last})


def unfold_scene(out, *, l_eg_mm: float, fps: float, C: float | None = None,
                 n_frames: int = 150, thickness_mm: float, imaging: Imaging = Imaging(),
                 seed: int = 0, material: Material | None = None, jitter_s: float = 0.0,
                 command: str | None = None, motion: str = "prescribed") -> Path:
    """A high-speed clip of a fold at the flip threshold letting go.

    ``motion``: ``"prescribed"`` (kinematics with the chosen C, default 2.92) or
    ``"simulated"`` (:mod:`foldvision.synth.simulated_motion`, C is the simulation's own).
    """
    kind = motion
    motion = make_motion(kind, l_eg_mm * 1e-3, C=C)
    C = motion.C
    extra = motion.meta() if kind == "simulated" else {}
    # (the prescribed renderer is looked up here, by name, so that tests can substitute it)
    renderer = UnfoldFrames if kind == "prescribed" else SimulatedUnfoldFrames
    frames = renderer(motion, imaging, fps=fps, thickness_mm=thickness_mm)
    times = clip_times(motion, fps, n_frames)
    rng = np.random.default_rng(seed)
    sheet = material.sheet_table() if material is not None else {"l_eg_mm": float(l_eg_mm)}
    camera = {"mm_per_px": imaging.mm_per_px, "fps": float(fps)}
    stamps = times.copy()
    if jitter_s > 0:
        stamps = times + rng.normal(0.0, jitter_s, times.size)
        camera["timestamps"] = "timestamps.csv"
    doc = {"kind": "unfold", "frames": "*.png", "camera": camera, "sheet": sheet,
           "meta": _meta(command, seed, imaging, motion=kind, C=C,
                         peak_speed_m_s=motion.peak_speed, peak_time_s=motion.peak_time,
                         impact_time_s=motion.duration, l_eg_mm=l_eg_mm, **extra)}
    w = SceneWriter(out, doc, comment="synthetic unfolding clip made by foldvision synth; truth in truth.csv",
                    expected_frames=len(times))
    try:
        for i, t in enumerate(times):
            img, row, cl = frames.render(float(t), rng=rng)
            w.add_frame(img, {**row, "timestamp_s": stamps[i]}, cl)
        if jitter_s > 0:
            lines = ["frame,t_s"] + [f"{i},{s:.9f}" for i, s in enumerate(stamps)]
            w.add_file("timestamps.csv", ("\n".join(lines) + "\n").encode())
    except BaseException:
        w.abort()
        raise
    return w.commit()


def command_line(argv) -> str:
    return "foldvision " + " ".join(shlex.quote(a) for a in argv)
