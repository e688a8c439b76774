"""Tip positions -> velocity, speed and the peak speed v*, each with its uncertainty.

Units in, units out: positions in any length unit and times in seconds give velocities in
that unit per second (the pipeline passes millimetres, so mm/s).

The differentiator: local polynomials in time (Savitzky-Golay), with the window from the data
-----------------------------------------------------------------------------------------------
At every frame a quadratic in ``t - t_i`` is fitted by least squares to the positions of the
``2m + 1`` nearest frames of the same segment, on their actual times (so jittery clocks and
dropped frames are taken as they are, which a plain Savitzky-Golay filter on the frame index
cannot do), and its slope is the velocity. Both the noise and the bias of that slope are
explicit: the slope is a linear combination ``v_i = sum_j L_ij x_j``, so its variance is
``sigma^2 sum_j L_ij^2`` exactly, and its leading bias is ``x3(t_i) / 6 sum_j L_ij (t_j - t_i)^3``
(``x3`` the third time derivative). The half-width ``m`` is the one that minimises their sum
over the frames in flight (the integrated mean squared error), with the noise ``sigma`` of
each coordinate estimated from the data (the median absolute third difference, which the
smooth motion hardly touches) and ``x3`` from wider local quartics. A clip filmed at a
higher rate gets more frames in its window, a noisier one a wider window; nothing is set by
hand.

Why not a smoothing spline: a smoothing parameter chosen by generalised cross-validation
optimises the positions, not their derivative, and leaves the derivative under-smoothed; the
local fit's weights also give each frame's variance in closed form, and a bootstrap
replicate costs one banded product.

Segments: a fit never spans an impact or a bounce (the velocity has a kink there), nor a
stretch of lost frames. Frames where the tip touches the table (``contact``) are fitted on
their own, and frames more than ``max_gap`` positions apart start a new segment.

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
with the same weights; ``rng`` seeds it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

NAN = float("nan")
#: the largest half-width of the window considered, frames
MAX_HALF_WINDOW = 40
#: the peak's vertex is fitted to the speeds within this fraction of the largest (docstring)
PEAK_BAND = 0.04


@dataclass(frozen=True)
class Velocity:
    """Per-frame velocity (NaN where not computed) and how it was obtained."""

    t: np.ndarray
    x: np.ndarray                  # the positions used (NaN where left out)
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    vx_err: np.ndarray             # one sigma, from the position noise
    vy_err: np.ndarray
    x_fit: np.ndarray              # the fitted (smoothed) positions
    y_fit: np.ndarray
    contact: np.ndarray            # frames touching the table (fitted apart)
    segments: tuple                # (first, last + 1) positions of each segment
    window: int                    # half-width m (frames): 2m + 1 frames per fit
    noise: tuple                   # estimated position noise (sigma_x, sigma_y)
    method: str
    bias_x: np.ndarray = field(default_factory=lambda: np.empty(0))   # leading bias estimate
    bias_y: np.ndarray = field(default_factory=lambda: np.empty(0))
    weights: tuple = ()            # (positions, windows, slope weights, value weights)
    centred: np.ndarray = field(default_factory=lambda: np.empty(0, bool))  # full windows
    outliers: np.ndarray = field(default_factory=lambda: np.empty(0, bool))  # left out
    rel_err: np.ndarray = field(default_factory=lambda: np.empty(0))  # error / typical, >= 1

    @property
    def speed(self) -> np.ndarray:
        return np.hypot(self.vx, self.vy)

    @property
    def speed_err(self) -> np.ndarray:
        s = self.speed
        with np.errstate(invalid="ignore", divide="ignore"):
            e = np.hypot(self.vx * self.vx_err, self.vy * self.vy_err) / s
        return np.where(s > 0, e, np.hypot(self.vx_err, self.vy_err))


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


# ---------------------------------------------------------------------------------- pieces

def segments(t, valid, contact=None, *, max_gap: int = 3) -> list[tuple[int, int]]:
    """Runs of positions fitted together, as (first, last + 1): valid, times increasing, one
    contact state, consecutive valid positions at most ``max_gap`` apart (the invalid
    positions inside a run take no part in its fits).

    >>> segments(np.arange(8.0), [1, 1, 1, 0, 1, 1, 1, 1], [0, 0, 0, 0, 0, 1, 1, 1])
    [(0, 5), (5, 8)]
    """
    t = np.asarray(t, float)
    ok = np.asarray(valid, bool) & np.isfinite(t)
    contact = np.zeros(t.size, bool) if contact is None else np.asarray(contact, bool)
    idx = np.flatnonzero(ok)
    out = []
    if not idx.size:
        return out
    start = idx[0]
    for a, b in zip(idx[:-1], idx[1:]):
        if b - a > max_gap or not t[b] > t[a] or contact[b] != contact[a]:
            out.append((int(start), int(a) + 1))
            start = b
    out.append((int(start), int(idx[-1]) + 1))
    return out


def windows(first: int, n: int, m: int) -> np.ndarray:
    """For each position of a segment ``first .. first + n - 1``, its 2m + 1 nearest
    positions in the segment (shifted inwards at the ends so every fit has as many)."""
    k = min(2 * m + 1, n)
    start = np.clip(np.arange(n) - m, 0, n - k)
    return first + start[:, None] + np.arange(k)[None, :]


def local_poly(t: np.ndarray, win: np.ndarray, centres: np.ndarray, order: int = 2,
               w: np.ndarray | None = None):
    """Least-squares weights of local polynomials in time, shape (n, order + 1, k):
    ``W[i, q] @ x[win[i]]`` is the q-th Taylor coefficient about ``t[centres[i]]``;
    ``w`` (shape of ``win``) weights each position of each fit (1 / its variance).

    >>> t = np.array([0.0, 0.9, 2.1, 3.0, 4.2]); win = np.arange(5)[None, :].repeat(5, 0)
    >>> W = local_poly(t, win, np.arange(5))
    >>> bool(np.allclose(W[:, 1] @ (2 * t + 1), 2)), bool(np.allclose(W[:, 0] @ t ** 2, t ** 2))
    (True, True)
    """
    dt = t[win] - t[centres][:, None]
    h = np.maximum(np.abs(dt).max(axis=1), 1e-300)        # scaled for conditioning
    p = order + 1
    V = (dt / h[:, None])[..., None] ** np.arange(p)[None, None, :]
    Vw = V if w is None else V * w[..., None]
    A = np.einsum("nkp,nkq->npq", Vw, V)
    W = np.linalg.solve(A, np.transpose(Vw, (0, 2, 1)))
    return W / (h[:, None, None] ** np.arange(p)[None, :, None])


def noise_sigma(x: np.ndarray, segs) -> float:
    """Position noise from the median absolute third difference within segments (white
    noise gives var = 20 sigma^2; a smooth motion adds only its third derivative dt^3)."""
    d3 = [np.diff(x[_valid_positions(x, a, b)], 3) for a, b in segs]
    d3 = np.concatenate(d3) if d3 else np.empty(0)
    if d3.size < 3:
        return NAN
    return float(1.4826 * np.median(np.abs(d3 - np.median(d3))) / math.sqrt(20.0))


def _valid_positions(x, a: int, b: int) -> np.ndarray:
    return a + np.flatnonzero(np.isfinite(x[a:b]))


def _fit(t, x, y, segs, m: int, order: int = 2, rel=None):
    """Slopes and fitted values of local polynomials of half-width ``m`` in each segment,
    each slope's sum of squared weights (times each position's relative variance ``rel``
    squared) and its bias per unit third derivative."""
    n = t.size
    out = {k: np.full(n, NAN) for k in ("vx", "vy", "xs", "ys", "l2", "b3")}
    out["centred"] = np.zeros(n, bool)
    weights = []
    for a, b in segs:
        pos = _valid_positions(x, a, b)
        if pos.size < order + 2:
            continue
        out["centred"][pos[m:pos.size - m]] = True
        win = pos[windows(0, pos.size, m)]
        r = np.ones(win.shape) if rel is None else rel[win]
        W = local_poly(t, win, pos, order, w=None if rel is None else 1.0 / r ** 2)
        L0, L1 = W[:, 0, :], W[:, 1, :]
        out["vx"][pos] = np.einsum("nk,nk->n", L1, x[win])
        out["vy"][pos] = np.einsum("nk,nk->n", L1, y[win])
        out["xs"][pos] = np.einsum("nk,nk->n", L0, x[win])
        out["ys"][pos] = np.einsum("nk,nk->n", L0, y[win])
        out["l2"][pos] = np.sum((L1 * r) ** 2, axis=1)
        out["b3"][pos] = np.einsum("nk,nk->n", L1, (t[win] - t[pos][:, None]) ** 3) / 6.0
        weights.append((pos, win, L1, L0))
    return out, weights


def _third_derivative(t, x, segs, m_pilot: int) -> np.ndarray:
    """The third time derivative from local quartics (the pilot of the bias estimate)."""
    d3 = np.full(t.size, NAN)
    for a, b in segs:
        pos = _valid_positions(x, a, b)
        if pos.size < 7:
            continue
        win = pos[windows(0, pos.size, max(m_pilot, 3))]
        W = local_poly(t, win, pos, 4)
        d3[pos] = 6.0 * np.einsum("nk,nk->n", W[:, 3, :], x[win])
    return d3


def _pilot(segs) -> int:
    return int(np.clip(max((b - a for a, b in segs), default=0) // 6, 6, 40))


def choose_window(t, x, y, segs, sx: float, sy: float, *, flight=None,
                  max_half: int = MAX_HALF_WINDOW, rel=None) -> tuple[int, dict]:
    """The half-width m that minimises the estimated mean squared error of the velocity
    (variance from the noise plus the squared leading bias) over the frames in ``flight``;
    also returns that cost for every m tried."""
    longest = max((b - a for a, b in segs), default=0)
    top = int(max(2, min(max_half, (longest - 1) // 2)))
    d3x = _third_derivative(t, x, segs, _pilot(segs))
    d3y = _third_derivative(t, y, segs, _pilot(segs))
    flight = np.ones(t.size, bool) if flight is None else np.asarray(flight, bool)
    best, costs = 2, {}
    for m in range(2, top + 1):
        f, _ = _fit(t, x, y, segs, m, rel=rel)
        use = flight & np.isfinite(f["l2"]) & np.isfinite(d3x) & np.isfinite(d3y)
        if not use.any():
            continue
        var = (sx ** 2 + sy ** 2) * f["l2"][use]
        bias2 = (d3x[use] ** 2 + d3y[use] ** 2) * f["b3"][use] ** 2
        costs[m] = float(np.mean(var + bias2))
        if costs[m] < costs.get(best, np.inf):
            best = m
    return best, costs


# ------------------------------------------------------------------------------ the verbs

def _leave_one_out(x, y, f, weights, sx: float, sy: float, rel=None) -> np.ndarray:
    """Each position's distance from the motion fitted through its neighbours, in sigmas:
    the studentized residual r / sqrt(1 - h) of the local fit (h its leverage; the residual
    of a point left out, r / (1 - h), has variance sigma^2 / (1 - h)). The sigma of each
    coordinate is the larger of the given one and the residuals' own robust scale; each
    position's sigma is that times its relative error ``rel``."""
    rx, ry = np.full(x.size, NAN), np.full(x.size, NAN)
    for pos, win, _, L0 in weights:
        h = L0[win == pos[:, None]]
        k = 1.0 / np.sqrt(np.clip(1.0 - h, 1e-3, None))
        if rel is not None:
            k = k / rel[pos]
        rx[pos] = (x[pos] - f["xs"][pos]) * k
        ry[pos] = (y[pos] - f["ys"][pos]) * k
    with np.errstate(all="ignore"):
        mx = 1.4826 * np.nanmedian(np.abs(rx)) if np.isfinite(rx).any() else 0.0
        my = 1.4826 * np.nanmedian(np.abs(ry)) if np.isfinite(ry).any() else 0.0
    return np.hypot(rx / max(sx, mx, 1e-300), ry / max(sy, my, 1e-300))


