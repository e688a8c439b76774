"""The thick band's edge model near a contact: the local heavy elastica's centreline
(:func:`foldvision.onset.local_shape`) offset by the band's half-thickness along its normal,
as heights above the flat layer's edge at distances along the table, and its derivatives in
the family's parameters for the fit of :func:`foldvision.band_onset.fit_band_onset`.
"""
from __future__ import annotations

import numpy as np

from .onset import _GRIDS, _NU, _cell, local_shape


def _edge_curve(lam: float, kappa: float, nu: float, h: float, kind: str = "liftoff"):
    """The upper edge of the local elastica, in px from the contact: along-table distance,
    height above the flat edge, and the slope d v / d u (the centreline's: an offset curve
    keeps its tangent), at the family's sigma nodes. (cos and sin of the angle from the
    slope by one square root: the fit evaluates this ~50 times, trig cost a third of it.)"""
    X, Y, S = local_shape(kappa, nu, kind)
    cos = 1.0 / np.sqrt(1.0 + S * S)
    ue = lam * X - h * (S * cos)
    ve = lam * Y + h * (cos - 1.0)
    return np.maximum.accumulate(ue), ve, S


def _edge_partials(x: np.ndarray, lam: float, kappa: float, nu: float, h: float,
                   kind: str = "liftoff") -> np.ndarray:
    """The slope in x and the derivatives in lambda, kappa, nu at fixed x > 0 of the edge
    model np.interp(x, ue, ve) (:func:`_edge_curve`'s nodes, joined by straight pieces):
    (4, len(x)); rows at x <= 0 (the flat layer, where the model is 0) are for the
    caller to mask.

    The family is bilinear in (kappa, nu) within a table cell, so the nodes' derivatives
    are the cell's differences, exact for the interpolant; the offset moves a node by
    -h (sin, 1 - cos)(theta), whose derivative in the slope S = tan(theta) is
    -h (cos^3, S cos^3). Between nodes the value at fixed x moves as
    (1 - t) (dv_i - m du_i) + t (dv_i+1 - m du_i+1), m the piece's slope. Where the offset
    curve folds back (maximum.accumulate holds the along-table node at an earlier one) the
    held node moves with the earlier one. (A table of the pieces' terms and one gather:
    per-point arithmetic on the gathered nodes cost ~0.2 ms a Jacobian.)"""
    c, a, b = _cell(kappa, nu, kind)                                    # (2, 2, 3, n_sigma)
    dk, dn = _GRIDS[kind][1] - _GRIDS[kind][0], _NU[1] - _NU[0]
    # rows: value, d/dkappa, d/dnu; columns: the cell's corners 00, 01, 10, 11
    W = np.array([[(1 - a) * (1 - b), (1 - a) * b, a * (1 - b), a * b],
                  [-(1 - b) / dk, -b / dk, (1 - b) / dk, b / dk],
                  [-(1 - a) / dn, (1 - a) / dn, -a / dn, a / dn]])
    n = c.shape[-1]
    nodes = (W @ c.reshape(4, 3 * n)).reshape(3, 3, n)                  # [value, d/dk, d/dnu] x [X, Y, S]
    X, Y, S = nodes[0]
    cos = (1.0 + S * S) ** -0.5
    hc = h * cos
    U = lam * X - hc * S
    V = lam * Y + (hc - h)
    dU, dV = np.empty((3, n)), np.empty((3, n))                         # d/d(lambda, kappa, nu)
    dU[0], dV[0] = X, Y
    shift = (hc * cos * cos) * nodes[1:, 2]
    np.subtract(lam * nodes[1:, 0], shift, out=dU[1:])
    np.subtract(lam * nodes[1:, 1], shift * S, out=dV[1:])
    du = U[1:] - U[:-1]
    if du.min() > 0:
        inv = 1.0 / du
    else:       # the fold-back: held nodes move with the one that holds them, and bound no piece
        run = np.maximum.accumulate(U)
        dU = dU[:, np.maximum.accumulate(np.where(U < run, 0, np.arange(n)))]
        U = run
        du = U[1:] - U[:-1]
        inv = np.where(du > 0, 1.0 / np.where(du > 0, du, 1.0), 0.0)
    tab = np.empty((9, n - 1))                     # per piece: start, 1 / width, slope, left, right - left
    tab[0], tab[1] = U[:-1], inv
    m = np.multiply(V[1:] - V[:-1], inv, out=tab[2])
    left = np.subtract(dV[:, :-1], m * dU[:, :-1], out=tab[3:6])
    np.subtract(dV[:, 1:] - m * dU[:, 1:], left, out=tab[6:9])
    i = np.searchsorted(U, x, side="right")
    i -= 1
    # (np.clip's wrapper costs more than its two ufuncs)
    g = tab.take(np.minimum(np.maximum(i, 0, out=i), n - 2, out=i), axis=1)
    out = np.empty((4, x.size))
    out[0] = g[2]
    out[1:] = g[3:6] + ((x - g[0]) * g[1]) * g[6:9]
    if x.size and x.max() >= U[-1]:                                     # np.interp holds ve[-1] there
        beyond = x >= U[-1]
        out[0, beyond] = 0.0
        out[1:, beyond] = dV[:, -1:]
    return out
