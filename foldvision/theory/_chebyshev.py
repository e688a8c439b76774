"""Chebyshev collocation on s in [0, 1]: nodes, differentiation, integration, quadrature.

Everything here is a pure function of the number of intervals ``n`` and is cached, so a
solver that calls it thousands of times pays for the matrices once. Nodes are the Chebyshev
points of the second kind mapped to [0, 1] in *ascending* order: ``s[0] = 0`` (the lift-off
point) and ``s[n] = 1`` (the free end).

The matrices are built from the Chebyshev basis (Vandermonde inverse) rather than from the
closed-form entries because that gives the integration matrix and the differentiation matrix
from one construction; for the sizes used here (n <= 256) the Vandermonde matrix of
Chebyshev points is as well conditioned as a discrete cosine transform.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import chebyshev as _cheb


@dataclass(frozen=True)
class ChebGrid:
    """Collocation data for ``n + 1`` Chebyshev points on [0, 1]."""

    n: int
    s: np.ndarray        # nodes, ascending, s[0] = 0, s[-1] = 1
    D: np.ndarray        # d/ds
    D2: np.ndarray       # d2/ds2
    Q: np.ndarray        # (Q f)_j = integral_0^{s_j} f ds of the interpolant
    w: np.ndarray        # Clenshaw-Curtis weights, sum(w f) = integral_0^1 f ds
    to_coef: np.ndarray  # values at nodes -> Chebyshev coefficients (on t = 2 s - 1)
    bary: np.ndarray     # barycentric weights for interpolation


@lru_cache(maxsize=32)
def cheb_grid(n: int) -> ChebGrid:
    """Return the (cached) collocation data for ``n`` intervals (``n + 1`` nodes)."""
    if n < 4:
        raise ValueError(f"n must be at least 4 Chebyshev intervals, got {n}")
    t = -np.cos(np.pi * np.arange(n + 1) / n)          # ascending on [-1, 1]
    s = 0.5 * (1.0 + t)
    V = _cheb.chebvander(t, n)                          # V[j, k] = T_k(t_j)
    Vinv = np.linalg.inv(V)
    eye = np.eye(n + 1)
    # derivative: d/ds = 2 d/dt
    dcoef = np.array([np.pad(_cheb.chebder(eye[k]), (0, 1)) for k in range(n + 1)]).T
    D = 2.0 * V @ dcoef @ Vinv
    # antiderivative vanishing at s = 0 (t = -1): ds = dt / 2
    icoef = np.array([_cheb.chebint(eye[k], lbnd=-1)[: n + 2] for k in range(n + 1)]).T
    Vi = _cheb.chebvander(t, n + 1)
    Q = 0.5 * Vi @ icoef @ Vinv
    Q[0, :] = 0.0
    w = Q[-1, :].copy()
    bary = np.ones(n + 1)
    bary[1::2] = -1.0
    bary[0] *= 0.5
    bary[-1] *= 0.5
    for a in (s, D, Q, w, Vinv, bary):
        a.setflags(write=False)
    D2 = D @ D
    D2.setflags(write=False)
    return ChebGrid(n=n, s=s, D=D, D2=D2, Q=Q, w=w, to_coef=Vinv, bary=bary)


def interpolate(grid: ChebGrid, values: np.ndarray, s_new: np.ndarray) -> np.ndarray:
    """Barycentric interpolation of nodal ``values`` (last axis = nodes) at ``s_new``.

    Exact at the nodes; stable for any number of evaluation points.
    """
    s_new = np.atleast_1d(np.asarray(s_new, dtype=float))
    diff = s_new[:, None] - grid.s[None, :]
    exact = diff == 0.0
    diff[exact] = 1.0
    kernel = grid.bary / diff
    out = (values @ kernel.T) / kernel.sum(axis=1)
    rows, cols = np.nonzero(exact)
    if rows.size:
        out[..., rows] = values[..., cols]
    return out


def tail_ratio(grid: ChebGrid, values: np.ndarray) -> float:
    """Size of the last Chebyshev coefficients relative to the largest one.

    A resolved function has coefficients that decay to round-off; this is the solver's
    truncation-error estimate (the spectral analogue of solve_bvp's residual at mid-points).
    """
    c = np.abs(grid.to_coef @ values)
    scale = max(c.max(), 1e-300)
    return float(c[-3:].max() / scale)
