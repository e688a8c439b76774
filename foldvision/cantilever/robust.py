"""Least squares for neighbouring stations that are not independent: residual correlation
lags, and a robust fit with a Bartlett (HAC) covariance."""
from __future__ import annotations

import numpy as np


def corr_lags(r: np.ndarray, floor: float = 0.2) -> int:
    """Lags (in samples) over which ordered residuals stay correlated above ``floor``."""
    rc = r - r.mean()
    v = float(rc @ rc)
    lag_max = 0
    if v > 0:
        for lag in range(1, len(r) // 2):
            if float(rc[lag:] @ rc[:-lag]) / v < floor:
                break
            lag_max = lag
    return lag_max


def robust_lstsq(X: np.ndarray, b: np.ndarray):
    """Least squares with two rounds of rejecting residuals beyond 3.5 robust sigma; returns
    (coef, covariance) with a Bartlett (HAC) covariance over the correlated lags, so that
    neighbouring stations that share pixels, or a fibre's foot, are not counted as
    independent."""
    keep = np.ones(len(b), bool)
    for _ in range(3):
        coef, *_ = np.linalg.lstsq(X[keep], b[keep], rcond=None)
        r = b - X @ coef
        sig = 1.4826 * float(np.median(np.abs(r[keep] - np.median(r[keep]))))
        new = np.abs(r) <= max(3.5 * sig, 1e-3)
        if np.array_equal(new, keep) or new.sum() < X.shape[1] + 5:
            break
        keep = new
    Xk, rk = X[keep], (b - X @ coef)[keep]
    A = np.linalg.inv(Xk.T @ Xk)
    g = Xk * rk[:, None]
    S = g.T @ g
    lags = corr_lags(rk)
    for lag in range(1, lags + 1):
        w = 1.0 - lag / (lags + 1.0)
        c = g[lag:].T @ g[:-lag]
        S += w * (c + c.T)
    dof = max(len(rk) - X.shape[1], 1)
    cov = A @ S @ A * len(rk) / dof
    return coef, cov
