"""Unfolding clips: a fold at the flip threshold letting go, filmed by a high-speed camera.

Each frame averages renders over the exposure (``Imaging.exposure`` of the frame interval,
``n_sub`` sub-exposures), so fast frames blur as a real camera's do. Truth per frame is the
tip at mid-exposure: position (mm and image px), velocity (m/s) and speed, in closed form
from the motion (:class:`~foldvision.synth.motion.PrescribedUnfolding`).
"""
from __future__ import annotations

import numpy as np

from .imaging import Imaging
from .motion import PrescribedUnfolding
from .options import MovingCurve
from .render import frame_truth, render_frame

UNFOLD_TRUTH_COLUMNS = ("frame", "file", "t_s", "tip_x_mm", "tip_y_mm", "tip_vx_m_s",
                        "tip_vy_m_s", "tip_speed_m_s", "tip_x_px", "tip_y_px", "progress")
#: the sheet is drawn as two curves, split at its highest point; the piece that ends at the
#: tip is never shorter than this (px), see ``UnfoldFrames._parts``
MIN_TIP_PIECE_PX = 25.0


def clip_times(motion: PrescribedUnfolding, fps: float, n_frames: int, *,
               before: int = 5, after: int = 10) -> np.ndarray:
    """Frame times: ``after`` frames past impact, at most ``before`` frames before release,
    and as many frames as ``n_frames`` allows; the peak is always inside the clip."""
    t_end = motion.duration + after / fps
    t_start = max(t_end - (n_frames - 1) / fps, -before / fps)
    if t_start > motion.peak_time - 5 / fps:
        raise ValueError(f"{n_frames} frames at {fps} fps cannot hold the speed peak and the impact")
    n = int(np.floor((t_end - t_start) * fps + 1e-9)) + 1
    return t_start + np.arange(n) / fps


class UnfoldFrames:
    """Renders the frames of one unfolding clip (physical frame as in the fold scenes)."""

    def __init__(self, motion: PrescribedUnfolding, imaging: Imaging, *, fps: float,
                 thickness_mm: float | None, n_sub: int = 12):
        self.motion, self.imaging, self.fps, self.n_sub = motion, imaging, fps, n_sub
        self.t_px = imaging.sheet_thickness_px(thickness_mm)
        h, w = imaging.size
        mpp = imaging.mm_per_px
        l_mm = motion.l_eg_m * 1e3
        from ..theory import flip

        f = flip()
        x_lo, x_hi = -f.delta * l_mm / mpp, f.b * l_mm / mpp
        self.y0 = imaging.baseline_frac * (h - 1)
        reach = 2.8 * l_mm / mpp          # the sweep's highest tip (2.67 l_eg) with a margin
        if x_hi - x_lo > 0.92 * w or reach > 0.95 * self.y0:
            raise ValueError(f"the unfolding ({x_hi - x_lo:.0f} x {reach:.0f} px) does not fit a "
                             f"{w} x {h} frame at {mpp} mm/px")
        self.x0 = 0.5 * (w - 1) - 0.5 * (x_lo + x_hi)
        self.mpp = mpp

    def _px(self, x_m, y_m) -> np.ndarray:
        return np.stack([self.x0 + np.asarray(x_m) * 1e3 / self.mpp,
                         self.y0 - np.asarray(y_m) * 1e3 / self.mpp], -1)

    def _parts(self, t: float):
        shp = self.motion.shape(t, n_points=700)
        free = self._px(shp["x"], shp["y"])
        left = -(self.x0 + 4 * self.t_px + 10) * self.mpp * 1e-3
        flat_x = np.arange(left, 0.0, 0.5 * self.mpp * 1e-3)
        flat = self._px(flat_x, np.zeros_like(flat_x))
        apex = int(np.argmax(shp["y"])) if shp["progress"] < 1 else free.shape[0] // 2
        apex = min(max(apex, 1), free.shape[0] - 2)
        body, tip = np.vstack([flat, free[: apex + 1]]), free[apex:]
        if np.hypot(*np.diff(tip, axis=0).T).sum() >= MIN_TIP_PIECE_PX:
            return body, tip
        # once the tip is itself the highest point, the piece beyond the apex is a stub of
        # a fraction of a pixel: its two square caps, each blurred by the PSF, would add up
        # to an end 0.2-0.3 px beyond the true one. The split moves back along the sheet
        # so that the tip is always the end of a long piece.
        sheet = np.vstack([body, tip[1:]])
        d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(sheet, axis=0).T))])
        k = int(np.searchsorted(d, d[-1] - MIN_TIP_PIECE_PX))
        return sheet[: k + 1], sheet[k:]

    def render(self, t: float, rng=None):
        """Frame at mid-exposure time t: (image, truth row, mid-exposure centreline)."""
        dt = self.imaging.exposure / self.fps
        taus = (np.arange(self.n_sub) + 0.5) / self.n_sub
        parts = [self._parts(t + (tau - 0.5) * dt) for tau in taus]
        s = self.imaging.sheet_intensity
        curves = [MovingCurve([p[0] for p in parts], thickness_px=self.t_px, intensity=s),
                  MovingCurve([p[1] for p in parts], thickness_px=self.t_px, intensity=s)]
        opts = self.imaging.options(self.y0 + 0.5 * self.t_px)
        img = render_frame(curves, rng=rng, **opts)
        T = frame_truth(curves[:0], size=opts["size"], table=opts["table"],
                        camera=opts["camera"]).transform
        pos, vel = self.motion.tip(t)
        tip_px = T.apply(self._px(pos[0, 0], pos[0, 1]))
        mid = self.motion.shape(t, n_points=80)     # the tip is the clip's truth; this is QA
        mid_px = T.apply(self._px(mid["x"], mid["y"]))
        centreline = {"s_mm": mid["s"] * 1e3, "x_mm": mid["x"] * 1e3, "y_mm": mid["y"] * 1e3,
                      "x_px": mid_px[:, 0], "y_px": mid_px[:, 1]}
        row = {"t_s": t, "tip_x_mm": pos[0, 0] * 1e3, "tip_y_mm": pos[0, 1] * 1e3,
               "tip_vx_m_s": vel[0, 0], "tip_vy_m_s": vel[0, 1],
               "tip_speed_m_s": float(np.hypot(*vel[0])), "tip_x_px": float(tip_px[0]),
               "tip_y_px": float(tip_px[1]),
               "progress": float(mid["progress"])}
        return img, row, centreline
