"""The peak speed v* and its time t*, from a :func:`~foldvision.speed.velocity.tip_velocity`
result, with intervals.

The peak: the largest speed among frames in flight whose window is centred (the first and
last m frames of a segment are fitted one-sided, with a larger bias and variance), refined
by a quadratic through the speeds within ``PEAK_BAND`` (4%) of it (vertex = ``t*``, ``v*``).
A speed peak is flat (the prescribed unfolding's speed is within 1% of v* for +-17 frames at
1397 fps), so where its time falls is set by the noise of the speeds over the whole band, and
the band is a trade: on exact positions the vertex's bias is at most 0.05 frames with a 1% band
and 0.21 frames with 4% (clips at 500 to 1397 fps, the peak in or near the ends of the clip),
while on noisy positions a 4% band halves the root-mean-square error of t* (2.1 -> 1.1 frames
for 0.034 px of noise, the peak 9 frames from the clip's start; 0.62 -> 0.35 with the peak 12
frames in); ``tests/test_track.py`` checks the bias on exact positions. Its confidence interval is a
bootstrap of the residuals of the positions about the fitted motion (resampled within each
segment, inflated for the degrees of freedom the fit used), each replicate differentiated
with the same weights; ``rng`` seeds it. A bootstrap shows the spread of the estimates, not
their bias, so each interval is stretched towards the truth by the known biases: v* by the
smoothing's leading bias (from local quartics), t* by the shift of a cubic's maximum through
the same band (a skewed peak). Measured (``interval_coverage`` in ``foldvision bench track``):
without the stretch the v* interval held the truth in 0 of 40 noisy copies of a whole
unfolding, with it in about 80%; the 70-frame layout, about 90%.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .velocity import NAN, Velocity

#: the peak's vertex is fitted to the speeds within this fraction of the largest (docstring)
PEAK_BAND = 0.04


@dataclass(frozen=True)
class Peak:
    """The tip's peak speed and when it happens (``success`` False: see ``message``)."""

    success: bool
    status: str
    message: str
    v_star: float = NAN
    v_star_err: float = NAN          # bootstrap standard deviation
    v_star_ci: tuple = (NAN, NAN)    # bootstrap percentile interval (``level``)
    t_star: float = NAN
    t_star_err: float = NAN
    t_star_ci: tuple = (NAN, NAN)
    index: int = -1                  # position of the frame with the largest speed
    bias_estimate: float = NAN       # the smoothing's estimated bias of v* (estimate - true)
    level: float = 0.95
    n_boot: int = 0
    method: str = ""

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in ((k, getattr(self, k)) for k in self.__dataclass_fields__)}


def _peak_of(t, speed, flight, m: int, drop: float = PEAK_BAND, where=None):
    """(t*, v*, position) of the largest speed in flight, refined by a quadratic through
    the speeds around it: the run of frames within ``drop`` (relative) of the largest, and
    at least m on each side. A speed peak is broad (its curvature is set by the whole
    motion), so a few frames would leave its vertex to the noise (module docstring for
    the band). ``where`` restricts the frames the largest speed is looked for among (not
    those the quadratic runs through)."""
    s = np.where(flight & np.isfinite(speed), speed, -np.inf)
    k = int(np.argmax(s if where is None else np.where(where, s, -np.inf)))
    if not np.isfinite(s[k]):
        return NAN, NAN, -1
    floor = s[k] * (1.0 - drop)
    lo = hi = k
    while lo > 0 and np.isfinite(s[lo - 1]) and (s[lo - 1] >= floor or k - lo < m):
        lo -= 1
    while hi < t.size - 1 and np.isfinite(s[hi + 1]) and (s[hi + 1] >= floor or hi - k < m):
        hi += 1
    if hi - lo >= 2:
        tt = t[lo:hi + 1] - t[k]
        c2, c1, c0 = np.polyfit(tt, speed[lo:hi + 1], 2)
        if c2 < 0:
            tv = -c1 / (2 * c2)
            if tt[0] <= tv <= tt[-1]:
                return float(t[k] + tv), float(c0 - c1 * c1 / (4 * c2)), k
    return float(t[k]), float(speed[k]), k


def _asymmetry_shift(t, speed, flight, m: int, t_star: float, drop: float = PEAK_BAND) -> float:
    """How far the largest value of a cubic through the same band lies from the quadratic's
    vertex (s): the size of what the quadratic's symmetry can get wrong about a skewed peak
    (0 when a cubic cannot be fitted or has no maximum in the band)."""
    s = np.where(flight & np.isfinite(speed), speed, -np.inf)
    k = int(np.argmax(s))
    if not np.isfinite(s[k]) or not np.isfinite(t_star):
        return 0.0
    floor = s[k] * (1.0 - drop)
    lo = hi = k
    while lo > 0 and np.isfinite(s[lo - 1]) and (s[lo - 1] >= floor or k - lo < m):
        lo -= 1
    while hi < t.size - 1 and np.isfinite(s[hi + 1]) and (s[hi + 1] >= floor or hi - k < m):
        hi += 1
    if hi - lo < 4:
        return 0.0
    tt = t[lo:hi + 1] - t[k]
    c = np.polyfit(tt, speed[lo:hi + 1], 3)
    u = np.linspace(tt[0], tt[-1], 801)
    return float(t[k] + u[int(np.argmax(np.polyval(c, u)))] - t_star)


