"""Pseudo-arclength continuation of the fold family, through its turning points.

The fold family is a curve in the space of unknowns u = (theta at the nodes, n_x, n_y1,
beta). Neither the gap nor the free length parametrises it globally: the gap peaks at a
limit point past delta_+ and the free length turns back soon after, so natural-parameter
continuation (stepping delta or b) stops there. Pseudo-arclength continuation steps along
the curve itself: predict along the tangent (the null vector of the core Jacobian), then
correct with Newton on the core equations plus "the step projected on the tangent equals
ds". Neither equation is singular at a limit point of any scalar along the branch.

The metric weights the angles by 1 / (n + 1) (so theta counts as one function, not n + 1
numbers) and beta, n_x, n_y1 relative to beta (so steps are relative in the free length).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import _collocation as col
from ._chebyshev import ChebGrid, cheb_grid
from ._newton import newton
from .fold import DEFAULT_N, DEFAULT_TOL, FoldSolution, _seed, _summarise

BRANCH_COLUMNS = ("arclength", "b", "delta", "H", "area", "end_angle", "n_x", "n_y_end",
                  "friction_ratio", "regime")


def _metric(u: np.ndarray, n: int) -> np.ndarray:
    w = np.full(u.size, 1.0 / (n + 1))
    scale = max(abs(u[col.BETA]), 1.0)
    w[-3:] = 1.0 / scale**2
    return w


def tangent(grid: ChebGrid, u: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
    """Unit tangent of the family at u (in the metric), oriented like ``previous``."""
    J = col.core_jacobian(grid, u)
    W = _metric(u, grid.n)
    ref = previous if previous is not None else np.eye(u.size)[col.BETA]
    A = np.vstack([J, ref * W])
    rhs = np.zeros(u.size)
    rhs[-1] = 1.0
    t = np.linalg.solve(A, rhs)
    t /= np.sqrt(np.sum(W * t * t))
    if previous is not None and np.sum(W * t * previous) < 0:
        t = -t
    return t


@dataclass(frozen=True)
class FoldBranch:
    """The continued family: one row per accepted step, in l_eg units."""

    table: dict          # column -> np.ndarray (BRANCH_COLUMNS, plus "u")
    solutions: list      # FoldSolution per row
    success: bool
    message: str

    def __len__(self) -> int:
        return len(self.solutions)


def continue_branch(u_start: np.ndarray, *, n: int = DEFAULT_N, direction: int = +1,
                    ds: float = 0.05, ds_max: float = 0.2, max_steps: int = 400,
                    stop=None, tol: float = DEFAULT_TOL) -> FoldBranch:
    """Continue the family from ``u_start``; ``direction=+1`` starts towards larger b.

    ``stop(solution) -> bool`` ends the continuation after the first solution for which it
    is true. The step adapts to the Newton iteration count and halves on failure.
    """
    grid = cheb_grid(n)
    u = np.array(u_start, dtype=float)
    t = tangent(grid, u)
    if direction < 0:
        t = -t
    sols = [_summarise(grid, u, True, "converged")]
    arc = [0.0]
    message = f"stopped after {max_steps} steps"
    ok = True
    for _ in range(max_steps):
        W = _metric(u, n)
        while True:
            u_pred = u + ds * t

            def fun(v, u_pred=u_pred, t=t, W=W):
                F = np.empty(n + 4)
                J = np.empty((n + 4, n + 4))
                F[:-1] = col.core_residual(grid, v)
                J[:-1] = col.core_jacobian(grid, v)
                F[-1] = np.sum(W * t * (v - u_pred))
                J[-1] = W * t
                return F, J

            out = newton(fun, u_pred, tol=tol, max_iter=12, max_step=0.5, capped=slice(0, n + 1))
            if out.converged:
                break
            ds *= 0.5
            if ds < 1e-6:
                return FoldBranch(_tabulate(sols, arc), sols, False,
                                  f"continuation failed: {out.message} at b = {sols[-1].b:.6g}")
        u_new = out.u
        if u_new[col.BETA] <= 0.0:
            message = "the branch left beta > 0 (no free length): stopped"
            break
        t = tangent(grid, u_new, t)
        arc.append(arc[-1] + ds)
        u = u_new
        sol = _summarise(grid, u, True, "converged")
        sols.append(sol)
        if out.iterations <= 3:
            ds = min(ds * 1.6, ds_max)
        elif out.iterations > 6:
            ds *= 0.6
        if stop is not None and stop(sol):
            message = "reached the stopping condition"
            break
    return FoldBranch(_tabulate(sols, arc), sols, ok, message)


def _tabulate(sols: list[FoldSolution], arc: list[float]) -> dict:
    table = {"arclength": np.asarray(arc)}
    for name in BRANCH_COLUMNS[1:]:
        table[name] = np.array([getattr(s, name) for s in sols])
    table["u"] = np.array([s._u for s in sols])
    return table


def fold_branch(*, b_min: float = 2.4, n: int = DEFAULT_N, past_limit: float = 0.2,
                ds_max: float = 0.1) -> FoldBranch:
    """The fold family from ``b_min`` (below the flip) through delta_+, the area maximum and
    the gap's limit point, until the gap has fallen ``past_limit`` l_eg below its maximum.

    Rows are ordered along the branch (by arclength). The rows past delta_+ are the
    mathematical continuation (``regime == "penetrating"``), not physical states.
    """
    seed = np.array(_seed(n))
    down = continue_branch(seed, n=n, direction=-1, ds_max=ds_max,
                           stop=lambda s: s.b <= b_min)
    peak = {"delta": -np.inf}

    def past(sol):
        peak["delta"] = max(peak["delta"], sol.delta)
        return sol.delta < peak["delta"] - past_limit

    up = continue_branch(seed, n=n, direction=+1, ds_max=ds_max, stop=past)
    sols = down.solutions[::-1] + up.solutions[1:]
    arc = list(-down.table["arclength"][::-1]) + list(up.table["arclength"][1:])
    return FoldBranch(_tabulate(sols, arc), sols, down.success and up.success,
                      f"lower part: {down.message}; upper part: {up.message}")


@lru_cache(maxsize=4)
def coarse_branch(n: int = DEFAULT_N) -> dict:
    """A cached coarse branch used only for warm starts (b from 0.3 to past the limit)."""
    br = fold_branch(b_min=0.3, n=n, ds_max=0.3)
    return br.table
