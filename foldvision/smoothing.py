"""Smoothing an ordered curve in O(n): a Whittaker-Henderson smoother (banded penalised
least squares), the discrete twin of the cubic smoothing spline.

For samples y_i taken every ``h`` along a parameter, the smoother minimises

    sum_i (y_i - z_i)^2 + (lam / h^4) sum_i (z_{i-1} - 2 z_i + z_{i+1})^2,

i.e. the spline's sum (y - f)^2 + lam * integral f''^2 with the integral as a sum over the
grid (data weight one per unit length of parameter). Its frequency response is
1 / (1 + lam * (2 sin(w h / 2) / h)^4), which tends to the spline's 1 / (1 + lam w^4) for
w h << 1, so ``lam`` has the same meaning as in ``scipy.interpolate.make_smoothing_spline``
(bandwidth about lam^(1/4)). The normal equations are symmetric pentadiagonal: one banded
Cholesky solve (``scipy.linalg.solveh_banded``) for all coordinates at once, where scipy's
smoothing spline spends most of its time setting up divided differences.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import LinAlgError, get_lapack_funcs, solveh_banded

# LAPACK's banded Cholesky, factor and solve: what solveh_banded's pbsv runs, in two steps,
# so that a factor is kept for the next solve of the same size
_PBTRF, _PBTRS = get_lapack_funcs(("pbtrf", "pbtrs"), (np.zeros((3, 4)),))
#: the last few unweighted penalties' factors, by (n, weight): the trace's repair solves
#: the same system two or three times a frame (LAPACK's banded factorisation costs
#: ~0.13 us a row in per-column calls, ~100 us for a 700-point trace)
_FACTORS: dict = {}
_FACTORS_KEPT = 4


def _penalty_bands(n: int, weight: float) -> np.ndarray:
    """Upper banded form (3, n) of I + weight * D2^T D2, D2 the (n-2) x n second difference."""
    d0 = np.zeros(n)
    d1 = np.zeros(n - 1)
    d2 = np.zeros(n - 2)
    # D2^T D2 summed row by row of D2 (coefficients 1, -2, 1 at k, k+1, k+2)
    c = np.array([1.0, -2.0, 1.0])
    for a in range(3):
        d0[a: a + n - 2] += c[a] ** 2
    for a in range(2):
        d1[a: a + n - 2] += c[a] * c[a + 1]
    d2 += c[0] * c[2]
    ab = np.zeros((3, n))
    ab[2] = 1.0 + weight * d0
    ab[1, 1:] = weight * d1
    ab[0, 2:] = weight * d2
    return ab


def _penalty_factor(n: int, weight: float) -> np.ndarray:
    """Upper banded Cholesky factor of I + weight * D2^T D2 (kept for reuse, see _FACTORS)."""
    key = (n, weight)
    c = _FACTORS.get(key)
    if c is None:
        c, info = _PBTRF(_penalty_bands(n, weight), lower=0)
        if info != 0:           # (I + a positive semi-definite penalty: never singular)
            raise LinAlgError(f"whittaker_smooth: the penalty's leading minor {info} is not positive")
        if len(_FACTORS) >= _FACTORS_KEPT:
            _FACTORS.pop(next(iter(_FACTORS)))
        _FACTORS[key] = c
    return c


def whittaker_smooth(y: np.ndarray, *, lam: float, h: float = 1.0,
                     weights: np.ndarray | None = None) -> np.ndarray:
    """Whittaker-Henderson smoothing (second differences) of samples every ``h``.

    ``y`` is (n,) or (n, k): each column is smoothed with the same penalty. ``lam`` as in
    a cubic smoothing spline (units of length^4). ``weights`` (n,), >= 0, weigh the
    samples' misfit (0: the sample is ignored and the curve bridges it); it minimises
    sum w_i (y_i - z_i)^2 + (lam / h^4) sum (second differences of z)^2. Fewer than 4
    samples are returned as is.
    """
    y = np.asarray(y, float)
    n = y.shape[0]
    if n < 4 or lam <= 0:
        return y.copy()
    if not h > 0:
        raise ValueError(f"whittaker_smooth: the sample step h must be positive, got {h!r}")
    if weights is None:
        x, info = _PBTRS(_penalty_factor(n, lam / h**4), y, lower=0)
        if info != 0:
            raise ValueError(f"whittaker_smooth: illegal value in argument {-info} of LAPACK pbtrs")
        return x
    ab = _penalty_bands(n, lam / h**4)
    w = np.asarray(weights, float)
    if w.shape != (n,) or not np.all(w >= 0):
        raise ValueError(f"whittaker_smooth: weights must be {n} values >= 0, got shape {w.shape}")
    ab[2] += w - 1.0                        # the identity's diagonal becomes W
    rhs = y * (w[:, None] if y.ndim == 2 else w)
    return solveh_banded(ab, rhs, check_finite=False)


def smooth_curve(xy: np.ndarray, *, lam: float, step: float = 1.0, h: float = 0.5):
    """Smooth an ordered polyline and resample it every ``step`` of its arc length.

    The points are first laid on a uniform grid of their chord length (every ``h``),
    smoothed there, and the smooth curve's own arc length is used for the output, never
    the count of input points; the last sample is the curve's end. Returns (xy, s, theta, kappa): theta the tangent angle in
    image axes (x right, y down), kappa = d theta / ds.
    """
    xy = np.asarray(xy, float)
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    keep = np.concatenate([[True], np.diff(d) > 1e-6])
    xy, d = xy[keep], d[keep]
    if len(xy) < 4 or d[-1] < 4 * h:
        raise ValueError(f"smooth_curve needs at least 4 distinct points spanning {4 * h} px, "
                         f"got {len(xy)} over {d[-1]:.2f} px")
    n = int(np.ceil(d[-1] / h)) + 1
    grid = np.linspace(0.0, d[-1], n)
    hh = grid[1] - grid[0]
    raw = np.stack([np.interp(grid, d, xy[:, 0]), np.interp(grid, d, xy[:, 1])], 1)
    z = whittaker_smooth(raw, lam=lam, h=hh)
    dz = np.gradient(z, hh, axis=0)
    ddz = np.gradient(dz, hh, axis=0)
    s_grid = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(z, axis=0).T))])
    # every ``step``, and the end itself: b is the last s, and stopping at the last whole
    # step would shorten it by half a step on average
    s_out = np.arange(0.0, s_grid[-1], step)
    if s_grid[-1] - s_out[-1] > 1e-6 * step:
        s_out = np.append(s_out, s_grid[-1])
    out = np.stack([np.interp(s_out, s_grid, z[:, 0]), np.interp(s_out, s_grid, z[:, 1])], 1)
    dx, dy = (np.interp(s_out, s_grid, dz[:, k]) for k in range(2))
    ddx, ddy = (np.interp(s_out, s_grid, ddz[:, k]) for k in range(2))
    speed = np.hypot(dx, dy)
    theta = np.unwrap(np.arctan2(dy, dx))
    kappa = (dx * ddy - dy * ddx) / np.maximum(speed, 1e-12) ** 3
    return out, s_out, theta, kappa