def tip_velocity(t, x, y, *, valid=None, contact=None, window: int | None = None,
                 noise: tuple[float, float] | None = None, max_gap: int = 3,
                 outlier_sigma: float | None = 6.0, noise_floor: float = 0.0,
                 err=None) -> Velocity:
    """Velocity of the tip from its positions: local quadratics on real times, the window
    chosen from the data (module docstring).

    Parameters
    ----------
    t : array (s)
        Frame times; a frame whose time does not advance past the previous one's is left out.
    x, y : arrays
        Positions (any length unit); NaN where not measured.
    valid : bool array, optional
        Frames to use (default: those with finite positions and times).
    contact : bool array, optional
        Frames where the tip touches the table, fitted apart from the flight.
    window : int, optional
        Half-width m (frames) to impose instead of choosing it.
    noise : (float, float), optional
        Position noise (one sigma) of x and y, instead of the estimate from the data.
    outlier_sigma : float or None
        A position farther than this many sigmas (of the noise, at least ``noise_floor``)
        from the motion fitted through its neighbours is left out and the fit redone: one
        frame where a fibre or a speck fooled the tracker must not spike the speed. The
        positions left out are ``Velocity.outliers``. None keeps every position.
    err : array, optional
        Each position's own one-sigma error (the tracker's), same unit. Frames that claim a
        larger error than the median one weigh less in every fit (1 / variance) and count
        for more in the velocity's error; none weighs more than a typical frame (the noise
        the data show is the floor). None weighs all alike.

    Examples
    --------
    >>> t = np.arange(60) / 1000.0
    >>> rng = np.random.default_rng(0)
    >>> x = 5e5 * t ** 3 + rng.normal(0, 0.002, 60)       # px and s: px/s
    >>> y = -300.0 * t + rng.normal(0, 0.002, 60)
    >>> v = tip_velocity(t, x, y)
    >>> err = np.abs(v.vx - 1.5e6 * t ** 2)
    >>> bool(err.max() < 5 * v.vx_err.max()), 2 <= v.window < 20
    (True, True)
    """
    t = np.asarray(t, float)
    x, y = np.asarray(x, float).copy(), np.asarray(y, float).copy()
    ok = np.isfinite(t) & np.isfinite(x) & np.isfinite(y)
    if valid is not None:
        ok &= np.asarray(valid, bool)
    last = -np.inf
    for i in np.flatnonzero(ok):
        if t[i] > last:
            last = t[i]
        else:
            ok[i] = False
    x[~ok], y[~ok] = NAN, NAN
    contact = np.zeros(t.size, bool) if contact is None else (np.asarray(contact, bool) & ok)
    rel = None
    if err is not None:
        e = np.asarray(err, float)
        typical = np.nanmedian(e[ok]) if np.isfinite(e[ok]).any() else NAN
        if np.isfinite(typical) and typical > 0:
            rel = np.where(np.isfinite(e), np.maximum(e / typical, 1.0), 1.0)
    segs = segments(t, ok, contact, max_gap=max_gap)
    flying = [(a, b) for a, b in segs if not contact[a]] or segs
    if noise is None:
        sx, sy = noise_sigma(x, flying), noise_sigma(y, flying)
        sx, sy = (sx if np.isfinite(sx) else 0.0), (sy if np.isfinite(sy) else 0.0)
    else:
        sx, sy = map(float, noise)
    m = int(window) if window is not None else \
        choose_window(t, x, y, segs, sx, sy, flight=ok & ~contact, rel=rel)[0]
    f, weights = _fit(t, x, y, segs, m, rel=rel)
    out = np.zeros(t.size, bool)
    if outlier_sigma:
        fx, fy = max(sx, noise_floor, 1e-300), max(sy, noise_floor, 1e-300)
        for _ in range(3):
            z = _leave_one_out(x, y, f, weights, fx, fy, rel)
            bad = np.isfinite(z) & (z > outlier_sigma)
            if not bad.any():
                break
            # the worst of each run first: an outlier drags its neighbours' fits too
            worst = bad & (z >= np.maximum(np.r_[z[1:], -np.inf], np.r_[-np.inf, z[:-1]]))
            out |= worst
            x[worst], y[worst] = NAN, NAN
            ok &= ~worst
            contact &= ok
            segs = segments(t, ok, contact, max_gap=max_gap)
            f, weights = _fit(t, x, y, segs, m, rel=rel)
    bx = _third_derivative(t, x, segs, _pilot(segs)) * f["b3"]
    by = _third_derivative(t, y, segs, _pilot(segs)) * f["b3"]
    return Velocity(t=t, x=x, y=y, vx=f["vx"], vy=f["vy"], vx_err=sx * np.sqrt(f["l2"]),
                    vy_err=sy * np.sqrt(f["l2"]), x_fit=f["xs"], y_fit=f["ys"],
                    contact=contact, segments=tuple(segs), window=m, noise=(sx, sy),
                    method=f"local quadratic in time (Savitzky-Golay on real times), "
                           f"{2 * m + 1} frames, window of least estimated error",
                    bias_x=bx, bias_y=by, weights=tuple(weights), centred=f["centred"],
                    outliers=out, rel_err=np.ones(t.size) if rel is None else rel)


def finite_difference(t, x, y, *, valid=None) -> Velocity:
    """The plain central difference (one-sided at the ends of runs): what the common video
    tools do, kept for comparison."""
    t = np.asarray(t, float)
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(t) & np.isfinite(x) & np.isfinite(y)
    if valid is not None:
        ok &= np.asarray(valid, bool)
    vx, vy = np.full(t.size, NAN), np.full(t.size, NAN)
    idx = np.flatnonzero(ok)
    for k, i in enumerate(idx):
        a = idx[k - 1] if k > 0 and i - idx[k - 1] == 1 else i
        b = idx[k + 1] if k + 1 < idx.size and idx[k + 1] - i == 1 else i
        if b > a and t[b] > t[a]:
            vx[i] = (x[b] - x[a]) / (t[b] - t[a])
            vy[i] = (y[b] - y[a]) / (t[b] - t[a])
    nan = np.full(t.size, NAN)
    return Velocity(t=t, x=x, y=y, vx=vx, vy=vy, vx_err=nan, vy_err=nan, x_fit=x, y_fit=y,
                    contact=np.zeros(t.size, bool), segments=(), window=1,
                    noise=(NAN, NAN), method="central finite difference")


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
