"""l_eg from the shape of a fold at a measured gap (a whole-shape fit, in columns of its own).

A soft fold at gap delta has one free parameter once the gap is known: l_eg. For a trial
l, the theory's fold at delta / l (:func:`foldvision.theory.solve_fold`, with the sheet's
thickness as ``end_height = t / l``), scaled by l, is laid over the measured centreline
(mm, in the table frame: x from the lift-off, y above the lower layer's centreline); the
misfit is the RMS distance from the measured points to that curve, with the measured
curve free to slide along the table by up to 0.1 l (its origin is the kernel's lift-off,
whose error must not read as a change of shape). l is the minimiser, a
bounded 1-D search (a coarse scan first: the misfit need not be convex far from it).

Uncertainty: the profile of the residual. With sigma^2 = RSS_min / (N_eff - 1), the 95%
interval is where RSS(l) - RSS_min <= 3.84 sigma^2 (chi^2 with one degree of freedom);
N_eff counts one point per ``correlation_mm`` of arc (a smoothed centreline sampled every
pixel does not have independent points). Frames are combined with inverse-variance weights;
the error is the larger of the propagated one and the frames' scatter (standard error of
the weighted mean), and the 95% interval uses Student's t for the number of frames.

Circularity (DESIGN.md): this fit uses the whole fold solution, so it must never feed back
into b or delta: it lives in its own columns (``l_eg_fit_mm``, ``l_eg_fit_err_mm``,
``shape_residual_mm``) and in ``results.l_eg_fit``, with its residual, which also flags
frames the ideal theory does not describe.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize_scalar
from scipy.spatial import cKDTree
from scipy.stats import t as student_t

from ..theory import solve_fold

#: the gap range the search may put delta / l in: from just above the flip (no fold below
#: delta_- = 1.21) to well past delta_+ = 2.48 (the end lying flat, a dead length)
DELTA_OVER_L_RANGE = (1.22, 3.6)
CHI2_1_95 = 3.841458820694124
METHOD = ("whole-shape fit: the theory's fold at the measured gap, scaled by l, against the "
          "centreline; 95% CI from the profile of the residual (chi2_1, one point per "
          "correlation length)")


@dataclass(frozen=True)
class ShapeFit:
    """One frame's l_eg from its shape (mm); ``status`` "ok" or why not."""

    status: str
    message: str
    l_eg_mm: float = math.nan
    l_eg_err_mm: float = math.nan
    ci_mm: tuple = (math.nan, math.nan)
    residual_mm: float = math.nan       # RMS point-to-curve distance at the best l
    n_points: int = 0
    delta_over_l: float = math.nan
    n_solves: int = 0

    @property
    def success(self) -> bool:
        return self.status == "ok"


def theory_curve(delta_mm: float, l_mm: float, thickness_mm: float = 0.0,
                 n_points: int = 1500) -> np.ndarray | None:
    """The theory's fold at gap ``delta_mm`` for l_eg = ``l_mm``: (n, 2) x, y in mm, lift-off
    at 0, end at x = -delta (a dead length past delta_+ lies flat at the end height)."""
    sol = solve_fold(delta=delta_mm / l_mm, end_height=thickness_mm / l_mm)
    if not sol.success or not sol.is_fold:
        return None
    smp = sol.sample(n_points)
    xy = np.stack([smp["x"], smp["y"]], 1) * l_mm
    dead = float(getattr(sol, "dead_length", 0.0) or 0.0) * l_mm
    if dead > 0:
        x_end = xy[-1, 0]
        flat = np.stack([np.linspace(x_end, x_end - dead, 50), np.full(50, xy[-1, 1])], 1)
        xy = np.vstack([xy, flat[1:]])
    return xy