def peak_speed(vel: Velocity, *, rng=None, n_boot: int = 400, level: float = 0.95) -> Peak:
    """v* and t* of a :func:`tip_velocity` result, with bootstrap intervals.

    ``rng``: a numpy Generator or a seed (default 0), so the interval is reproducible.
    """
    rng = np.random.default_rng(0 if rng is None else rng)
    flight = np.isfinite(vel.vx) & ~vel.contact
    # the ends of a segment are fitted one-sided, with a larger bias and variance: the peak
    # is looked for, and fitted, where the window is centred (if any frame in flight is)
    if vel.centred.size and (flight & vel.centred).any():
        flight = flight & vel.centred
    where = None
    m = vel.window
    t_star, v_star, k = _peak_of(vel.t, vel.speed, flight, m, where=where)
    if k < 0:
        return Peak(False, "no_flight", "no frame in flight has a velocity", level=level)
    s = vel.speed[k]
    bias = NAN
    if vel.bias_x.size and s > 0:
        bias = float((vel.vx[k] * vel.bias_x[k] + vel.vy[k] * vel.bias_y[k]) / s)
    pieces = []
    for pos, win, L1, L0 in vel.weights:
        # hat-matrix diagonal: how much of each residual the fit itself absorbed
        h = L0[win == pos[:, None]]
        inflate = 1.0 / np.sqrt(np.clip(1.0 - h, 1e-3, None))
        # residuals in units of each frame's own error, resampled, put back at that scale
        r = vel.rel_err[pos] if vel.rel_err.size else np.ones(pos.size)
        pieces.append((pos, win, L1, (vel.x[pos] - vel.x_fit[pos]) * inflate / r,
                       (vel.y[pos] - vel.y_fit[pos]) * inflate / r, r))
    vs, ts = np.full(n_boot, NAN), np.full(n_boot, NAN)
    x0 = np.where(np.isfinite(vel.x_fit), vel.x_fit, 0.0)
    y0 = np.where(np.isfinite(vel.y_fit), vel.y_fit, 0.0)
    for b in range(n_boot if pieces else 0):
        xb, yb = x0.copy(), y0.copy()
        vx, vy = np.full(x0.size, NAN), np.full(x0.size, NAN)
        for pos, win, L1, rx, ry, r in pieces:
            j = rng.integers(0, pos.size, pos.size)
            xb[pos] += (rx[j] - rx.mean()) * r
            yb[pos] += (ry[j] - ry.mean()) * r
        for pos, win, L1, *_ in pieces:
            vx[pos] = np.einsum("nk,nk->n", L1, xb[win])
            vy[pos] = np.einsum("nk,nk->n", L1, yb[win])
        ts[b], vs[b], _ = _peak_of(vel.t, np.hypot(vx, vy), flight, m, where=where)
    q = [50 * (1 - level), 50 * (1 + level)]
    good = np.isfinite(vs)
    # the bootstrap gives the spread of the estimates, not their bias: each interval is
    # stretched towards where the known biases say the truth lies (v*: the smoothing's
    # leading bias, estimated from local quartics; t*: the quadratic's blindness to a
    # skewed peak, gauged by a cubic through the same band)
    shift_t = _asymmetry_shift(vel.t, vel.speed, flight, m, t_star)

    def stretch(ci, by):
        lo, hi = ci
        return (float(min(lo, lo + by)), float(max(hi, hi + by))) if np.isfinite(by) else ci
    if good.sum() < 10:
        return Peak(True, "no_interval", "too few segments to bootstrap; no interval",
                    v_star=v_star, t_star=t_star, index=k, bias_estimate=bias, level=level,
                    method=vel.method)
    return Peak(True, "ok", f"largest speed in flight, refined by a quadratic through the "
                            f"speeds within {PEAK_BAND:.0%} of it; {n_boot} residual-bootstrap "
                            f"replicates",
                v_star=v_star, v_star_err=float(np.std(vs[good], ddof=1)),
                v_star_ci=stretch(np.percentile(vs[good], q), -bias),
                t_star=t_star, t_star_err=float(np.std(ts[good], ddof=1)),
                t_star_ci=stretch(np.percentile(ts[good], q), shift_t), index=k,
                bias_estimate=bias, level=level, n_boot=n_boot, method=vel.method)
