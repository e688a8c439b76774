"""The frame clock: per-frame timestamps against a regular clock with dropped frames.

A high-speed camera exposes its frames on a crystal clock; what jitters is the timestamp it
writes for each frame (its readout, its quantisation), not the exposure. Differentiating on
jittery stamps turns each stamp's error dt_i into a velocity error of about v dt_i / interval:
2 us of jitter at 1397 fps is 0.3% of the speed on every frame, enough to move the time of a
flat speed peak by a frame (measured on ``sample_frames/unfold_l22mm``: 1.2 frames on its exact
positions). So the times the velocity is computed on are the regular clock that the stamps
themselves define: each frame's step from the previous one is a whole number of intervals
(more than one where frames were dropped), and the period and the start are fitted to the
stamps by least squares. The stamps stay in the table (``t_s``); their residuals about the
fitted clock are reported.

A clock whose stamps stray from any regular clock by more than ``MAX_JITTER_FRACTION`` of an
interval is not jitter but an irregular camera (a webcam's frames really are uneven): then the
stamps are used as they are, and the result says so.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: stamps further than this fraction of an interval from the fitted regular clock mean the
#: frames themselves are irregular: the stamps are then used as they are
MAX_JITTER_FRACTION = 0.1


@dataclass(frozen=True)
class ClockFit:
    """The regular clock behind a sequence of timestamps (``success`` False: see message)."""

    success: bool
    status: str                  # "regular", "irregular" or "too_few"
    message: str
    times: np.ndarray            # the times to differentiate on (s); NaN where unknown
    period_s: float = float("nan")
    steps: np.ndarray = None     # whole intervals from the first stamped frame
    residual_rms_s: float = float("nan")
    residual_max_s: float = float("nan")

    def as_dict(self) -> dict:
        return {"status": self.status, "success": self.success, "message": self.message,
                "period_s": _num(self.period_s), "fps": _num(1.0 / self.period_s),
                "residual_rms_s": _num(self.residual_rms_s),
                "residual_max_s": _num(self.residual_max_s)}


def _num(v):
    v = float(v)
    return v if np.isfinite(v) else None


def regular_clock(t, *, nominal_fps: float | None = None,
                  max_jitter_fraction: float = MAX_JITTER_FRACTION) -> ClockFit:
    """Fit ``t_i = t0 + k_i * period`` to per-frame stamps, ``k_i`` whole numbers.

    The period starts from the nominal rate when given (else the median interval) and the
    steps ``k_i`` are the stamps' intervals rounded to whole periods; a stamp that does not
    advance keeps its time (it is a repeated frame, see the pipeline's ``duplicate_time``).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> k = np.r_[0:10, 11:20]                      # frame 10 was dropped
    >>> fit = regular_clock(0.5 + k / 1000.0 + rng.normal(0, 2e-6, k.size), nominal_fps=1000)
    >>> fit.status, [int(k) for k in fit.steps[9:11]], bool(abs(fit.period_s - 1e-3) < 1e-6)
    ('regular', [9, 11], True)
    """
    t = np.asarray(t, float)
    good = np.isfinite(t)
    idx = np.flatnonzero(good)
    if idx.size < 3:
        return ClockFit(False, "too_few", "fewer than 3 timestamps: used as they are", t.copy())
    dt = np.diff(t[idx])
    forward = dt > 0
    if not forward.any():
        return ClockFit(False, "too_few", "the timestamps never advance: used as they are",
                        t.copy())
    period = 1.0 / nominal_fps if nominal_fps else float(np.median(dt[forward]))
    steps = np.concatenate([[0], np.cumsum(np.where(forward, np.maximum(
        np.rint(dt / period), 1), 0))]).astype(np.int64)
    # least squares t = t0 + k period, then the steps again with the fitted period (a
    # nominal rate that is off by a little would otherwise round a long clip wrongly)
    for _ in range(2):
        A = np.c_[np.ones(idx.size), steps]
        (t0, period), *_ = np.linalg.lstsq(A, t[idx], rcond=None)
        steps = np.rint((t[idx] - t0) / period).astype(np.int64)
    resid = t[idx] - (t0 + steps * period)
    rms, worst = float(np.sqrt(np.mean(resid ** 2))), float(np.abs(resid).max())
    if worst > max_jitter_fraction * period:
        return ClockFit(False, "irregular",
                        f"the timestamps stray up to {worst:.3g} s from any regular clock "
                        f"({worst / period:.2f} of an interval): the frames themselves are "
                        f"uneven, so their stamps are used as they are", t.copy(), period,
                        steps, rms, worst)
    times = np.full(t.size, np.nan)
    times[idx] = t0 + steps * period
    return ClockFit(True, "regular",
                    f"a regular clock of {1.0 / period:.7g} fps fitted to the timestamps "
                    f"(residual rms {rms:.2g} s, max {worst:.2g} s: stamp jitter, not used "
                    f"for the velocity)", times, period, steps, rms, worst)
