"""The peak speed v* and its time t*, from a :func:`~foldvision.speed.velocity.tip_velocity`
result, with intervals.

The peak: the largest speed among frames in flight whose window is centred (the first and
last m frames of a segment are fitted one-sided, with a larger bias and variance), refined
by a quadratic through the speeds within ``PEAK_BAND`` (4%) of it (vertex = ``t*``, ``v*``;
t* through a deeper band where the clip cuts this one short, below).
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

t*: a band of its own where the clip cuts the peak's band short
---------------------------------------------------------------
The vertex's time rests on the slope of the speeds across the band. Where the clip starts (or
the segment ends) before the speed has fallen 4% on that side, the band is one-sided and the
vertex's time is left to few frames; t* is then fitted through a band twice as deep
(:func:`time_band`), v* still through the 4% band (a deeper band lowers the vertex's value).
Measured (``peak_time_study`` in ``foldvision bench track``: white noise on exact positions of
the prescribed unfolding, 1397 fps, 20 draws, the flight starting 9.3, 20 or 40 frames before
the peak, or the whole unfolding), the RMS error of t* in frames for 0.02 / 0.05 / 0.1 px:

* peak 9.3 frames in (the sample clips' layout): 0.73 / 1.63 / 2.29 with the 4% band,
  0.50 / 1.18 / 2.18 with this rule; peak 20 frames in: 0.21 / 0.54 / 1.47 -> 0.23 / 0.52 /
  1.06; peak 40 frames in (cut in a few draws): 0.19 / 0.21 / 0.30 -> 0.19 / 0.23 / 0.31;
  the whole unfolding (never cut): 0.19 / 0.20 / 0.24 either way, where an 8% band would be
  0.3 frames early (the peak is skewed);
* ``floor``, the least RMS error one polynomial of the positions reaches on those frames with
  its window and degree picked knowing the truth (an oracle): 0.63 / 1.27 / 2.31 with the peak
  9.3 frames in. This vertex is at or below it there, so no polynomial of the position was
  taken (the brief's other candidate); a cubic through the band (``band4%_cubic``) is less
  biased and noisier (1.07 / 2.26 / 3.30 with the peak 9.3 frames in).

So with the peak 9 frames from the clip's first frame, t* is known to one frame only below
about 0.04 px of noise; starting the clip 20 frames before the peak halves the error. The t*
interval held the truth in 85 to 100% of the draws in every layout but the whole unfolding at
0.02 px (70%: there the band's 0.2-frame bias from the skewed peak is larger than its noise,
and the cubic's gauge of it falls short).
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
    t_star_band: float = NAN         # depth of the band t* was fitted through (relative)
    t_star_vertex: bool = True       # t* is the quadratic's vertex (False: no maximum inside
    #                                  its band, a flat top: the largest sample's time)

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in ((k, getattr(self, k)) for k in self.__dataclass_fields__)}


def _band(s, k: int, m: int, drop: float) -> tuple[int, int, bool]:
    """(first, last, cut) of the run of finite speeds ``s`` about position ``k`` within
    ``drop`` (relative) of s[k], and at least m on each side; ``cut``: a side ran into the
    end of the segment (or a gap) before the speed had fallen by ``drop``."""
    floor = s[k] * (1.0 - drop)
    lo = hi = k
    while lo > 0 and np.isfinite(s[lo - 1]) and (s[lo - 1] >= floor or k - lo < m):
        lo -= 1
    while hi < s.size - 1 and np.isfinite(s[hi + 1]) and (s[hi + 1] >= floor or hi - k < m):
        hi += 1
    cut_lo = lo == 0 or not np.isfinite(s[lo - 1])
    cut_hi = hi == s.size - 1 or not np.isfinite(s[hi + 1])
    return lo, hi, bool(cut_lo or cut_hi)


def _largest(speed, flight, where=None) -> tuple[np.ndarray, int]:
    s = np.where(flight & np.isfinite(speed), speed, -np.inf)
    k = int(np.argmax(s if where is None else np.where(where, s, -np.inf)))
    return np.where(np.isfinite(s), s, np.nan), k


def _peak_of(t, speed, flight, m: int, drop: float = PEAK_BAND, where=None):
    """(t*, v*, position) of the largest speed in flight, refined by a quadratic through
    the speeds around it: the run of frames within ``drop`` (relative) of the largest, and
    at least m on each side. A speed peak is broad (its curvature is set by the whole
    motion), so a few frames would leave its vertex to the noise (module docstring for
    the band). ``where`` restricts the frames the largest speed is looked for among (not
    those the quadratic runs through)."""
    s, k = _largest(speed, flight, where)
    if not np.isfinite(s[k]):
        return NAN, NAN, -1
    lo, hi, _ = _band(s, k, m, drop)
    if hi - lo >= 2:
        tt = t[lo:hi + 1] - t[k]
        c2, c1, c0 = np.polyfit(tt, speed[lo:hi + 1], 2)
        if c2 < 0:
            tv = -c1 / (2 * c2)
            if tt[0] <= tv <= tt[-1]:
                return float(t[k] + tv), float(c0 - c1 * c1 / (4 * c2)), k
    return float(t[k]), float(speed[k]), k


def time_band(speed, flight, m: int, where=None) -> float:
    """The depth of the band t* is fitted through: ``PEAK_BAND``, twice that where the
    band is cut short on one side by the start or the end of the clip (module docstring):
    the vertex's time rests on the band's slope, which a one-sided band gets only from
    deeper speeds on its other side."""
    s, k = _largest(speed, flight, where)
    if not np.isfinite(s[k]):
        return PEAK_BAND
    return 2 * PEAK_BAND if _band(s, k, m, PEAK_BAND)[2] else PEAK_BAND


def _asymmetry_shift(t, speed, flight, m: int, t_star: float, drop: float = PEAK_BAND) -> float:
    """How far the largest value of a cubic through the same band lies from the quadratic's
    vertex (s): the size of what the quadratic's symmetry can get wrong about a skewed peak
    (0 when a cubic cannot be fitted or has no maximum in the band)."""
    s, k = _largest(speed, flight)
    if not np.isfinite(s[k]) or not np.isfinite(t_star):
        return 0.0
    lo, hi, _ = _band(s, k, m, drop)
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
    _, v_star, k = _peak_of(vel.t, vel.speed, flight, m, where=where)
    if k < 0:
        return Peak(False, "no_flight", "no frame in flight has a velocity", level=level)
    # t* from its own band: deeper where the clip cuts the 4% band short (module docstring)
    t_band = time_band(vel.speed, flight, m, where=where)
    t_star = _peak_of(vel.t, vel.speed, flight, m, t_band, where=where)[0]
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
        sb = np.hypot(vx, vy)
        vs[b] = _peak_of(vel.t, sb, flight, m, where=where)[1]
        ts[b] = _peak_of(vel.t, sb, flight, m, t_band, where=where)[0]
    q = [50 * (1 - level), 50 * (1 + level)]
    good = np.isfinite(vs)
    # the bootstrap gives the spread of the estimates, not their bias: each interval is
    # stretched towards where the known biases say the truth lies (v*: the smoothing's
    # leading bias, estimated from local quartics; t*: the quadratic's blindness to a
    # skewed peak, gauged by a cubic through the same band)
    shift_t = _asymmetry_shift(vel.t, vel.speed, flight, m, t_star, t_band)

    def stretch(ci, by):
        lo, hi = ci
        return (float(min(lo, lo + by)), float(max(hi, hi + by))) if np.isfinite(by) else ci
    # the quadratic through t*'s band has no maximum inside it (a flat top, or the clip
    # starting on it: seen on a simulated clip whose speed stays within 0.13% of the
    # largest from the clip's first frame in flight): t* falls back to the largest sample,
    # and says so
    vertex = t_star != float(vel.t[k])
    flat = "" if vertex else (f"; t*: the quadratic through the {t_band:.0%} band has no "
                              f"maximum inside it (a flat top), so t* is the time of the "
                              f"largest sample, known only to its interval")
    if good.sum() < 10:
        return Peak(True, "no_interval", "too few segments to bootstrap; no interval",
                    v_star=v_star, t_star=t_star, index=k, bias_estimate=bias, level=level,
                    method=vel.method, t_star_band=t_band, t_star_vertex=bool(vertex))
    return Peak(True, "ok", f"largest speed in flight, refined by a quadratic through the "
                            f"speeds within {PEAK_BAND:.0%} of it (t*: {t_band:.0%}); "
                            f"{n_boot} residual-bootstrap replicates{flat}",
                v_star=v_star, v_star_err=float(np.std(vs[good], ddof=1)),
                v_star_ci=stretch(np.percentile(vs[good], q), -bias),
                t_star=t_star, t_star_err=float(np.std(ts[good], ddof=1)),
                t_star_ci=stretch(np.percentile(ts[good], q), shift_t), index=k,
                bias_estimate=bias, level=level, n_boot=n_boot, method=vel.method,
                t_star_band=t_band, t_star_vertex=bool(vertex))
