"""The peak speed v* and its time t*, from a :func:`~foldvision.speed.velocity.tip_velocity`
result, with intervals.

What t* is
----------
The paper reads v* off the tip's speed curve as its largest value, "attained shortly before
the tip impacts the floor". That top is broad and flat: the prescribed motion's speed stays
within 1% of v* for +-17 frames at 1397 fps, and the simulated unfolding's (the rod
simulation, :mod:`foldvision.synth.simulated_motion`) stays within 0.3-0.5% over ~0.1
sqrt(l_eg / g), with bumps of undamped flexural waves on it. The time of the largest
sample of such a top is whichever bump is highest: 1.6 frames after the top's centre for the
l_eg = 7.9 mm sample clip, up to 4.6 frames on other simulated motions (mu 0.1-0.5, l_eg
8-34 mm, 1069-1397 fps). So here:

    **t* and v* are the vertex (time, value) of the least-squares quadratic in time through
    the tip's speed over its top 4%: every time before the impact where the speed is within
    4% of its largest value.**

That is the centre of the top, as one would read it off the inset of the paper's figure 4b.
It is a property of the motion, not of the camera: the bench computes it from the exact
speed (:func:`top_vertex`; ``SimulatedUnfolding.smooth_peak`` for the simulation), and the
estimator below measures the same thing from the frames. Its own tolerance: the vertex moves
by at most 0.005 sqrt(l_eg / g) between 3% and 8% bands on the simulations with mu 0.2-0.5
(0.15 frames at 1069 fps for l_eg = 8 mm, 0.4 at 1397 fps for 34 mm), 0.017 with mu 0.1,
whose top is skewed. On the smooth prescribed motion it lies 0.10-0.26 frames before the
closed-form maximum at 1069-1397 fps (its top is skewed too: a slow rise, a faster fall).

The estimate
------------
The largest speed among frames in flight whose window is centred (the first and
last m frames of a segment are fitted one-sided, with a larger bias and variance), refined
by a quadratic through the speeds within ``PEAK_BAND`` (4%) of it (vertex = ``t*``, ``v*``;
t* through a deeper band where the clip cuts this one short, below).
Where the band's frames are too noisy for the peak to be placed (set by the noise of the
speeds over the whole band), the band is a trade: on exact positions the vertex's bias is at
most 0.05 frames with a 1% band
and 0.21 frames with 4% (clips at 500 to 1397 fps, the peak in or near the ends of the clip),
while on noisy positions a 4% band halves the root-mean-square error of t* (2.1 -> 1.1 frames
for 0.034 px of noise, the peak 9 frames from the clip's start; 0.62 -> 0.35 with the peak 12
frames in); ``tests/test_track.py`` checks the bias on exact positions. (Those figures are
against the closed-form maximum; against the definition, a 4% band is the definition.)

Its confidence interval is a bootstrap of the residuals of the positions about the fitted
motion (resampled within each segment, inflated for the degrees of freedom the fit used),
each replicate differentiated with the same weights and its peak found the same way; ``rng``
seeds it. A bootstrap shows the spread of the estimates, not their bias, so v*'s interval is
stretched towards the truth by the smoothing's leading bias (from local quartics). t*'s
interval takes in the model's error where the data cannot place the 4% vertex directly:

* the clip cuts the 4% band short (it starts on the top, ``t_star_cut``): t* is fitted
  through a one-sided band (:func:`time_band`), and the interval reaches
  +-(the larger of the shifts to the vertex through the 4% band the clip holds and to a
  cubic's maximum, plus two standard errors of the vertex with the speeds' scatter about the
  quadratic as their error: the ripple and skew the quadratic cannot follow);
* the quadratic has no maximum inside its band (``t_star_vertex`` False: a flat top, or a
  peak at the clip's first frames): t* is the band's nearest frame to the quadratic's
  maximum (the largest sample where the quadratic has none), and the interval reaches over
  every frame of the band whose speed is within two of its own errors of the top, and to the
  quadratic's maximum wherever it lies (:func:`_flat_top`): how far the peak can move within
  the speed's uncertainty.

Measured (``foldvision bench track``): t* within one frame of the definition on all 15 clips,
and the interval holds it on 14 (unfold_sim_l08mm: +0.47 frames, its interval
[+0.27, +0.67]; the exact positions give +0.41, the one-sided fit's own bias there); the
simulated study (``simulated_peak_study``: mu 0.1/0.3/0.5, l_eg 8/22/34 mm, 1069/1397 fps,
the flight starting 3.4, 5.6 or 9.3 frames before the peak) in the bench's printout.
Before this definition, t* was judged against the largest sample: 14 of 15 within a frame.

t*: a band of its own where the clip cuts the peak's band short
---------------------------------------------------------------
The vertex's time rests on the slope of the speeds across the band. Where the clip starts (or
the segment ends) before the speed has fallen 4% on that side, the band is one-sided and the
vertex's time is left to few frames; t* is then fitted through a band twice as deep
(:func:`time_band`), v* still through the 4% band (a deeper band lowers the vertex's value).
Measured (``peak_time_study`` in ``foldvision bench track``: white noise on exact positions of
the prescribed unfolding, 1397 fps, 20 draws, the flight starting 9.3, 20 or 40 frames before
the peak, or the whole unfolding), the RMS error of t* in frames for 0.02 / 0.05 / 0.1 px
(against the closed-form maximum, when this rule was chosen):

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
about 0.04 px of noise; starting the clip 20 frames before the peak halves the error.
Rebuilding the 4% vertex from a cubic fitted to the one-sided band (so that the skew is
modelled, not gauged) was tried in a scratch trial (not in the repository) and was worse on
the simulated motions: 1.5-2.1 frames RMS on exact positions with the flight starting
3.4-5.6 frames before the peak, against 0.6-1.0 for the one-sided quadratic.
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
    #                                  its band, a flat top: the band's nearest frame, or the
    #                                  largest sample's time where the quadratic has no maximum)
    t_star_cut: bool = False         # the clip (or the segment) cuts the 4% band short
    t_star_span: tuple = (NAN, NAN)  # what t*'s interval reaches over for the model's error:
    #                                  the flat top (no vertex), t* +- the one-sided gauge (cut)

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in ((k, getattr(self, k)) for k in self.__dataclass_fields__)}


def top_vertex(t, speed, band: float = PEAK_BAND) -> tuple[float, float]:
    """The definition of (t*, v*) applied to a speed known densely (an exact motion): the
    vertex of the least-squares quadratic in time through every sample within ``band`` of
    the largest (module docstring, "What t* is"). ``t`` evenly spaced; the samples after an
    impact must be left out by the caller. (NaN, NaN) if that quadratic has no maximum."""
    t, v = np.asarray(t, float), np.asarray(speed, float)
    ok = np.isfinite(t) & np.isfinite(v)
    t, v = t[ok], v[ok]
    if v.size < 3:
        return NAN, NAN
    sel = v >= (1.0 - band) * v.max()
    if sel.sum() < 3:
        return NAN, NAN
    c = np.polyfit(t[sel], v[sel], 2)
    tv = float(-c[1] / (2.0 * c[0])) if c[0] < 0 else NAN
    if not t[sel].min() <= tv <= t[sel].max():      # no maximum of its own inside the top
        return NAN, NAN
    return tv, float(np.polyval(c, tv))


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


def _top(speed, flight, m: int, drop: float, where=None) -> tuple[int, int, int, bool] | None:
    """(position of the largest speed in flight, the band's first and last frame, cut) for
    the band t* is fitted through (:func:`_band`), or None when no speed is finite."""
    s, k = _largest(speed, flight, where)
    if not np.isfinite(s[k]):
        return None
    return (k, *_band(s, k, m, drop))


def _peak_of(t, speed, flight, m: int, drop: float = PEAK_BAND, where=None, clamp=False):
    """(t*, v*, position, inside) of the largest speed in flight, refined by a quadratic
    through the speeds around it: the run of frames within ``drop`` (relative) of the
    largest, and at least m on each side. A speed peak is broad (its curvature is set by the
    whole motion), so a few frames would leave its vertex to the noise (module docstring for
    the band). ``where`` restricts the frames the largest speed is looked for among (not
    those the quadratic runs through). ``inside``: the vertex lies within the band's frames.
    A vertex outside them is the largest sample's (time, value), unless ``clamp``: then a
    quadratic with a maximum beyond the band's first (last) frame gives that frame's time,
    the data's nearest word on a peak at or before the clip's start."""
    s, k = _largest(speed, flight, where)
    if not np.isfinite(s[k]):
        return NAN, NAN, -1, False
    lo, hi, _ = _band(s, k, m, drop)
    if hi - lo >= 2:
        tt = t[lo:hi + 1] - t[k]
        c2, c1, c0 = np.polyfit(tt, speed[lo:hi + 1], 2)
        if c2 < 0:
            tv = -c1 / (2 * c2)
            if tt[0] <= tv <= tt[-1]:
                return float(t[k] + tv), float(c0 - c1 * c1 / (4 * c2)), k, True
            if clamp:
                te = tt[0] if tv < tt[0] else tt[-1]
                return float(t[k] + te), float(np.polyval((c2, c1, c0), te)), k, False
    return float(t[k]), float(speed[k]), k, False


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
    top = _top(speed, flight, m, drop)
    if top is None or not np.isfinite(t_star):
        return 0.0
    k, lo, hi, _ = top
    if hi - lo < 4:
        return 0.0
    tt = t[lo:hi + 1] - t[k]
    c = np.polyfit(tt, speed[lo:hi + 1], 3)
    u = np.linspace(tt[0], tt[-1], 801)
    return float(t[k] + u[int(np.argmax(np.polyval(c, u)))] - t_star)


def _unclamped_vertex(t, speed, flight, m: int, drop: float) -> float:
    """The vertex's time of the quadratic through the band wherever it lies (NaN: the
    quadratic has no maximum)."""
    top = _top(speed, flight, m, drop)
    if top is None:
        return NAN
    k, lo, hi, _ = top
    if hi - lo < 2:
        return NAN
    c2, c1, _ = np.polyfit(t[lo:hi + 1] - t[k], speed[lo:hi + 1], 2)
    return float(t[k] - c1 / (2 * c2)) if c2 < 0 else NAN


def _flat_top(t, speed, err, flight, m: int, drop: float, z: float = 2.0) -> tuple:
    """(first, last) time of the frames in t*'s band whose speed is within its uncertainty of
    the top: z times the larger of the frame's own speed error and the band's residual
    about its quadratic (the ripple and whatever the quadratic cannot follow). Where the
    clip starts on the top, or the quadratic has no maximum in the band, the peak may lie
    anywhere in this stretch as far as the data can tell (NaN: no band)."""
    top = _top(speed, flight, m, drop)
    if top is None:
        return NAN, NAN
    k, lo, hi, _ = top
    if hi - lo < 3:
        return float(t[lo]), float(t[hi])
    tt, v = t[lo:hi + 1] - t[k], speed[lo:hi + 1]
    c = np.polyfit(tt, v, 2)
    fit = np.polyval(c, tt)
    res = float(np.sqrt(np.sum((v - fit) ** 2) / max(v.size - 3, 1)))
    e = err[lo:hi + 1] if err is not None and err.size else np.zeros(v.size)
    tol = z * np.maximum(np.where(np.isfinite(e), e, 0.0), res)
    near = np.flatnonzero(v >= fit.max() - tol)
    return float(t[lo + near[0]]), float(t[lo + near[-1]])


def _vertex_misfit(t, speed, flight, m: int, drop: float, z: float = 2.0) -> float:
    """z standard errors of the vertex's time of the quadratic through the band (s), with
    the scatter of the speeds about it taken as their error: on a rippled or skewed top
    that scatter is the quadratic's misfit, which moves the vertex as noise would but which
    a bootstrap of the positions does not see (it resamples the noise about the fitted
    motion, ripple included)."""
    top = _top(speed, flight, m, drop)
    if top is None:
        return NAN
    k, lo, hi, _ = top
    if hi - lo < 4:
        return NAN
    tt, v = t[lo:hi + 1] - t[k], speed[lo:hi + 1]
    V = tt[:, None] ** np.arange(3)
    c, *_ = np.linalg.lstsq(V, v, rcond=None)
    if not c[2] < 0:
        return NAN
    r2 = float(np.sum((v - V @ c) ** 2) / (v.size - 3))
    cov = r2 * np.linalg.inv(V.T @ V)
    g = np.array([0.0, -1.0 / (2 * c[2]), c[1] / (2 * c[2] ** 2)])
    return float(z * np.sqrt(g @ cov @ g))


def _one_sided_gauge(t, speed, flight, m: int, t_star: float, drop: float) -> float:
    """How far t* fitted through a one-sided band may lie from the 4% vertex it stands in
    for (s): the larger of the shift to the vertex of the quadratic through the part of the
    4% band the clip holds and the shift to the largest value of a cubic through t*'s band
    (the top's skew, which a one-sided quadratic reads as a shift), added to the vertex's
    misfit error (:func:`_vertex_misfit`)."""
    a = abs(_asymmetry_shift(t, speed, flight, m, t_star, drop))
    t4 = _peak_of(t, speed, flight, m, PEAK_BAND, clamp=True)[0]
    b = abs(t4 - t_star) if np.isfinite(t4) else 0.0
    e = _vertex_misfit(t, speed, flight, m, drop)
    return float(max(a, b) + (e if np.isfinite(e) else 0.0))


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
    _, v_star, k, _ = _peak_of(vel.t, vel.speed, flight, m, where=where)
    if k < 0:
        return Peak(False, "no_flight", "no frame in flight has a velocity", level=level)
    # t* from its own band: deeper where the clip cuts the 4% band short (module docstring)
    t_band = time_band(vel.speed, flight, m, where=where)
    cut = t_band != PEAK_BAND
    t_star, _, _, vertex = _peak_of(vel.t, vel.speed, flight, m, t_band, where=where, clamp=True)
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
        ts[b] = _peak_of(vel.t, sb, flight, m, t_band, where=where, clamp=True)[0]
    q = [50 * (1 - level), 50 * (1 + level)]
    good = np.isfinite(vs)
    # the bootstrap gives the spread of the estimates, not their bias: v*'s interval is
    # stretched towards where the smoothing's leading bias (from local quartics) says the
    # truth lies. t*'s is the model's: where the quadratic has no maximum inside its band,
    # the data place the peak only somewhere on the flat top (_flat_top); where the clip
    # cuts the band short, the one-sided fit is off by up to _one_sided_gauge
    beyond = _unclamped_vertex(vel.t, vel.speed, flight, m, t_band) if not vertex else NAN
    span = (NAN, NAN)
    if not vertex:
        span = _flat_top(vel.t, vel.speed, vel.speed_err, flight, m, t_band)
        if np.isfinite(beyond) and np.isfinite(span[0]):
            # the quadratic's own maximum beyond the band (before the clip's start, say):
            # the data cannot rule it out
            span = (min(span[0], beyond), max(span[1], beyond))
    elif cut:
        gauge = _one_sided_gauge(vel.t, vel.speed, flight, m, t_star, t_band)
        span = (t_star - gauge, t_star + gauge)

    def stretch(ci, by):
        lo, hi = ci
        return (float(min(lo, lo + by)), float(max(hi, hi + by))) if np.isfinite(by) else ci

    def reach(ci, span):
        lo, hi = ci
        return (float(min(lo, span[0])), float(max(hi, span[1]))) if np.isfinite(span[0]) else ci
    note = "" if vertex else (f"; t*: the quadratic through the {t_band:.0%} band has no "
                              f"maximum inside it (a flat top, or the clip starting on it), "
                              f"so t* is " + ("the band's frame nearest the quadratic's "
                                              "maximum" if np.isfinite(beyond) else
                                              "the time of the largest sample")
                              + ", known only to its interval")
    if cut and vertex:
        note = (f"; t*: the clip cuts the {PEAK_BAND:.0%} band short, so t* rests on one side "
                f"of the peak and its interval takes in the one-sided fit's model error")
    common = dict(v_star=v_star, t_star=t_star, index=k, bias_estimate=bias, level=level,
                  method=vel.method, t_star_band=t_band, t_star_vertex=bool(vertex),
                  t_star_cut=bool(cut), t_star_span=tuple(span))
    if good.sum() < 10:
        return Peak(True, "no_interval", "too few segments to bootstrap; no interval", **common)
    return Peak(True, "ok", f"largest speed in flight, refined by a quadratic through the "
                            f"speeds within {PEAK_BAND:.0%} of it (t*: {t_band:.0%}); "
                            f"{n_boot} residual-bootstrap replicates{note}",
                v_star_err=float(np.std(vs[good], ddof=1)),
                v_star_ci=stretch(np.percentile(vs[good], q), -bias),
                t_star_err=float(np.std(ts[good], ddof=1)),
                t_star_ci=reach(np.percentile(ts[good], q), span), n_boot=n_boot, **common)
