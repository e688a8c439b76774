"""The discrete sheet: N equal segments, lumped masses, a quadratic bending energy.

Units: lengths in l_eg, time in sqrt(l_eg / g), mass in rho h w l_eg. Then the bending
stiffness B = rho g h w l_eg^3 is 1, gravity is 1, and a speed is directly a multiple of
sqrt(g l_eg) (so the peak tip speed *is* the prefactor C).

Bending. With every segment held at length h, the turning angle phi_i at node i obeys
|x_{i+1} - 2 x_i + x_{i-1}| = 2 h sin(phi_i / 2), so

    E_b = B / (2 h^3) sum_i |x_{i+1} - 2 x_i + x_{i-1}|^2 = (B / h) sum_i 2 sin^2(phi_i / 2)

is the elastica's (B/2) int kappa^2 ds with the discrete curvature 2 sin(phi/2) / h (second
order in h). On the constraint manifold it is a *quadratic* form in the positions,
E_b = x^T K x / 2 with a constant pentadiagonal K. That is what makes the stiff part cheap:
it can be treated implicitly with one constant banded matrix, no Newton on the bending.
The end nodes carry no curvature term: both ends are free of moment (the free tip, and the
far end of the lower layer).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..theory import solve_fold
from ..theory._chebyshev import cheb_grid, interpolate
from ..theory.fold import FoldSolution


@dataclass(frozen=True)
class Rod:
    """A discrete planar sheet: node positions (N + 1, 2), segment length h, lumped masses."""

    x0: np.ndarray          # initial node positions, (N + 1, 2); node 0 = far end, node N = tip
    h: float                # segment length (l_eg)
    mass: np.ndarray        # lumped node masses (N + 1,)
    n_lower: int            # segments initially flat on the table (the lower layer)
    fold: FoldSolution | None = None   # the theory's fold it was built from

    @property
    def n_segments(self) -> int:
        return self.x0.shape[0] - 1

    @property
    def length(self) -> float:
        return self.h * self.n_segments


def lumped_masses(n_nodes: int, h: float) -> np.ndarray:
    m = np.full(n_nodes, h)
    m[0] = m[-1] = 0.5 * h
    return m


def bending_bands(n_nodes: int, h: float) -> np.ndarray:
    """K of E_b = x^T K x / 2 for one coordinate, as symmetric bands (3, n): diag, +1, +2.

    K = D^T D B / h^3 with (D x)_i = x_{i+1} - 2 x_i + x_{i-1} for i = 1 .. n - 2.
    """
    n = n_nodes
    stencil = np.array([1.0, -2.0, 1.0])
    bands = np.zeros((3, n))
    for i in range(1, n - 1):               # one second difference per interior node
        idx = (i - 1, i, i + 1)
        for a in range(3):
            for b in range(a, 3):
                bands[b - a, idx[a]] += stencil[a] * stencil[b]
    return bands / h**3


def bending_energy(x: np.ndarray, h: float) -> float:
    d2 = x[2:] - 2.0 * x[1:-1] + x[:-2]
    return float(0.5 * np.sum(d2 * d2) / h**3)


def sheet_from_fold(fold: FoldSolution, *, n_free: int, lower_length: float = 2.0) -> Rod:
    """The fold as a discrete sheet: the lower layer flat on the table, then the free part.

    The free part (length b) gets ``n_free`` segments of exactly h = b / n_free, each along
    the theory's tangent at its mid-point (spectral interpolation), so the constraints hold
    from the start and the curvature is the theory's to O(h^2). The lower layer runs back from the
    lift-off point by about ``lower_length`` (rounded to whole segments); it must reach past
    the end's landing point at x = -delta.
    """
    if not fold.success:
        raise ValueError(f"the fold to start from did not solve: {fold.message}")
    if n_free < 4:
        raise ValueError(f"n_free must be at least 4 segments on the free part, got {n_free}")
    h = fold.b / n_free
    n_lower = int(np.ceil(lower_length / h))
    if n_lower * h <= fold.delta + 2 * h:
        raise ValueError(f"lower_length = {lower_length} l_eg does not reach past the end's "
                         f"landing point at x = -{fold.delta:.4f} l_eg; give more")
    free = _free_part(fold, n_free)
    lower = np.column_stack([-h * np.arange(n_lower, 0, -1), np.zeros(n_lower)])
    x0 = np.vstack([lower, free])
    return Rod(x0=x0, h=h, mass=lumped_masses(x0.shape[0], h), n_lower=n_lower, fold=fold)


def fold_for_gap(delta: float) -> FoldSolution:
    """The theory's member at gap ``delta`` (pulling side if delta < delta_-)."""
    sol = solve_fold(delta=delta)
    if not sol.success:
        raise ValueError(f"no fold at delta = {delta} l_eg: {sol.message}")
    if sol.regime not in ("pulling", "fold"):
        raise ValueError(f"delta = {delta} l_eg gives a {sol.regime!r} shape ({sol.message}); "
                         f"the simulation starts from a loop with its end on the lower layer, "
                         f"delta below delta_+ = 2.48")
    return sol


def _free_part(fold: FoldSolution, n_free: int) -> np.ndarray:
    """Nodes of the free part: segments of length h along theta at their mid-points.

    The mid-point sum misses the end's height y(1) = 0 by O(h^2); a bump
    c sin(pi s / b) added to theta (zero at both contacts, so both stay tangent and
    curvature-free) with c found by Newton puts the end exactly on the lower layer.
    Without it the end is pulled down in the first step by a spurious impulse.
    """
    h = fold.b / n_free
    grid = cheb_grid(fold.n_nodes - 1)
    s_mid = (np.arange(n_free) + 0.5) / n_free
    theta = interpolate(grid, fold.theta, s_mid)
    bump = np.sin(np.pi * s_mid)
    c = 0.0
    for _ in range(20):
        a = theta + c * bump
        f, df = np.sum(np.sin(a)), np.sum(np.cos(a) * bump)
        step = f / df
        c -= step
        if abs(step) < 1e-16:
            break
    a = theta + c * bump
    chords = h * np.column_stack([np.cos(a), np.sin(a)])
    free = np.vstack([[0.0, 0.0], np.cumsum(chords, axis=0)])
    free[-1, 1] = 0.0            # round-off: the end is on the lower layer by construction
    return free
