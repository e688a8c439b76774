"""A bounded Levenberg-Marquardt for small, well-started least-squares problems.

The onset fit of :mod:`foldvision.onset` has 3-5 parameters, a few hundred residuals, an
analytic Jacobian and a start within a few percent of the answer: it converges in 4-7
steps. ``scipy.optimize.least_squares`` (trust-region reflective, needed for its bounds)
spends most of its time there on per-iteration bookkeeping, several times the cost of
the model. This solver takes the same steps a textbook LM takes (Marquardt's scaled
damping, steps projected onto the box), and reports like scipy: ``x``, ``fun``, ``jac``,
``success``, ``status``, ``message``, ``nfev``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SmallLMResult:
    x: np.ndarray
    fun: np.ndarray
    jac: np.ndarray
    cost: float            # 0.5 |fun|^2, as scipy's
    success: bool
    status: int            # 1 gradient small, 2 step small, 3 cost change (actual or possible) small;
                           # 0 max_nfev; -1 no step lowers the cost
    message: str
    nfev: int


def _free_step(A, g, d, mu, free, all_free, x, lo, hi, at_bound=True) -> np.ndarray:
    """The damped step (scaled variables) for the parameters in ``free``; the others stay.

    A parameter at a bound that the gradient would move inwards is free, but the damped
    step, which mixes the gradient's components, can still point out of the box. Clipped
    there, the step loses its prediction and was damped four-fold per try until it pointed
    inwards: a fit resting on a bound (the touch-down band fits, kappa at the lift-off
    family's top) then crawled back up from mu ~0.3 every few steps, 10-58 evaluations
    instead of 5. Such a parameter is held at its bound for this step instead, and the
    step solved again for the rest. (``at_bound`` False: no parameter is at a bound, so
    none can be pointed out of the box: the usual case, without the tests.)"""
    if not at_bound:
        return -np.linalg.solve(A + mu * np.diag(d), g)
    held = ~free
    while True:
        if all_free:
            step = -np.linalg.solve(A + mu * np.diag(d), g)
        else:
            f = ~held
            step = np.zeros_like(g)
            step[f] = -np.linalg.solve(A[np.ix_(f, f)] + mu * np.diag(d[f]), g[f])
        out = ((x <= lo) & (step < 0)) | ((x >= hi) & (step > 0))
        if not out.any():
            return step
        held = held | out
        all_free = False
        if held.all():
            return np.zeros_like(g)


def small_lm(fun, jac, x0, *, bounds=(-np.inf, np.inf), x_scale=None, max_nfev: int = 200,
             ftol: float = 1e-8, xtol: float = 1e-8, gtol: float = 1e-8,
             sigma_tol: float | None = None) -> SmallLMResult:
    """Minimise 0.5 |fun(x)|^2 within ``bounds`` from ``x0``.

    ``x_scale`` (the parameters' characteristic sizes) sets the damping's and the step
    test's metric, as in scipy. Tolerances mean what scipy's mean: stop when the cost falls
    by less than ``ftol`` relatively, the step is below ``xtol`` relative to x, or the
    scaled gradient's largest component is below ``gtol``; and (the usual end for these
    fits) when even an undamped step could lower the cost by less than ``ftol`` of it.
    ``sigma_tol`` (None: not used): stop too when that undamped step would move the
    parameters by less than ``sigma_tol`` of their standard errors (the covariance
    s^2 (J^T J)^-1, s^2 from the residuals), a rule in the data's own units where ftol's
    relative cost change means more or less as the fit has more or fewer residuals.
    """
    lo = np.broadcast_to(np.asarray(bounds[0], float), np.shape(x0)).copy()
    hi = np.broadcast_to(np.asarray(bounds[1], float), np.shape(x0)).copy()
    x = np.clip(np.asarray(x0, float), lo, hi)
    scale = np.ones_like(x) if x_scale is None else np.asarray(x_scale, float)
    r = np.asarray(fun(x), float)
    nfev = 1
    if not np.all(np.isfinite(r)):
        raise ValueError("residuals are not finite at the initial point")
    cost = 0.5 * float(r @ r)
    # (residual degrees of freedom: the parameters' variance is s^2 (Js^T Js)^-1 with
    # s^2 = 2 cost / dof, so an undamped step g^T A^-1 g away from the model's minimum is
    # sqrt(2 gn_gain / s^2) = sqrt(gn_gain dof / cost) standard errors long)
    dof = max(r.size - x.size, 1)
    J = np.asarray(jac(x), float)
    mu = 1e-3
    status, message = 0, "the maximum number of function evaluations is exceeded"
    while nfev < max_nfev:
        Js = J * scale                                   # columns in the scaled variables
        g = Js.T @ r
        # projected gradient: components pushing out of the box at an active bound vanish
        # (the usual case, no parameter at a bound, in three array operations and no fancy
        # indexing: their cost is per call, a dozen per step)
        at_lo, at_hi = x <= lo, x >= hi
        at_bound = bool((at_lo | at_hi).any())
        if at_bound:
            free = ~((at_lo & (g > 0)) | (at_hi & (g < 0)))
            all_free = bool(free.all())
        else:
            free, all_free = None, True
        g_free = g if all_free else g[free]
        if (float(np.abs(g_free).max()) if g_free.size else 0.0) < gtol * max(1.0, 2 * cost):
            status, message = 1, "the gradient is small"
            break
        A = Js.T @ Js
        d = np.maximum(A.diagonal(), 1e-12)
        # the most an undamped (Gauss-Newton) step could still gain: below ftol of the cost
        # the parameters sit within ~sqrt(ftol) of their own standard errors of the minimum
        Afree = A if all_free else A[np.ix_(free, free)]
        try:
            gn_gain = 0.5 * float(g_free @ np.linalg.solve(Afree, g_free))
        except np.linalg.LinAlgError:
            gn_gain = np.inf
        if 0 <= gn_gain <= ftol * cost:
            status, message = 3, "an undamped step would lower the cost by less than ftol"
            break
        if sigma_tol is not None and 0 <= gn_gain * dof <= sigma_tol**2 * cost:
            status, message = 3, "an undamped step would move the parameters by less than sigma_tol of their errors"
            break
        accepted = converged = False
        # (|v| as np.linalg.norm computes it for a real vector, without its checks)
        xs_ = x / scale
        x_norm = math.sqrt(xs_ @ xs_)
        while nfev < max_nfev:
            # parameters held at a bound by the gradient stay there (an active set); the
            # step is solved for the others
            try:
                step = _free_step(A, g, d, mu, free, all_free, x, lo, hi, at_bound)
            except np.linalg.LinAlgError:
                mu *= 10.0
                continue
            x_new = x + step * scale
            np.minimum(np.maximum(x_new, lo, out=x_new), hi, out=x_new)      # np.clip, without its wrapper
            sp = (x_new - x) / scale                       # the projected step, scaled
            # the reduction the linear model predicts for it (MINPACK's test: when it and the
            # actual one are below ftol the minimum is reached to the data's precision)
            pred = -float(g @ sp + 0.5 * sp @ (A @ sp))
            if math.sqrt(sp @ sp) < xtol * (xtol + x_norm):
                converged = True
                break
            if pred <= 0:                 # the box cut the step into one that cannot help
                mu *= 4.0
                if mu > 1e12:
                    break
                continue
            r_new = np.asarray(fun(x_new), float)
            nfev += 1
            cost_new = 0.5 * float(r_new @ r_new) if np.all(np.isfinite(r_new)) else np.inf
            if cost_new < cost:
                accepted = True
                break
            mu *= 4.0
            if mu > 1e12:
                break
        if converged:
            status, message = 2, "the step is smaller than xtol"
            break
        if not accepted:
            status = -1 if nfev < max_nfev else 0
            message = ("no step lowers the cost" if status == -1 else message)
            break
        dcost, rho = cost - cost_new, (cost - cost_new) / max(pred, 1e-300)
        x, r, cost = x_new, r_new, cost_new
        J = np.asarray(jac(x), float)
        # a step the linear model predicted well: trust it more (Nielsen's update, gently)
        mu = max(mu * (max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3) if rho > 0 else 2.0), 1e-12)
        if dcost < ftol * cost and pred < ftol * cost:
            status, message = 3, "the cost changed by less than ftol"
            break
    return SmallLMResult(x=x, fun=r, jac=J, cost=cost, success=status > 0, status=status,
                         message=message, nfev=nfev)
