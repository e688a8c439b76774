"""The lower layer's line from all columns at once (variable projection).

One sheet, one camera: the lower layer's thickness t and its edges' blur sigma are the same
in every column, and its centre lies on one straight line c(x) = a + b (x - x_mid). Only the
grey levels (background B, sheet S, table T) change from column to column (illumination
gradients, vignetting). The band-on-step profile

    I(r) = B (1 - Phi_t) + S (Phi_t - Phi_b) + T Phi_b,   Phi_{t,b} = Phi((r - c -/+ t/2) / sigma)

is linear in (B, S, T), so for given (a, b, t, sigma) each column's levels are a 3 x 3
least-squares solve, and only four parameters are searched (Gauss-Newton with a
Levenberg-Marquardt damping, forward-difference Jacobian of the projected residual).

Why not a fit per column and a line through the per-column centres: when the sheet's grey
is close to the table's (a dark sheet on a dark table), a single column cannot tell the
layer's bottom edge from noise, t and S trade off, and the centres scatter by pixels (the
line ended 4 px off at 5% noise on a 2.2 px sheet). Shared t and sigma tie every column's
bottom edge to its visible top edge.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr


@dataclass(frozen=True)
class LayerFit:
    """Result of :func:`fit_layer_line` (rows and columns in frame pixels)."""

    success: bool
    message: str
    a: float                 # row of the layer's centre at column x_mid
    b: float                 # slope d row / d column
    thickness: float         # across the band, in the column direction (px)
    sigma: float             # edge blur, in the column direction (px)
    levels: np.ndarray       # (n_cols, 3) B, S, T per column
    rms: np.ndarray          # (n_cols,) residual rms per column
    used: np.ndarray         # (n_cols,) columns kept in the final fit
    cost: float = np.inf     # final sum of squares over the used columns (with the prior)


def _design(r: np.ndarray, centre: np.ndarray, t: float, s: float,
            bare: np.ndarray | None = None) -> np.ndarray:
    """(n_cols, n_r, 3) basis of B, S, T for band centres ``centre`` (n_cols,). In the
    ``bare`` columns (the table beside the fold) there is no band: the background meets
    the table at the layer's bottom edge, and the S basis is zero."""
    pt = ndtr((r - (centre[:, None] - 0.5 * t)) / s)
    pb = ndtr((r - (centre[:, None] + 0.5 * t)) / s)
    if bare is not None and bare.any():
        pt = np.where(bare[:, None], pb, pt)
    return np.stack([1.0 - pt, pt - pb, pb], axis=-1)


def _bare_levels(lv: np.ndarray, bare: np.ndarray | None) -> np.ndarray:
    """Levels with S := B in the bare columns (no band there; the model is then
    B (1 - Phi_b) + T Phi_b, and its derivatives follow from the band's with S = B)."""
    if bare is not None and bare.any():
        lv = lv.copy()
        lv[bare, 1] = lv[bare, 0]
    return lv


def _project(Y: np.ndarray, X: np.ndarray, s_range: tuple[float, float] | None = None):
    """Per-column least-squares levels and residuals (ridge 1e-9 keeps a vanishing band
    column solvable). With ``s_range`` the sheet's grey S is held inside it (re-solved for
    B and T with S at the bound where the free solution leaves it)."""
    Xt = X.transpose(0, 2, 1)
    A = Xt @ X + 1e-9 * np.eye(3)
    lv = np.linalg.solve(A, Xt @ Y[..., None])[..., 0]
    if s_range is not None:
        out = (lv[:, 1] < s_range[0]) | (lv[:, 1] > s_range[1])
        if out.any():
            s_fix = np.clip(lv[out, 1], *s_range)
            Xo = X[out][:, :, [0, 2]]
            Yo = Y[out] - s_fix[:, None] * X[out][:, :, 1]
            Xot = Xo.transpose(0, 2, 1)
            bt = np.linalg.solve(Xot @ Xo + 1e-9 * np.eye(2), Xot @ Yo[..., None])[..., 0]
            lv[out] = np.stack([bt[:, 0], s_fix, bt[:, 1]], 1)
    return lv, Y - (X @ lv[..., None])[..., 0]


