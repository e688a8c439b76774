"""Damped Newton iteration on a square system, returning an outcome, never raising.

Kept apart from the physics so that the same iteration serves single solves, thresholds
and the corrector of the continuation.

Convergence is judged on the Newton step, not the residual. The collocation rows contain
a second-derivative matrix whose entries grow like n^4, so their residual has a round-off
floor near 1e-9 however exact the solution; a residual test tight enough to matter would
never pass, and line searches that chase residuals below that floor only waste work. So:
a full Newton step smaller than ``tol`` (relative) with a residual at the floor is
convergence; so is a step that has stopped contracting once it is tiny (cond(J) ~ 1e9 at
n = 64 puts the round-off plateau of the step near 1e-12 relative); backtracking is used
only while the residual is well above the floor.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class NewtonOutcome:
    u: np.ndarray
    converged: bool
    iterations: int
    residual: float
    message: str


def newton(
    fun: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    u0: np.ndarray,
    *,
    tol: float = 1e-12,
    max_iter: int = 40,
    max_step: float | None = None,
    capped: slice = slice(None),
    residual_floor: float = 1e-8,
) -> NewtonOutcome:
    """Solve ``F(u) = 0`` given ``fun(u) -> (F, J)``.

    ``max_step`` caps the infinity norm of the step on the components ``capped`` (the
    angles: a guess far off should not fling them by more than a turn); the other
    components (forces, free length, which live on other scales) are scaled with them.
    """
    u = np.array(u0, dtype=float)
    F, J = fun(u)
    res = float(np.max(np.abs(F)))
    if not np.isfinite(res):
        return NewtonOutcome(u, False, 0, res, "non-finite residual at the initial guess")
    prev_step = np.inf
    for it in range(1, max_iter + 1):
        try:
            du = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            du = np.full_like(u, np.nan)
        if not np.all(np.isfinite(du)):
            return NewtonOutcome(u, False, it, res, "singular Jacobian (a limit point or a bad guess)")
        if max_step is not None:
            big = float(np.max(np.abs(du[capped])))
            if big > max_step:
                du *= max_step / big
        scale = max(1.0, float(np.max(np.abs(u))))
        floor = residual_floor * scale
        step_norm = float(np.max(np.abs(du)))
        lam = 1.0
        while True:
            u_try = u + lam * du
            F_try, J_try = fun(u_try)
            res_try = float(np.max(np.abs(F_try)))
            if np.isfinite(res_try) and (res_try < res or res_try <= floor or lam < 1.0 / 32):
                break
            lam *= 0.5
        u, F, J, res = u_try, F_try, J_try, res_try
        if not np.isfinite(res):
            return NewtonOutcome(u, False, it, res, "the iteration diverged (non-finite residual)")
        if lam == 1.0 and res <= floor:
            if step_norm <= tol * scale:
                return NewtonOutcome(u, True, it, res, "converged")
            # round-off plateau: a tiny step that no longer contracts quadratically
            if step_norm <= 1e-7 * scale and step_norm > 0.25 * prev_step:
                return NewtonOutcome(u, True, it, res, "converged (to round-off)")
        prev_step = lam * step_norm
    return NewtonOutcome(u, False, max_iter, res, f"no convergence in {max_iter} Newton iterations")
