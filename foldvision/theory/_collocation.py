"""The fold boundary-value problem as a square nonlinear system, with its exact Jacobian.

Unknowns ``u = (theta_0 .. theta_n, n_x, n_y1, beta)``: the tangent angle at the ``n + 1``
Chebyshev nodes, the constant horizontal force, the vertical force at the free end and
``beta = (b / l_eg)^3``. Arc length is scaled by the free length b, forces by B / b^2, and
the vertical force grows along the sheet by its weight: ``n_y(s) = n_y1 - beta (1 - s)``.

Core equations (``n + 3`` rows):

====================  =========================================================
row 0                 theta(0) = 0           (leaves the table tangentially)
row 1                 theta'(0) = 0          (no moment at the lift-off point)
row 2                 theta'(1) = 0          (no moment at the free end)
rows 3 .. n + 1       theta'' + n_y cos(theta) - n_x sin(theta) = 0 at interior nodes
row n + 2             y(1) = integral sin(theta) = e / b   (the end is on the lower layer)
====================  =========================================================

``e`` (``end_height``, in l_eg) is 0 in the thin-sheet theory of the paper. A sheet of
thickness t rests its end on the lower layer's top surface, one thickness above that
layer's centreline (from which heights are measured): e = t / l_eg. It matters at the
percent level for thick elastomers (t / l_eg ~ 0.05) and is what the synthetic scenes
render, so that their truth is an exact equilibrium.

x(0) = y(0) = 0 hold by construction (x, y are integrals from s = 0). One more row closes
the system and chooses the member of the one-parameter family: a given gap, a given free
length, a given end angle, a vanishing end force (the flip) or a pseudo-arclength condition.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from ._chebyshev import ChebGrid

NX, NY1, BETA = -3, -2, -1  # positions of the scalar unknowns at the end of u


def core_residual(grid: ChebGrid, u: np.ndarray, end_height: float = 0.0) -> np.ndarray:
    th = u[:-3]
    n_x, n_y1, beta = u[NX], u[NY1], u[BETA]
    n_y = n_y1 - beta * (1.0 - grid.s)
    r = np.empty(grid.n + 3)
    r[0] = th[0]
    r[1] = grid.D[0] @ th
    r[2] = grid.D[-1] @ th
    ode = grid.D2 @ th + n_y * np.cos(th) - n_x * np.sin(th)
    r[3 : grid.n + 2] = ode[1:-1]
    r[grid.n + 2] = grid.w @ np.sin(th) - end_height / np.cbrt(beta)
    return r


@lru_cache(maxsize=16)
def _jacobian_template(n: int) -> np.ndarray:
    """The constant part of the core Jacobian (boundary rows, D2 rows), built once per n."""
    from ._chebyshev import cheb_grid

    grid = cheb_grid(n)
    J = np.zeros((n + 3, n + 4))
    J[0, 0] = 1.0
    J[1, : n + 1] = grid.D[0]
    J[2, : n + 1] = grid.D[-1]
    J[3 : n + 2, : n + 1] = grid.D2[1:n]
    J.setflags(write=False)
    return J


def core_jacobian(grid: ChebGrid, u: np.ndarray, end_height: float = 0.0) -> np.ndarray:
    th = u[:-3]
    n_x, n_y1, beta = u[NX], u[NY1], u[BETA]
    n = grid.n
    c, s_ = np.cos(th), np.sin(th)
    n_y = n_y1 - beta * (1.0 - grid.s)
    J = _jacobian_template(n).copy()
    inner = slice(1, n)
    idx = np.arange(1, n)
    J[idx + 2, idx] += -n_y[inner] * s_[inner] - n_x * c[inner]
    J[3 : n + 2, NX] = -s_[inner]
    J[3 : n + 2, NY1] = c[inner]
    J[3 : n + 2, BETA] = -(1.0 - grid.s[inner]) * c[inner]
    J[n + 2, : n + 1] = grid.w * c
    if end_height:
        J[n + 2, BETA] = end_height / (3.0 * beta * np.cbrt(beta))
    return J


# --- closing conditions -------------------------------------------------------------------
# Each returns (value, gradient with respect to u); the row enforced is value - target = 0.

def gap_condition(grid: ChebGrid, u: np.ndarray):
    """delta / l_eg = -b x(1) with b = beta^(1/3); the end lies at x = -delta."""
    th, beta = u[:-3], u[BETA]
    b = np.cbrt(beta)
    x1 = grid.w @ np.cos(th)
    g = np.zeros_like(u)
    g[:-3] = b * grid.w * np.sin(th)
    g[BETA] = -x1 / (3.0 * b * b)
    return -b * x1, g


def free_length_condition(grid: ChebGrid, u: np.ndarray):
    g = np.zeros_like(u)
    g[BETA] = 1.0
    return u[BETA], g


def end_angle_condition(grid: ChebGrid, u: np.ndarray):
    g = np.zeros_like(u)
    g[grid.n] = 1.0
    return u[grid.n], g


def end_force_condition(grid: ChebGrid, u: np.ndarray):
    g = np.zeros_like(u)
    g[NY1] = 1.0
    return u[NY1], g


def area_value(grid: ChebGrid, u: np.ndarray):
    """Enclosed area / l_eg^2 between the loop and the lower layer, with its gradient.

    A = -integral y dx along the loop (the loop and the lower layer between the contacts
    bound the region counter-clockwise); in units of b^2 it is -sum w (y cos theta).
    """
    th, beta = u[:-3], u[BETA]
    c, s_ = np.cos(th), np.sin(th)
    y = grid.Q @ s_
    a_b = -(grid.w @ (y * c))
    b2 = np.cbrt(beta) ** 2
    g = np.zeros_like(u)
    g[:-3] = -b2 * ((grid.Q.T @ (grid.w * c)) * c - grid.w * y * s_)
    g[BETA] = (2.0 / 3.0) * a_b / np.cbrt(beta)
    return b2 * a_b, g