def fit_layer_line(Y: np.ndarray, rows: np.ndarray, cols: np.ndarray, *, x_mid: float,
                   a0: float, b0: float, t0: float, s0: float, iterations: int = 30,
                   outlier_factor: float = 3.0,
                   t_prior: tuple[float, float] | None = None,
                   s_range: tuple[float, float] | None = None,
                   bare: np.ndarray | None = None) -> LayerFit:
    """Fit the band-on-step profile of every column jointly.

    ``Y`` (n_cols, n_r) are grey profiles down the columns ``cols`` at absolute rows
    ``rows`` (n_cols, n_r). Columns whose residual exceeds ``outlier_factor`` times the
    median (a foot of the loop, a fibre, dust in the window) are dropped and the fit
    repeated once. ``t_prior`` = (mean, sd) adds a Gaussian prior on the thickness,
    weighted like one pixel per column: it decides t where the data leave it loose, and
    pulls a well-measured t by (sd_data / sd_prior)^2 of the disagreement.
    ``s_range`` bounds the sheet's grey: a band at about twice its blur or thinner trades
    thickness for contrast along a nearly flat valley, and without a bound it slides to a
    grey no pixel of the frame has (measured: a 1.83 px layer read as 0.55 px at S = -0.48
    on a 0..1 frame, its centre 0.16 px off; bounded, 0.01 px).
    ``bare`` marks columns of the bare table beside the fold: the table's surface there is
    the same line as the layer's bottom edge (the sheet lies on it), a plain step at
    centre + t / 2. They fix the bottom edge where the sheet's grey is the table's and the
    layer's own columns show only its top edge (their levels report S = B).
    """
    Y = np.asarray(Y, float)
    rows = np.asarray(rows, float)
    xc = np.asarray(cols, float) - x_mid
    bare = np.zeros(len(xc), bool) if bare is None else np.asarray(bare, bool)
    used = np.ones(len(xc), bool)
    p = np.array([a0, b0, max(t0, 0.2), max(s0, 0.3)], float)

    noise = [None]

    def residual(q, m):
        centre = q[0] + q[1] * xc[m]
        X = _design(rows[m], centre, q[2], q[3], bare[m])
        lv, res = _project(Y[m], X, s_range)
        if t_prior is not None:
            if noise[0] is None:
                noise[0] = float(np.sqrt(np.mean(res * res)))
            # as heavy as one pixel per column: the prior must outweigh a shading under
            # the table's edge (which a loose t would absorb), not the layer's own edges
            prior = noise[0] * np.sqrt(m.sum()) * (q[2] - t_prior[0]) / t_prior[1]
            res = np.concatenate([res.ravel(), [prior]])
        return lv, res

    message = "converged"
    for round_ in range(2):
        lam = 1e-3
        _, res = residual(p, used)
        cost = float(np.sum(res * res))
        for _ in range(iterations):
            J = _jacobian(Y[used], rows[used], xc[used], p, s_range, bare[used])
            if t_prior is not None:
                prior_row = np.zeros((1, 4))
                prior_row[0, 2] = noise[0] * np.sqrt(used.sum()) / t_prior[1]
                J = np.vstack([J, prior_row])
            A = J.T @ J
            g = J.T @ np.ravel(res)
            improved = done = False
            for _ in range(6):
                dp = -np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), g)
                q = p + dp
                q[2] = np.clip(q[2], 0.05, 200.0)
                q[3] = np.clip(q[3], 0.3, 20.0)
                _, res_q = residual(q, used)
                c_q = float(np.sum(res_q * res_q))
                if c_q < cost:
                    done = cost - c_q < 1e-7 * max(cost, 1e-12)
                    p, res, lam, improved, cost = q, res_q, lam * 0.3, True, c_q
                    break
                lam *= 10.0
            if not improved or done:
                break
        else:
            message = "iteration limit reached"
        if round_ == 1:
            break
        n_r = Y.shape[1]
        body = np.ravel(res)[: used.sum() * n_r].reshape(used.sum(), n_r)
        rms_used = np.sqrt(np.mean(body * body, axis=1))
        keep = rms_used <= outlier_factor * np.median(rms_used)
        if keep.all() or keep.sum() < 6:
            break
        idx = np.flatnonzero(used)
        used[idx[~keep]] = False
    centre = p[0] + p[1] * xc
    lv_all, res_all = _project(Y, _design(rows, centre, p[2], p[3], bare), s_range)
    lv_all = _bare_levels(lv_all, bare)
    rms = np.sqrt(np.mean(res_all * res_all, axis=1))
    ok = bool(np.all(np.isfinite(p)) and used.sum() >= 6)
    return LayerFit(success=ok, message=message if ok else "too few columns or a non-finite fit",
                    a=float(p[0]), b=float(p[1]), thickness=float(p[2]), sigma=float(p[3]),
                    levels=lv_all, rms=rms, used=used, cost=cost)