def _orient(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Measured points with the end at negative x, as the theory's (mirrored otherwise):
    the end lies a gap past the lift-off, on the side away from the nose."""
    sign = -1.0 if np.median(x[-max(3, x.size // 10):]) > 0 else 1.0
    return np.stack([sign * x, y], 1)


def fit_shape_l_eg(x_mm, y_mm, delta_mm: float, *, thickness_mm: float = 0.0,
                   correlation_mm: float | None = None, l_bounds_mm=None) -> ShapeFit:
    """Fit l_eg to one measured fold centreline at gap ``delta_mm`` (module docstring).

    Parameters
    ----------
    x_mm, y_mm : arrays
        The centreline in the table frame, ordered from the lift-off (x = 0) to the end.
    delta_mm : float
        The measured gap (lift-off to touch-down).
    thickness_mm : float
        The sheet's thickness (the end rests on the lower layer's top surface).
    correlation_mm : float, optional
        Arc length over which neighbouring points are not independent (default: the
        points' median spacing x 4).
    l_bounds_mm : (lo, hi), optional
        Search range for l; default delta / 3.6 .. delta / 1.22.

    Examples
    --------
    >>> xy = theory_curve(30.0, 20.0)
    >>> f = fit_shape_l_eg(xy[::10, 0], xy[::10, 1], 30.0)
    >>> f.status, round(f.l_eg_mm, 3)
    ('ok', 20.0)
    """
    x = np.asarray(x_mm, float)
    y = np.asarray(y_mm, float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"x_mm and y_mm must be 1-D arrays of one length, got {x.shape} and "
                         f"{y.shape}")
    good = np.isfinite(x) & np.isfinite(y)
    x, y = x[good], y[good]
    if not (math.isfinite(delta_mm) and delta_mm > 0):
        return ShapeFit("bad_input", f"delta_mm must be a positive gap, got {delta_mm!r}")
    if x.size < 10:
        return ShapeFit("bad_input", f"a centreline of {x.size} finite points is too short to "
                                     f"fit (need 10 or more)")
    P = _orient(x, y)
    seg = np.hypot(*np.diff(P, axis=0).T)
    corr = correlation_mm if correlation_mm else 4.0 * float(np.median(seg))
    n_eff = max(float(seg.sum()) / max(corr, 1e-12), 3.0)
    lo, hi = l_bounds_mm or (delta_mm / DELTA_OVER_L_RANGE[1], delta_mm / DELTA_OVER_L_RANGE[0])
    solves = [0]
    cache: dict[float, float] = {}

    def rss(l: float) -> float:
        key = round(float(l), 12)
        if key not in cache:
            solves[0] += 1
            curve = theory_curve(delta_mm, l, thickness_mm)
            if curve is None:
                cache[key] = math.inf
            else:
                tree = cKDTree(curve)

                def at(x0):
                    d, _ = tree.query(P + np.array([x0, 0.0]))
                    return float(d @ d)

                # the measured curve may sit a little along the table from the theory's:
                # its origin is the kernel's lift-off, whose error would otherwise be read
                # as a change of shape; the offset is a nuisance, minimised out for each l
                # (within a tenth of l; the gap, from the same contacts, is kept as measured)
                r = minimize_scalar(at, bounds=(-0.1 * l, 0.1 * l), method="bounded",
                                    options={"xatol": 1e-4 * l})
                cache[key] = min(float(r.fun), at(0.0))
        return cache[key]

    grid = np.geomspace(lo, hi, 13)
    vals = np.array([rss(g) for g in grid])
    if not np.isfinite(vals).any():
        return ShapeFit("theory_failed", f"the theory gave no fold at delta = {delta_mm:g} mm "
                                         f"for any l in [{lo:.4g}, {hi:.4g}] mm",
                        n_solves=solves[0])
    i = int(np.argmin(vals))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = minimize_scalar(rss, bounds=(a, b), method="bounded",
                          options={"xatol": 1e-6 * delta_mm})
    l_best = float(res.x)
    r_min = rss(l_best)
    N = P.shape[0]
    rms = math.sqrt(r_min / N)
    sigma2 = r_min / N * n_eff / max(n_eff - 1.0, 1.0)      # per effective point
    # the profile: RSS scaled to effective points, interval where it rises by chi2_1(95%)
    scale = n_eff / N
    target = CHI2_1_95 * sigma2

    def excess(l):
        return (rss(l) - r_min) * scale - target

    edges = []
    for bound in (lo, hi):
        try:
            if excess(bound) > 0:
                edges.append(brentq(excess, *sorted((l_best, bound)), xtol=1e-6 * delta_mm))
            else:
                edges.append(math.nan)
        except ValueError:
            edges.append(math.nan)
    ci = (edges[0], edges[1])
    at_bound = min(l_best - lo, hi - l_best) < 1e-3 * l_best
    half = 0.5 * (ci[1] - ci[0]) if all(map(math.isfinite, ci)) else math.nan
    err = half / 1.959963984540054 if math.isfinite(half) else math.nan
    if at_bound:
        return ShapeFit("at_bound", f"the best l ({l_best:.4g} mm) is at the edge of the search "
                                    f"range [{lo:.4g}, {hi:.4g}] mm: the shape does not fix l",
                        l_best, err, ci, rms, N, delta_mm / l_best, solves[0])
    if not math.isfinite(err):
        return ShapeFit("no_interval", "the residual does not rise enough within the search "
                                       "range to bound l", l_best, err, ci, rms, N,
                        delta_mm / l_best, solves[0])
    return ShapeFit("ok", f"l_eg = {l_best:.4g} +- {err:.2g} mm, RMS misfit {rms:.3g} mm",
                    l_best, err, ci, rms, N, delta_mm / l_best, solves[0])


@dataclass(frozen=True)
class CombinedFit:
    status: str
    message: str
    l_eg_mm: float | None = None
    l_eg_err_mm: float | None = None
    ci_mm: tuple = (None, None)
    n_frames: int = 0
    scatter_mm: float | None = None
    frames: list = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status == "ok"


def combine_frames(fits: list[ShapeFit]) -> CombinedFit:
    """Inverse-variance weighted l_eg over the frames whose fit is ok (module docstring)."""
    ok = [f for f in fits if f.success and f.l_eg_err_mm > 0]
    if not ok:
        why = ", ".join(sorted({f.status for f in fits})) or "no frames"
        return CombinedFit("no_ok_frames", f"no frame gave an l_eg from its shape ({why})")
    v = np.array([f.l_eg_mm for f in ok])
    e = np.array([f.l_eg_err_mm for f in ok])
    w = 1.0 / e ** 2
    mean = float(np.sum(w * v) / np.sum(w))
    prop = float(1.0 / math.sqrt(np.sum(w)))
    n = len(ok)
    if n > 1:
        var = float(np.sum(w * (v - mean) ** 2) / np.sum(w) * n / (n - 1))
        scatter = math.sqrt(var)
        sem = scatter / math.sqrt(n)
        err = max(prop, sem)
        q = float(student_t.ppf(0.975, n - 1))
    else:
        scatter, err, q = None, prop, 1.959963984540054
    ci = (mean - q * err, mean + q * err) if n > 1 else ok[0].ci_mm
    return CombinedFit("ok", f"l_eg = {mean:.4g} +- {err:.2g} mm from {n} frame(s)", mean, err,
                       (float(ci[0]), float(ci[1])), n, scatter)
