"""Per-column fits of the lower layer's profile, a blurred band on a blurred step (pass 1
of :func:`foldvision.segment.find_table`): batched Levenberg-Marquardt over all columns at
once, from two seeds (the band as the profile's extreme; the band as what is left after a
sharp step).
"""
from __future__ import annotations

import numpy as np
from scipy.special import ndtr


def _model(p: np.ndarray, r: np.ndarray):
    """Band-on-step profile and its Jacobian; p is (n_cols, 6): B, S, T, r_t, r_b, sigma."""
    B, S, T, rt, rb, sg = (p[:, i : i + 1] for i in range(6))
    zt, zb = (r - rt) / sg, (r - rb) / sg
    Pt, Pb = ndtr(zt), ndtr(zb)
    gt, gb = np.exp(-0.5 * zt * zt) / (np.sqrt(2 * np.pi) * sg), np.exp(-0.5 * zb * zb) / (np.sqrt(2 * np.pi) * sg)
    I = B + (S - B) * Pt + (T - S) * Pb
    J = np.stack([1 - Pt, Pt - Pb, Pb, -(S - B) * gt, -(T - S) * gb,
                  -(S - B) * gt * zt - (T - S) * gb * zb], axis=-1)
    return I, J


def fit_columns(Y: np.ndarray, r: np.ndarray, p0: np.ndarray, iters: int = 20):
    """Batched Levenberg-Marquardt of the band-on-step model, one column per row of Y."""
    p = p0.copy()
    lam = np.full(p.shape[0], 1e-2)
    I, J = _model(p, r)
    cost = np.sum((Y - I) ** 2, axis=1)
    eye = np.eye(6)
    for _ in range(iters):
        res = Y - I
        Jt = J.transpose(0, 2, 1)
        A = Jt @ J
        g = (Jt @ res[..., None])[..., 0]
        diag = np.diagonal(A, axis1=1, axis2=2)
        step = np.linalg.solve(A + lam[:, None, None] * (diag[:, :, None] * eye + 1e-12 * eye),
                               g[..., None])[..., 0]
        trial = p + step
        trial[:, 5] = np.clip(trial[:, 5], 0.3, 20.0)
        lo = np.minimum(trial[:, 3], trial[:, 4])
        hi = np.maximum(trial[:, 3], trial[:, 4])
        trial[:, 3], trial[:, 4] = lo, hi
        It, Jn = _model(trial, r)
        ct = np.sum((Y - It) ** 2, axis=1)
        better = ct < cost
        p[better], I[better], J[better], cost[better] = trial[better], It[better], Jn[better], ct[better]
        lam = np.where(better, lam * 0.3, lam * 10.0)
    return p, cost


def _band_extent(dev: np.ndarray, k: np.ndarray, offs: np.ndarray):
    """Top and bottom of the run around index k where dev exceeds half of dev[k]."""
    idx = np.arange(dev.shape[1])[None, :]
    peak = dev[np.arange(dev.shape[0]), k]
    inside = dev > 0.5 * peak[:, None]
    above = np.where(~inside & (idx < k[:, None]), idx, -1).max(1)
    below = np.where(~inside & (idx > k[:, None]), idx, dev.shape[1]).min(1)
    n = dev.shape[1] - 1
    return offs[np.clip(above + 1, 0, n)] - 0.5, offs[np.clip(below - 1, 0, n)] + 0.5


def seed_extreme(Y, offs, B0, T0, n4, polarity):
    """Seed: the band is the profile's extreme beyond both levels (a sheet darker than
    both background and table, or brighter than both)."""
    mid = Y[:, n4:-n4]
    k = (np.argmin(mid, 1) if polarity < 0 else np.argmax(mid, 1)) + n4
    S0 = Y[np.arange(Y.shape[0]), k]
    ref = np.where(polarity < 0, np.minimum(B0, T0), np.maximum(B0, T0))
    rt0, rb0 = _band_extent(polarity * (Y - ref[:, None]), k, offs)
    return np.stack([B0, S0, T0, rt0, rb0, np.full_like(B0, 0.8)], 1)


def seed_step_excess(Y, offs, B0, T0, n4, polarity, width):
    """Seed: the band is the excursion left after a sharp step at the half-level crossing
    (a thin dark sheet on a darker table is no extreme of the profile, but is this)."""
    idx = np.arange(Y.shape[1])[None, :]
    cross = np.argmin(np.abs(Y - 0.5 * (B0 + T0)[:, None])[:, n4:-n4], axis=1) + n4
    step = np.where(idx < cross[:, None], B0[:, None], T0[:, None])
    dev = polarity * (Y - step)
    near = np.abs(idx - cross[:, None]) <= width + 6
    k = np.argmax(np.where(near, dev, -np.inf), axis=1)
    S0 = np.where(k < cross, B0, T0) + polarity * dev[np.arange(Y.shape[0]), k]
    rt0, rb0 = _band_extent(dev, k, offs)
    return np.stack([B0, S0, T0, rt0, rb0, np.full_like(B0, 0.8)], 1)
