"""The unfolding speed prefactor C in v* = C sqrt(g l_eg), and the exponent of v* in l_eg.

Each clip gives a peak speed v* (with its own interval) and its sheet's l_eg (with an
uncertainty, zero when the material was given without one). C_i = v*_i / sqrt(g l_i) has
relative error sqrt((sv/v)^2 + (sl/2l)^2); the estimate is their inverse-variance mean.
The exponent p comes from a weighted straight line log v* = log A + p log l_eg (needs two
or more distinct l_eg). Both intervals are parametric bootstraps: every clip's v* and l_eg
are redrawn from their errors and the estimate recomputed, 2000 times, from a fixed seed
(re-running gives the same numbers). Where the clips scatter more than their errors allow
(chi2/dof > 1), the errors are first widened by the Birge ratio sqrt(chi2/dof), so the
interval reflects the scatter actually seen, not only the tracker's own error bars.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .result import FitResult

G = 9.81
N_BOOT = 2000
SEED = 20260613


@dataclass(frozen=True)
class SpeedObservation:
    """One clip: peak speed and l_eg, each with a one-sigma error."""

    v_m_s: float
    v_err_m_s: float
    l_eg_m: float
    l_eg_err_m: float = 0.0
    label: str = ""

    def __post_init__(self):
        for name in ("v_m_s", "l_eg_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{self.label or 'clip'}: {name} must be a positive number, "
                                 f"got {v!r}")
        for name in ("v_err_m_s", "l_eg_err_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{self.label or 'clip'}: {name} must be >= 0, got {v!r}")


def _prefactors(v, l):
    return v / np.sqrt(G * l)


def _c_errors(obs) -> tuple[np.ndarray, np.ndarray]:
    v = np.array([o.v_m_s for o in obs])
    l = np.array([o.l_eg_m for o in obs])
    rel = np.hypot([o.v_err_m_s / o.v_m_s for o in obs],
                   [0.5 * o.l_eg_err_m / o.l_eg_m for o in obs])
    c = _prefactors(v, l)
    return c, c * rel


def _wmean(x, s):
    w = 1.0 / np.square(s)
    return float(np.sum(w * x) / np.sum(w))


def _birge(x, s, model):
    """sqrt(chi2/dof) if above one, else one (and chi2/dof, None with no dof)."""
    dof = x.size - (1 if np.ndim(model) == 0 else 2)
    if dof < 1:
        return 1.0, None
    c2 = float(np.sum(np.square((x - model) / s)) / dof)
    return max(1.0, math.sqrt(c2)), c2


def _check(obs, name, level):
    if not obs:
        return FitResult(name, None, None, level, "bootstrap", "no_data", "no clip with a peak "
                         "speed and an l_eg", 0)
    if any(o.v_err_m_s == 0 for o in obs):
        bad = [o.label for o in obs if o.v_err_m_s == 0]
        return FitResult(name, None, None, level, "bootstrap", "failed",
                         f"clip(s) without a speed uncertainty cannot be weighted: {bad}",
                         len(obs))
    return None


def fit_speed_prefactor(obs: list[SpeedObservation], *, level: float = 0.95,
                        n_boot: int = N_BOOT, seed: int = SEED) -> FitResult:
    """C in v* = C sqrt(g l_eg): inverse-variance mean with a parametric bootstrap interval."""
    obs = list(obs)
    bad = _check(obs, "C", level)
    if bad:
        return bad
    c, sc = _c_errors(obs)
    est = _wmean(c, sc)
    scale, c2 = _birge(c, sc, est)
    rng = np.random.default_rng(seed)
    v = np.array([o.v_m_s for o in obs])
    sv = np.array([o.v_err_m_s for o in obs]) * scale
    l = np.array([o.l_eg_m for o in obs])
    sl = np.array([o.l_eg_err_m for o in obs]) * scale
    vb = v + sv * rng.standard_normal((n_boot, v.size))
    lb = np.maximum(l + sl * rng.standard_normal((n_boot, l.size)), 1e-12)
    cb = _prefactors(vb, lb)
    w = 1.0 / np.square(sc * scale)
    boot = (cb * w).sum(axis=1) / w.sum()
    a = 0.5 * (1 - level)
    lo, hi = (float(q) for q in np.quantile(boot, [a, 1 - a]))
    msg = f"{len(obs)} clip(s); {n_boot} parametric bootstrap replicates, seed {seed}"
    if scale > 1.0:
        msg += f"; errors scaled by the Birge ratio {scale:.2f} (chi2/dof = {c2:.2f})"
    return FitResult("C", est, (lo, hi), level, "bootstrap", "ok", msg, len(obs),
                     {"C_per_clip": c.tolist(), "C_err_per_clip": sc.tolist(),
                      "labels": [o.label for o in obs], "chi2_per_dof": c2,
                      "errors_scaled_by": scale, "n_boot": n_boot, "seed": seed})


def _line(x, y, s):
    """Weighted least squares y = a + p x along the last axis (batches allowed); (a, p)."""
    w = 1.0 / np.square(s)
    sw, sx, sy = w.sum(-1), (w * x).sum(-1), (w * y).sum(-1)
    sxx, sxy = (w * x * x).sum(-1), (w * x * y).sum(-1)
    p = (sw * sxy - sx * sy) / (sw * sxx - sx * sx)
    return (sy - p * sx) / sw, p


def fit_speed_exponent(obs: list[SpeedObservation], *, level: float = 0.95,
                       n_boot: int = N_BOOT, seed: int = SEED) -> FitResult:
    """Exponent p in v* ∝ l_eg^p (the energy scaling says 1/2), parametric bootstrap.

    The l_eg error enters the weights through the slope (effective variance
    (sv/v)^2 + p^2 (sl/l)^2, p iterated from 1/2).
    """
    obs = list(obs)
    bad = _check(obs, "exponent", level)
    if bad:
        return bad
    l = np.array([o.l_eg_m for o in obs])
    if np.unique(np.round(np.log(l), 9)).size < 2:
        return FitResult("exponent", None, None, level, "bootstrap", "no_data",
                         "an exponent needs clips of two or more different l_eg", len(obs))
    v = np.array([o.v_m_s for o in obs])
    rv = np.array([o.v_err_m_s for o in obs]) / v
    rl = np.array([o.l_eg_err_m for o in obs]) / l
    p = 0.5
    for _ in range(3):
        s = np.hypot(rv, p * rl)
        a, p = _line(np.log(l), np.log(v), s)
        a, p = float(a), float(p)
    scale, c2 = _birge(np.log(v), s, a + p * np.log(l))
    rng = np.random.default_rng(seed)
    vb = v * (1 + scale * rv * rng.standard_normal((n_boot, v.size)))
    lb = l * (1 + scale * rl * rng.standard_normal((n_boot, l.size)))
    ok = (vb > 0).all(axis=1) & (lb > 0).all(axis=1)
    _, pb = _line(np.log(lb[ok]), np.log(vb[ok]), np.broadcast_to(s * scale, vb[ok].shape))
    q = 0.5 * (1 - level)
    lo, hi = (float(x) for x in np.quantile(pb, [q, 1 - q]))
    msg = f"{len(obs)} clip(s); {int(ok.sum())} parametric bootstrap replicates, seed {seed}"
    if scale > 1.0:
        msg += f"; errors scaled by the Birge ratio {scale:.2f} (chi2/dof = {c2:.2f})"
    return FitResult("exponent", p, (lo, hi), level, "bootstrap", "ok", msg, len(obs),
                     {"log_prefactor": a, "chi2_per_dof": c2, "errors_scaled_by": scale,
                      "n_boot": n_boot, "seed": seed})
