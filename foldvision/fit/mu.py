"""Static friction mu from the last stable gaps of gap sweeps, by profile likelihood.

A sweep lowers the gap step by step; coming down from delta_+ the end's friction ratio
|n_x| / n_y grows until it reaches mu, where the end slips (theory:
:func:`foldvision.theory.slip`, with the sweep's own end height h / l_eg). The threshold
T(mu) falls monotonically with mu, from delta_+ at mu = 0 to delta_- at mu_flip = 0.392;
above mu_flip the fold flips before it can slip, so T no longer depends on mu.

What one sweep says about its threshold T, given its last stable gap x (measured, sigma):

``"slipped"``
    The next step slipped. Without the next gap measured, x is read as a measurement of T
    (the paper's reading: the last stable gap *is* the threshold, to one gap step; it
    overestimates T by up to that step, which the interval does not contain). With the
    next gap ``next_delta`` measured, T lies in (next_delta, x]: interval-censored.
``"not_slipped"``
    The smallest gap filmed was still stable: T <= x, so mu >= mu(x) -- a lower bound on
    mu, never a number (a sweep that stopped early says nothing about how far it could
    have gone).
A slipped sweep whose last gap is at or below delta_- reached the flip without slipping:
it too gives only mu >= mu_flip and is treated as ``"not_slipped"`` (censored), not as a
number -- its likelihood is flat for every mu above mu_flip.

Likelihoods (sigma scaled by the Birge ratio when the point observations scatter more
than their errors say): point N(x; T(mu), sigma); lower bound P(T <= x) = Phi((x - T)/sigma);
interval Phi((x - T)/sigma) - Phi((next - T)/sigma_next). The interval is where
-2 log L rises 3.84 (95%) above its minimum; a side where it never rises is unbounded.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq, minimize_scalar
from scipy.stats import chi2, norm

from .result import FitResult

#: mu searched in [0, MU_MAX]; above mu_flip the likelihood is flat, so MU_MAX only has to
#: lie beyond it (a friction coefficient of 1.5 is far past anything a sheet on itself has)
MU_MAX = 1.5
_GRID = 40


@dataclass(frozen=True)
class SweepEnd:
    """How one sweep ended, in units of its l_eg."""

    delta_over_l: float                 # last stable gap
    err_over_l: float                   # its one-sigma uncertainty (> 0)
    end_height_over_l: float = 0.0      # h / l_eg: the end rests one thickness up
    ended: str = "slipped"              # "slipped" or "not_slipped"
    next_delta_over_l: float | None = None
    next_err_over_l: float | None = None
    label: str = ""

    def __post_init__(self):
        if self.ended not in ("slipped", "not_slipped"):
            raise ValueError(f"{self.label or 'sweep'}: ended must be 'slipped' or "
                             f"'not_slipped', got {self.ended!r}")
        for name in ("delta_over_l", "err_over_l", "end_height_over_l"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"{self.label or 'sweep'}: {name} must be a finite number, "
                                 f"got {v!r}")
        if self.err_over_l <= 0:
            raise ValueError(f"{self.label or 'sweep'}: err_over_l must be > 0 (an unknown "
                             f"uncertainty cannot be weighted), got {self.err_over_l!r}")


@lru_cache(maxsize=32)
def threshold_curve(end_height: float) -> PchipInterpolator:
    """T(mu) on [0, mu_flip] for a raised end, monotone (PCHIP through exact slip solves).

    With a raised end the threshold is solved only below the thin sheet's mu_flip; above it
    T is held at its value there (the raised end's own flip is not solved by the theory).
    """
    from ..theory import flip, slip

    mu_flip = flip().friction_ratio
    mus = np.linspace(0.0, mu_flip * (1 - 1e-9), _GRID)
    gaps = np.array([slip(m, end_height=end_height).delta for m in mus])
    if not np.all(np.isfinite(gaps)) or np.any(np.diff(gaps) >= 0):
        raise RuntimeError(f"slip threshold not monotone in mu at end height {end_height!r}")
    return PchipInterpolator(mus, gaps, extrapolate=False)


def threshold_gap(mu, end_height: float = 0.0) -> np.ndarray:
    """T(mu) in l_eg, vectorised; held at the flip value above mu_flip."""
    curve = threshold_curve(float(end_height))
    mu = np.clip(np.asarray(mu, float), 0.0, curve.x[-1])
    return curve(mu)


def mu_at_gap(delta: float, end_height: float = 0.0) -> float:
    """Inverse of :func:`threshold_gap`: nan outside [T(mu_flip), T(0)]."""
    curve = threshold_curve(float(end_height))
    lo, hi = float(curve(curve.x[-1])), float(curve(0.0))
    if not lo <= delta <= hi:
        return math.nan
    return float(brentq(lambda m: float(curve(m)) - delta, 0.0, curve.x[-1], xtol=1e-12))


def _classify(ends: list[SweepEnd]) -> list[str]:
    """Each sweep's likelihood: 'point', 'lower' or 'interval' (see the module docstring)."""
    kinds = []
    for e in ends:
        flip_gap = float(threshold_gap(10.0, e.end_height_over_l))
        if e.ended == "not_slipped" or e.delta_over_l <= flip_gap:
            kinds.append("lower")
        elif e.next_delta_over_l is not None:
            kinds.append("interval")
        else:
            kinds.append("point")
    return kinds


def _nll(mu, ends, kinds, scale):
    """-log L at ``mu`` (a number or an array of them), constants dropped."""
    mu = np.asarray(mu, float)
    total = np.zeros(mu.shape)
    for e, k in zip(ends, kinds):
        T = threshold_gap(mu, e.end_height_over_l)
        s = e.err_over_l * scale
        if k == "point":
            total += 0.5 * np.square((e.delta_over_l - T) / s)
        elif k == "lower":
            total -= norm.logcdf((e.delta_over_l - T) / s)
        else:
            s2 = (e.next_err_over_l or e.err_over_l) * scale
            p = norm.cdf((e.delta_over_l - T) / s) - norm.cdf((e.next_delta_over_l - T) / s2)
            total -= np.log(np.maximum(p, 1e-300))
    return total if total.ndim else float(total)


def _profile(ends, kinds, scale, level):
    """MLE and the profile-likelihood interval on [0, MU_MAX]."""
    grid = np.linspace(0.0, MU_MAX, 601)
    nll = _nll(grid, ends, kinds, scale)
    i = int(np.argmin(nll))
    lo_b, hi_b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    best = minimize_scalar(lambda m: _nll(m, ends, kinds, scale), bounds=(lo_b, hi_b),
                           method="bounded", options={"xatol": 1e-10})
    mu_hat, nll_min = (best.x, best.fun) if best.fun <= nll[i] else (grid[i], nll[i])
    cut = 0.5 * chi2.ppf(level, 1)

    def excess(m):
        return _nll(m, ends, kinds, scale) - nll_min - cut

    def edge(side):
        pts = grid[grid < mu_hat][::-1] if side < 0 else grid[grid > mu_hat]
        prev = mu_hat
        for m in pts:
            if excess(m) > 0:
                return float(brentq(excess, min(prev, m), max(prev, m), xtol=1e-10))
            prev = m
        return -math.inf if side < 0 else math.inf

    return float(mu_hat), float(nll_min), edge(-1), edge(+1)


def fit_mu(ends: list[SweepEnd], *, level: float = 0.95) -> FitResult:
    """Friction coefficient from how sweeps ended (profile likelihood).

    >>> from foldvision.theory import slip_gap
    >>> gaps = [slip_gap(0.28)] * 2
    >>> r = fit_mu([SweepEnd(g, 0.01) for g in gaps])
    >>> round(r.estimate, 3), r.status
    (0.28, 'ok')
    """
    ends = list(ends)
    if not ends:
        return FitResult("mu", None, None, level, "profile likelihood", "no_data",
                         "no sweep with a last stable gap", 0)
    kinds = _classify(ends)
    n_point = kinds.count("point")
    scale, chi2_dof = 1.0, None
    mu_hat, _, lo, hi = _profile(ends, kinds, 1.0, level)
    if n_point >= 2:
        z = [(e.delta_over_l - float(threshold_gap(mu_hat, e.end_height_over_l))) / e.err_over_l
             for e, k in zip(ends, kinds) if k == "point"]
        chi2_dof = float(np.sum(np.square(z)) / (n_point - 1))
        if chi2_dof > 1.0:
            # the sweeps scatter more than their errors say: widen them all alike (Birge)
            scale = math.sqrt(chi2_dof)
            mu_hat, _, lo, hi = _profile(ends, kinds, scale, level)
    details = {"kinds": kinds, "labels": [e.label for e in ends],
               "chi2_per_dof": chi2_dof, "errors_scaled_by": scale,
               "mu_per_sweep": [mu_at_gap(e.delta_over_l, e.end_height_over_l) for e in ends],
               "mu_flip": float(threshold_curve(0.0).x[-1])}
    counts = ", ".join(f"{kinds.count(k)} {k}" for k in ("point", "interval", "lower")
                       if kinds.count(k))
    lo = max(lo, 0.0)                   # mu >= 0: an edge that never rises stops there
    if math.isfinite(hi):
        msg = f"{len(ends)} sweep(s) ({counts})"
        if scale > 1.0:
            msg += f"; errors scaled by the Birge ratio {scale:.2f} (chi2/dof = {chi2_dof:.2f})"
        return FitResult("mu", mu_hat, (lo, hi), level, "profile likelihood", "ok", msg,
                         len(ends), details)
    if lo > 0.0:
        return FitResult("mu", None, (lo, math.inf), level, "profile likelihood", "lower_bound",
                         f"only a lower bound ({counts}): any larger mu fits as well (above mu_flip "
                         f"= {details['mu_flip']:.4f} the fold flips before it can slip)",
                         len(ends), details)
    return FitResult("mu", None, (lo, hi), level, "profile likelihood", "failed",
                     f"the likelihood does not bound mu on either side ({counts})", len(ends),
                     details)
