"""Tip positions -> velocity and speed, each with its uncertainty.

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

Weights: a position whose own error (the tracker's, ``err``) is larger than the typical one
weighs 1 / its variance in every fit; none weighs more than a typical frame. On a clip with
fibres and dust at the tip (``foldvision bench track``, l22_fibres_dust) the spoiled frames
claim 0.2-1 px against a median 0.03 px; unweighted, v* came out 4.3% high, weighted 0.06% low.

The peak speed and its interval: :mod:`foldvision.speed.peak`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

NAN = float("nan")
#: the largest half-width of the window considered, frames
MAX_HALF_WINDOW = 40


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
                    method=f"local quadratic in time (Savitzky-Golay on the frames' times"
                           f"{', weighted by each position error' if rel is not None else ''}), "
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