def _jacobian(Y, rows, xc, p, s_range, bare=None) -> np.ndarray:
    """Jacobian of the projected residual in (a, b, t, sigma), Kaufman's approximation:
    the model's derivative at fixed levels, with its part inside each column's span of
    (B, S, T) basis projected out (one analytic pass instead of four finite differences)."""
    a, b, t, s = p
    centre = a + b * xc
    zt = (rows - (centre[:, None] - 0.5 * t)) / s
    zb = (rows - (centre[:, None] + 0.5 * t)) / s
    gt = np.exp(-0.5 * zt * zt) / (np.sqrt(2 * np.pi) * s)
    gb = np.exp(-0.5 * zb * zb) / (np.sqrt(2 * np.pi) * s)
    if bare is not None and bare.any():
        zt = np.where(bare[:, None], zb, zt)
        gt = np.where(bare[:, None], gb, gt)
    X = np.stack([1.0 - ndtr(zt), ndtr(zt) - ndtr(zb), ndtr(zb)], axis=-1)
    lv, _ = _project(Y, X, s_range)
    lv = _bare_levels(lv, bare)
    kt = (lv[:, 1] - lv[:, 0])[:, None]          # dI/dPhi_t = S - B
    kb = (lv[:, 2] - lv[:, 1])[:, None]          # dI/dPhi_b = T - S
    dc = -(kt * gt + kb * gb)                    # d model / d centre
    dt = 0.5 * (kt * gt - kb * gb)
    ds = -(kt * gt * zt + kb * gb * zb)
    D = np.stack([dc, dc * xc[:, None], dt, ds], axis=-1)          # (n_cols, n_r, 4)
    Xt = X.transpose(0, 2, 1)
    proj = X @ np.linalg.solve(Xt @ X + 1e-9 * np.eye(3), Xt @ D)
    if s_range is not None:
        # where S sits at its bound it is no free level: only B and T absorb the model's
        # change. (Projecting out the S basis there too left a thin band, whose growth in t
        # is that basis, with no gradient in t: the fit stayed at its 0.05 px floor with S
        # at 0 and the band gone, the study's case 63.)
        pinned = (lv[:, 1] <= s_range[0]) | (lv[:, 1] >= s_range[1])
        if bare is not None:
            pinned &= ~bare
        if pinned.any():
            Xo = X[pinned][:, :, [0, 2]]
            Xot = Xo.transpose(0, 2, 1)
            proj[pinned] = Xo @ np.linalg.solve(Xot @ Xo + 1e-9 * np.eye(2), Xot @ D[pinned])
    # the residual is Y - model, so its Jacobian is minus the model's
    return -(D - proj).reshape(-1, 4)


def column_offsets(Y: np.ndarray, rows: np.ndarray, fit: LayerFit, xc: np.ndarray,
                   bare: np.ndarray | None = None):
    """Each column's centre offset from the fitted line (one Gauss-Newton step on that
    column's centre alone, thickness and blur held at the joint fit) and its residual rms
    (``bare`` columns as in :func:`fit_layer_line`)."""
    centre = fit.a + fit.b * np.asarray(xc, float)
    X0 = _design(rows, centre, fit.thickness, fit.sigma, bare)
    lv, res = _project(Y, X0)
    h = 0.01
    X1 = _design(rows, centre + h, fit.thickness, fit.sigma, bare)
    d = ((X1 - X0) @ lv[..., None])[..., 0] / h
    shift = np.sum(d * res, axis=1) / np.maximum(np.sum(d * d, axis=1), 1e-12)
    return shift, np.sqrt(np.mean(res * res, axis=1))


def centre_scatter(Y: np.ndarray, rows: np.ndarray, fit: LayerFit, xc: np.ndarray,
                   bare: np.ndarray | None = None) -> float:
    """RMS of the per-column centre offsets from the fitted line (:func:`column_offsets`)."""
    shift, _ = column_offsets(Y, rows, fit, xc, bare)
    return float(np.sqrt(np.mean(shift**2)))
