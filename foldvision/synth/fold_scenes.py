"""Fold frames from the theory's shapes, with their exact truth; gap sweeps ending at slip.

Physical frame (mm): the lift-off point at the origin, x along the table towards the fold,
y up from the lower layer's centreline. The sheet arrives flat from the left, lifts off at
the origin, turns over and rests its end on the lower layer at x = -delta, one thickness
above that layer's centreline (``end_height = h / l_eg`` in the theory). Past delta_+ the
end lies flat on the lower layer for a dead length.

Scene pixels: ``col = x0 + x / mpp``, ``row = y0 - y / mpp``; the camera's tilt then rotates
the scene into the image, and every truth coordinate written is in the *image* (after the
tilt), taken from the renderer's own transform.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..theory import FoldSolution, slip, solve_fold
from .imaging import Imaging
from .options import Curve
from .render import frame_truth, render_frame

#: truth.csv columns of a fold scene (lengths in mm unless _px / _over_l)
FOLD_TRUTH_COLUMNS = (
    "frame", "file", "delta_mm", "b_mm", "H_mm", "area_mm2", "end_angle_deg",
    "dead_length_mm", "regime", "delta_over_l", "b_over_l", "H_over_l",
    "liftoff_x_px", "liftoff_y_px", "touchdown_x_px", "touchdown_y_px", "tip_x_px", "tip_y_px",
    "table_row_at_col0_px", "table_slope", "thickness_px", "l_eg_mm", "end_height_over_l")


@dataclass(frozen=True)
class Layout:
    """Where the lift-off point sits in the scene (pixels, before tilt)."""

    x0_px: float
    y0_px: float

    def to_px(self, x_mm, y_mm, mpp: float) -> np.ndarray:
        return np.stack([self.x0_px + np.asarray(x_mm) / mpp, self.y0_px - np.asarray(y_mm) / mpp], -1)


def fold_layout(sol: FoldSolution, l_eg_mm: float, imaging: Imaging) -> Layout:
    """Centre the fold horizontally; put the lower layer at ``baseline_frac`` of the height.

    Raises ValueError when the fold does not fit in the frame at this scale.
    """
    h, w = imaging.size
    mpp = imaging.mm_per_px
    x_lo = min(float(sol.x.min()), -sol.delta) * l_eg_mm / mpp
    x_hi = float(sol.x.max()) * l_eg_mm / mpp
    top = sol.H * l_eg_mm / mpp
    y0 = imaging.baseline_frac * (h - 1)
    if x_hi - x_lo > 0.9 * w or top > 0.9 * y0:
        raise ValueError(f"the fold ({x_hi - x_lo:.0f} x {top:.0f} px) does not fit a "
                         f"{w} x {h} frame at {mpp} mm/px: use a coarser mm_per_px or a larger size")
    x0 = 0.5 * (w - 1) - 0.5 * (x_lo + x_hi)
    return Layout(x0_px=float(x0), y0_px=float(y0))


def _fold_curves(sol: FoldSolution, l_eg_mm: float, layout: Layout, imaging: Imaging,
                 t_px: float, n_points: int = 2000) -> tuple[list[Curve], np.ndarray]:
    """The sheet as two curves joined at the apex (the renderer lets the nearest point of a
    polyline win, and the end comes back within a thickness of the lower layer)."""
    mpp = imaging.mm_per_px
    smp = sol.sample(n_points)
    x, y = smp["x"] * l_eg_mm, smp["y"] * l_eg_mm
    if sol.dead_length > 0:
        extra = np.linspace(0, sol.dead_length * l_eg_mm, max(3, int(sol.dead_length * l_eg_mm / mpp)))[1:]
        x = np.concatenate([x, x[-1] - extra])
        y = np.concatenate([y, np.full(extra.size, y[-1])])
    free_px = layout.to_px(x, y, mpp)
    apex = int(np.argmax(y))
    left_edge_mm = -(layout.x0_px + 4 * t_px + 10) * mpp
    flat_x = np.arange(left_edge_mm, 0.0, 0.5 * mpp)
    flat_px = layout.to_px(flat_x, np.zeros_like(flat_x), mpp)
    intensity = imaging.sheet_intensity
    lower = Curve(np.vstack([flat_px, free_px[: apex + 1]]), thickness_px=t_px,
                  intensity=intensity, cap="square")
    upper = Curve(free_px[apex:], thickness_px=t_px, intensity=intensity, cap="square")
    return [lower, upper], free_px


def render_fold_frame(sol: FoldSolution, l_eg_mm: float, imaging: Imaging, *,
                      thickness_mm: float | None, layout: Layout | None = None, rng=None,
                      frame: int = 0, file: str = ""):
    """Render one fold; return (image, truth row dict, centreline dict of arrays)."""
    mpp = imaging.mm_per_px
    t_px = imaging.sheet_thickness_px(thickness_mm)
    layout = layout or fold_layout(sol, l_eg_mm, imaging)
    curves, free_px = _fold_curves(sol, l_eg_mm, layout, imaging, t_px)
    table_row = layout.y0_px + 0.5 * t_px     # the lower layer lies on the table's top
    opts = imaging.options(table_row)
    img = render_frame(curves, rng=rng, **opts)
    truth = frame_truth(curves, size=opts["size"], table=opts["table"], camera=opts["camera"])
    T = truth.transform
    e_mm = sol.y[-1] * l_eg_mm
    tip_x_mm = -sol.delta * l_eg_mm
    touch_x_mm = -(sol.delta - sol.dead_length) * l_eg_mm
    pts = T.apply(np.array([layout.to_px(0.0, 0.0, mpp), layout.to_px(touch_x_mm, e_mm, mpp),
                            layout.to_px(tip_x_mm, e_mm, mpp)]))
    tt = truth.table
    slope = tt.direction[1] / tt.direction[0]
    row0 = float(tt.point_px[1] - slope * tt.point_px[0])
    # heights are measured from the lower layer's centreline: half a thickness above the table
    row0_centre = row0 - 0.5 * t_px / tt.direction[0]
    row = {
        "frame": frame, "file": file, "delta_mm": sol.delta * l_eg_mm, "b_mm": sol.b * l_eg_mm,
        "H_mm": sol.H * l_eg_mm, "area_mm2": sol.area * l_eg_mm**2,
        "end_angle_deg": float(np.degrees(sol.end_angle)),
        "dead_length_mm": sol.dead_length * l_eg_mm, "regime": sol.regime,
        "delta_over_l": sol.delta, "b_over_l": sol.b, "H_over_l": sol.H,
        "liftoff_x_px": pts[0, 0], "liftoff_y_px": pts[0, 1],
        "touchdown_x_px": pts[1, 0], "touchdown_y_px": pts[1, 1],
        "tip_x_px": pts[2, 0], "tip_y_px": pts[2, 1],
        "table_row_at_col0_px": row0_centre, "table_slope": float(slope),
        "thickness_px": t_px, "l_eg_mm": l_eg_mm, "end_height_over_l": float(sol.y[-1]),
    }
    smp = sol.sample(400)
    cl_px = T.apply(layout.to_px(smp["x"] * l_eg_mm, smp["y"] * l_eg_mm, mpp))
    centreline = {"frame": np.full(smp["s"].size, frame), "s_mm": smp["s"] * l_eg_mm,
                  "x_mm": smp["x"] * l_eg_mm, "y_mm": smp["y"] * l_eg_mm,
                  "x_px": cl_px[:, 0], "y_px": cl_px[:, 1], "theta": smp["theta"],
                  "kappa_per_mm": smp["kappa"] / l_eg_mm}
    return img, row, centreline


def sweep_gaps(mu: float, *, start: float = 2.3, n_frames: int = 10,
               end_height: float = 0.0) -> tuple[np.ndarray, float]:
    """Decreasing gaps (in l_eg) from ``start`` down to the slip threshold of ``mu``.

    The last gap is delta_slip(mu) itself: the last stable state of a sweep whose sheet has
    static friction mu (computed with the same end height as the frames are drawn with).
    """
    th = slip(mu, end_height=end_height)
    if not th.success:
        raise ValueError(f"no slip threshold for mu = {mu}: {th.message}")
    if start <= th.delta:
        raise ValueError(f"the sweep must start above the slip gap {th.delta:.4f} l_eg, got {start}")
    return np.linspace(start, th.delta, n_frames), float(th.delta)


def fold_for_gap(delta_over_l: float, end_height: float) -> FoldSolution:
    sol = solve_fold(delta=delta_over_l, end_height=end_height)
    if not sol.success:
        raise RuntimeError(f"theory failed at delta = {delta_over_l:.6g} l_eg: {sol.message}")
    return sol
