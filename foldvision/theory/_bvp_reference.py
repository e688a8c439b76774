"""An independent second solver for the fold BVP: :func:`scipy.integrate.solve_bvp`.

The spectral Newton solver (:mod:`.fold`, :mod:`.thresholds`) is the production path. This
module solves the *same* equations with a different discretisation (4th-order Lobatto
collocation with residual-driven mesh refinement) and a different treatment of the
thresholds, so that agreement between the two is evidence that both are right, and so that
the benchmark has the baseline a careful scipy user would write.

States on s in [0, 1] (arc length scaled by the free length b)::

    Y = [theta, theta', x, y, a]          a' = y cos(theta)   (area integral, a(0) = 0)
    theta'' = -n_y cos(theta) + n_x sin(theta),   n_y(s) = n_y1 - beta (1 - s)

with the paper's boundary conditions x(0) = y(0) = theta(0) = theta'(0) = 0, y(1) = 0,
theta'(1) = 0 and one closing condition when beta = (b / l_eg)^3 is unknown: the gap
x(1) = -delta / b, the flip n_y1 = 0, the flat end theta(1) = pi, or slip
theta(1) = 2 pi - 2 atan(1 / mu). A = -b^2 a(1), delta = -b x(1), lengths in l_eg.

The area maximum and the gap limit are extrema along the family. Between the flip and the
gap limit beta is monotone along the family (checked by :func:`beta_monotonicity`), so
they are the roots of dA/dbeta and d delta/dbeta. Those derivatives are not differenced:
the system is augmented with its variational equations in beta (Z = dY/dbeta, unknowns
d n_x/d beta, d n_y1/d beta) and the closing condition is imposed on the exact derivative.

``start="scratch"`` reaches every threshold by natural-parameter continuation in beta from
a crude loop-shaped guess, each step warm-started from the last: the benchmark baseline.
It is given what a careful user would give it: exact Jacobians of the ODE and boundary
conditions, a loose tolerance for the march and the requested one only for the final solve
of each threshold. Nothing is cached between calls, so repeated calls time the full work.

Measured (tests/test_theory_crosscheck.py, foldvision.bench.theory): tol = 1e-7 lands within
~3e-10 of the converged thresholds, 1e-8 within ~1e-11; below 1e-10 the residual test
meets round-off and the mesh grows without bound.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_bvp
from scipy.optimize import brentq

__all__ = ["BVPFold", "beta_monotonicity", "bvp_fold", "bvp_thresholds", "slip_angle"]

#: default slip friction coefficients reported by :func:`bvp_thresholds`
DEFAULT_MUS = (0.28, 0.1)
_MAX_NODES = 20_000     # tol = 1e-10 needs ~6000; more means no solution is near
_MARCH_NODES = 2_000    # the march runs at tol >= 1e-3 on ~20-60 nodes
_B_GUESS, _THETA1_GUESS = np.cbrt(45.6), 3.9     # the same crude loop as fold.initial_guess


# --- the ODE, its variational equations and their Jacobians ---------------------------------

def _layout(sens: bool, beta_fixed) -> dict:
    """Position of each unknown parameter in p: beta is p[2] whenever it is unknown."""
    names = ["nx", "ny1"] + ([] if beta_fixed is not None else ["beta"])
    names += ["nxb", "ny1b"] if sens else []
    return {name: i for i, name in enumerate(names)}


def _values(p, lay, beta_fixed):
    get = lambda name: p[lay[name]] if name in lay else 0.0  # noqa: E731
    beta = beta_fixed if beta_fixed is not None else p[lay["beta"]]
    return get("nx"), get("ny1"), beta, get("nxb"), get("ny1b")


def _make_fun(sens: bool, beta_fixed):
    """Right-hand side and its exact Jacobians (solve_bvp's layout, vectorised in s)."""
    lay = _layout(sens, beta_fixed)

    def fun(s, Y, p):
        nx, ny1, beta, nxb, ny1b = _values(p, lay, beta_fixed)
        th, dth, _, y = Y[0], Y[1], Y[2], Y[3]
        c, sn = np.cos(th), np.sin(th)
        ny = ny1 - beta * (1.0 - s)
        rows = [dth, -ny * c + nx * sn, c, sn, y * c]
        if sens:
            z, dz, yb = Y[5], Y[6], Y[8]
            k = ny * sn + nx * c
            # d/dbeta of theta'' = -n_y cos + n_x sin, with d n_y / d beta = n_y1b - (1 - s)
            rows += [dz, k * z + sn * nxb - c * ny1b + (1.0 - s) * c, -sn * z, c * z,
                     yb * c - y * sn * z]
        return np.vstack(rows)

    def jac(s, Y, p):
        nx, ny1, beta, nxb, ny1b = _values(p, lay, beta_fixed)
        m, ns = s.size, Y.shape[0]
        th, y = Y[0], Y[3]
        c, sn = np.cos(th), np.sin(th)
        ny = ny1 - beta * (1.0 - s)
        k = ny * sn + nx * c
        dfy = np.zeros((ns, ns, m))
        dfy[0, 1] = 1.0
        dfy[1, 0] = k
        dfy[2, 0], dfy[3, 0] = -sn, c
        dfy[4, 0], dfy[4, 3] = -y * sn, c
        dfp = np.zeros((ns, len(lay), m))
        dfp[1, lay["nx"]], dfp[1, lay["ny1"]] = sn, -c
        if "beta" in lay:
            dfp[1, lay["beta"]] = (1.0 - s) * c
        if sens:
            z, yb = Y[5], Y[8]
            dk = ny * c - nx * sn                         # d k / d theta
            dfy[5, 6] = 1.0
            dfy[6, 0] = dk * z + c * nxb + sn * ny1b - (1.0 - s) * sn
            dfy[6, 5] = k
            dfy[7, 0], dfy[7, 5] = -c * z, -sn
            dfy[8, 0], dfy[8, 5] = -sn * z, c
            dfy[9, 0] = -yb * sn - y * c * z
            dfy[9, 3], dfy[9, 5], dfy[9, 8] = -sn * z, -y * sn, c
            dfp[6, lay["nx"]], dfp[6, lay["ny1"]] = c * z, sn * z
            if "beta" in lay:
                dfp[6, lay["beta"]] = -(1.0 - s) * sn * z
            dfp[6, lay["nxb"]], dfp[6, lay["ny1b"]] = sn, -c
        return dfy, dfp

    return fun, jac


# closing conditions: (residual, d/dyb, d/dp) as functions of (yb, p); index 2 of p is beta
def _closing(kind: str, target: float):
    if kind == "delta":      # x(1) b + delta = 0
        def r(yb, p):
            b = np.cbrt(p[2])
            g_y = np.zeros_like(yb); g_y[2] = b
            g_p = np.zeros_like(p); g_p[2] = yb[2] / (3.0 * b * b)
            return yb[2] * b + target, g_y, g_p
    elif kind == "end_force":
        def r(yb, p):
            g_p = np.zeros_like(p); g_p[1] = 1.0
            return p[1] - target, np.zeros_like(yb), g_p
    elif kind == "end_angle":
        def r(yb, p):
            g_y = np.zeros_like(yb); g_y[0] = 1.0
            return yb[0] - target, g_y, np.zeros_like(p)
    elif kind == "area_max":   # dA/dbeta = -beta^(-1/3) [(2/3) a(1) + beta a_beta(1)]
        def r(yb, p):
            g_y = np.zeros_like(yb); g_y[4], g_y[9] = 2.0 / 3.0, p[2]
            g_p = np.zeros_like(p); g_p[2] = yb[9]
            return (2.0 / 3.0) * yb[4] + p[2] * yb[9], g_y, g_p
    elif kind == "gap_limit":  # d delta/dbeta = -beta^(-2/3) [x(1) / 3 + beta x_beta(1)]
        def r(yb, p):
            g_y = np.zeros_like(yb); g_y[2], g_y[7] = 1.0 / 3.0, p[2]
            g_p = np.zeros_like(p); g_p[2] = yb[7]
            return yb[2] / 3.0 + p[2] * yb[7], g_y, g_p
    else:  # pragma: no cover - internal
        raise ValueError(kind)
    return r


def _make_bc(sens: bool, closing):
    """The paper's six conditions (+ a(0) = 0), repeated for Z, plus the closing one."""
    zero = [0, 1, 2, 3, 4] + ([5, 6, 7, 8, 9] if sens else [])
    one = [3, 1] + ([8, 6] if sens else [])       # y(1) = 0, theta'(1) = 0 (and for Z)

    def bc(ya, yb, p):
        res = [ya[zero], yb[one]]
        if closing is not None:
            res.append([closing(yb, p)[0]])
        return np.concatenate(res)

    def bc_jac(ya, yb, p):
        nrow, ns = len(zero) + len(one) + (closing is not None), ya.size
        da, db, dp = np.zeros((nrow, ns)), np.zeros((nrow, ns)), np.zeros((nrow, p.size))
        da[np.arange(len(zero)), zero] = 1.0
        db[len(zero) + np.arange(len(one)), one] = 1.0
        if closing is not None:
            _, db[-1], dp[-1] = closing(yb, p)
        return da, db, dp

    return bc, bc_jac


# --- one solve and its outcome --------------------------------------------------------------

@dataclass(frozen=True)
class BVPFold:
    """One member of the family from solve_bvp, in units of l_eg (like FoldSolution)."""

    success: bool
    message: str
    regime: str            # "fold", "flat_end", "pulling", "penetrating" or "none"
    delta: float
    b: float
    H: float
    area: float
    end_angle: float
    n_x: float             # in B / l_eg^2
    n_y_end: float
    friction_ratio: float  # |cot(theta_1 / 2)|, from the first integral
    dead_length: float
    first_integral_error: float
    n_nodes: int
    tol: float
    raw: object = field(repr=False, default=None)   # scipy's result (mesh, y, p, sol)
    beta: float = float("nan")

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("delta", "b", "H", "area", "end_angle",
                                              "friction_ratio", "success", "message",
                                              "regime", "n_nodes")}


def _failure(message: str, tol: float) -> BVPFold:
    nan = float("nan")
    return BVPFold(False, message, "none", nan, nan, nan, nan, nan, nan, nan, nan, 0.0, nan,
                   0, tol)


def _solve(x, Y, p, tol, *, beta=None, closing=None, sens=False, max_nodes=_MAX_NODES):
    """solve_bvp with exact Jacobians; ``beta`` fixed, or unknown (p[2]) with a closing row."""
    fun, jac = _make_fun(sens, beta)
    bc, bc_jac = _make_bc(sens, closing)
    ns = 10 if sens else 5
    return solve_bvp(fun, bc, x, Y[:ns] if Y.shape[0] >= ns else _pad(Y, ns), p=p,
                     fun_jac=jac, bc_jac=bc_jac, tol=tol, bc_tol=tol, max_nodes=max_nodes)


def _pad(Y, ns):
    """Add zero rows (a zero guess for the sensitivities: their equations are linear)."""
    return np.vstack([Y, np.zeros((ns - Y.shape[0], Y.shape[1]))])


def _summarise(res, tol, *, beta=None, dead_length=0.0) -> BVPFold:
    """Physical quantities and the checks that keep a wrong answer from looking right."""
    beta = float(res.p[2]) if beta is None else float(beta)
    if not np.isfinite(beta) or beta <= 0:
        return _failure(f"solve_bvp drove beta to {beta:.3g} (no free length): {res.message}", tol)
    s, Y = res.x, res.y
    nx, ny1 = float(res.p[0]), float(res.p[1])
    b = float(np.cbrt(beta))
    th, dth, yy = Y[0], Y[1], Y[3]
    ny = ny1 - beta * (1.0 - s)
    # the first integral theta'^2/2 + n_y sin + n_x cos - beta y equals n_x everywhere
    I = 0.5 * dth**2 + ny * np.sin(th) + nx * np.cos(th) - beta * yy
    fi_err = float(np.max(np.abs(I - nx)) / max(1.0, beta, abs(nx)))
    theta1 = float(th[-1])
    # fold height: y at the first point where the tangent turns through pi (y' = sin theta)
    above = np.nonzero(th >= np.pi)[0]
    if above.size and 0 < above[0]:
        j = above[0]
        s_h = brentq(lambda t: res.sol(t)[0] - np.pi, s[j - 1], s[j], xtol=1e-15, rtol=1e-15)
        y_h = float(res.sol(s_h)[3])
    else:
        y_h = float(np.max(yy))
    margin = max(1e-9, 10.0 * tol)
    if ny1 / b**2 < -margin:
        regime = "pulling"
    elif theta1 < np.pi - margin:
        regime = "penetrating"
    else:
        regime = "flat_end" if dead_length > 0 else "fold"
    sin_half = np.sin(0.5 * theta1)
    ok = res.status == 0 and fi_err < max(10.0 * tol, 1e-12)
    if res.status != 0:
        msg = f"solve_bvp failed: {res.message}"
    elif not ok:
        msg = f"solve_bvp converged but the first integral is off by {fi_err:.1e}"
    else:
        msg = f"converged on {s.size} nodes ({regime})"
    return BVPFold(
        success=bool(ok), message=msg, regime=regime, delta=float(-b * Y[2, -1]) + dead_length,
        b=b, H=b * y_h, area=float(-b * b * Y[4, -1]), end_angle=theta1, n_x=nx / b**2,
        n_y_end=ny1 / b**2,
        friction_ratio=float(abs(np.cos(0.5 * theta1) / sin_half)) if sin_half else float("inf"),
        dead_length=dead_length, first_integral_error=fi_err, n_nodes=int(s.size), tol=tol,
        raw=res, beta=beta)


def _crude_guess(nodes: int = 11):
    """A loop rising smoothly from 0 to 3.9 rad at b = 3.57 l_eg: no solve behind it."""
    s = np.linspace(0.0, 1.0, nodes)
    th = _THETA1_GUESS * s * s * (3.0 - 2.0 * s)
    dth = 6.0 * _THETA1_GUESS * s * (1.0 - s)
    fine = np.linspace(0.0, 1.0, 201)
    thf = _THETA1_GUESS * fine**2 * (3.0 - 2.0 * fine)
    x = np.interp(s, fine, _cumtrapz(np.cos(thf), fine))
    y = np.interp(s, fine, _cumtrapz(np.sin(thf), fine))
    a = np.interp(s, fine, _cumtrapz(np.interp(fine, s, y) * np.cos(thf), fine))
    return s, np.vstack([th, dth, x, y, a]), np.array([0.0, 0.0, _B_GUESS**3])


def _cumtrapz(f, s):
    return np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(s))])


def _guess_from_spectral(sol):
    """(mesh, Y, p) from a spectral FoldSolution: a warm start only, never an answer."""
    b = sol.b
    s = sol.s / b
    yb = sol.y / b
    integrand = yb * np.cos(sol.theta)
    fine = np.linspace(0.0, 1.0, 2001)
    a = np.interp(s, fine, _cumtrapz(np.interp(fine, s, integrand), fine))
    Y = np.vstack([sol.theta, sol.kappa * b, sol.x / b, yb, a])
    return s, Y, np.array([sol.n_x * b * b, sol.n_y_end * b * b, b**3])


# --- natural-parameter continuation in beta -------------------------------------------------

@dataclass
class _Step:
    beta: float
    res: object
    fold: BVPFold


def _march(first: _Step, tol: float, stop, *, direction: int = +1, db: float = 0.25,
           b_bounds=(0.5, 8.0), max_steps: int = 200):
    """Step b from ``first`` at fixed beta, each solve warm-started from the last one.

    ``stop(steps)`` ends the march (it sees the whole list). A failed step is retried with
    half the step; two easy steps in a row let it grow back to ``db``. A step whose end
    angle jumps (by more than 0.6 rad, or three times what the last slope predicts) has
    left the family for another solution of the fixed-beta problem, which happens past the
    family's turning point in b: it counts as failed, so the march stalls there instead.
    """
    steps, h, easy, slope = [first], db, 0, None
    while len(steps) < max_steps:
        last = steps[-1]
        b_new = last.fold.b + direction * h
        if not b_bounds[0] < b_new < b_bounds[1]:
            return steps, f"the march left b in {b_bounds} before reaching its target"
        beta = b_new**3
        res = _solve(last.res.x, last.res.y, last.res.p[:2], tol, beta=beta,
                     max_nodes=_MARCH_NODES)
        fold = _summarise(res, tol, beta=beta)
        jump = abs(fold.end_angle - last.fold.end_angle)
        if fold.success and (jump > 0.6 or (slope is not None and jump > 3 * slope * h + 0.05)):
            fold = _failure(f"the end angle jumped by {np.degrees(jump):.1f} deg (left the "
                            "family: past its turning point in b?)", tol)
        if not fold.success:
            h *= 0.5
            if h < 1e-3:
                return steps, f"the march stalled at b = {last.fold.b:.6g}: {fold.message}"
            continue
        slope = jump / h
        steps.append(_Step(beta, res, fold))
        easy = easy + 1 if res.niter <= 2 else 0
        if easy >= 2:
            h = min(db, 2.0 * h)
        if stop(steps):
            return steps, "reached"
    return steps, f"no target within {max_steps} steps"


def _as_free(step: _Step):
    """(mesh, Y, p) of a fixed-beta step, with beta appended as the third unknown."""
    return step.res.x, step.res.y, np.append(step.res.p[:2], step.beta)


def _sensitivity_guess(steps, k):
    """Initial guess for the augmented system at march point k: the secant of its
    neighbours for dY/dbeta (only a guess: the variational equations are solved exactly)."""
    lo, hi = steps[max(k - 1, 0)], steps[min(k + 1, len(steps) - 1)]
    x = steps[k].res.x
    dbeta = hi.beta - lo.beta
    Z = (hi.res.sol(x) - lo.res.sol(x)) / dbeta
    dp = (hi.res.p[:2] - lo.res.p[:2]) / dbeta
    return x, np.vstack([steps[k].res.y, Z]), np.concatenate([steps[k].res.p[:2],
                                                             [steps[k].beta], dp])


def _refine(x, Y, p, tol, kind, target=0.0) -> BVPFold:
    """The closing solve at the requested tolerance (augmented for the two extrema)."""
    sens = kind in ("area_max", "gap_limit")
    res = _solve(x, Y, p, tol, closing=_closing(kind, target), sens=sens)
    return _summarise(res, tol)


# --- the thresholds ---------------------------------------------------------------------------

def slip_angle(mu: float) -> float:
    """End angle at which |n_x| = mu n_y(1), from n_x / n_y(1) = cot(theta_1 / 2)."""
    return 2.0 * np.pi - 2.0 * np.arctan2(1.0, mu)


def _kinds(mus) -> dict:
    """Threshold name -> (closing condition, target, friction coefficient or None)."""
    kinds = {"flip": ("end_force", 0.0, None), "flat_end": ("end_angle", np.pi, None),
             "area_maximum": ("area_max", 0.0, None), "gap_limit": ("gap_limit", 0.0, None)}
    for mu in mus:
        kinds[f"slip_mu_{mu:g}"] = ("end_angle", slip_angle(mu), mu)
    return kinds


def _slip_or_flip(mu, flip: BVPFold, solve) -> BVPFold:
    """A slip threshold exists only for mu below mu_flip; otherwise the fold flips first."""
    if mu >= flip.friction_ratio:
        return BVPFold(**{**flip.__dict__, "message": f"mu = {mu:g} >= mu_flip = "
                          f"{flip.friction_ratio:.6f}: the fold flips before it can slip"})
    return solve()


def _from_scratch(tol: float, mus, march_tol: float, db: float) -> dict:
    kinds = _kinds(mus)
    x, Y, p = _crude_guess()
    coarse = _solve(x, Y, p, march_tol, closing=_closing("end_force", 0.0))
    first = _summarise(coarse, march_tol)
    if not first.success:
        return {name: _failure(f"no flip from the crude guess: {first.message}", tol)
                for name in kinds}
    out = {"flip": _refine(coarse.x, coarse.y, coarse.p, tol, "end_force")}

    def past_gap_limit(steps):           # the gap has started to fall: its maximum is bracketed
        return len(steps) >= 3 and steps[-1].fold.delta < steps[-2].fold.delta

    steps, why = _march(_Step(first.beta, coarse, first), march_tol, past_gap_limit, db=db)
    theta1 = np.array([st.fold.end_angle for st in steps])
    for name, (kind, target, mu) in kinds.items():
        if name == "flip":
            continue
        if kind == "end_angle":
            def solve(target=target):
                below = np.nonzero(theta1 <= target)[0]     # theta_1 falls along the march
                if not below.size:
                    return _failure(f"theta_1 = {np.degrees(target):.4f} deg not bracketed: "
                                    f"{why}", tol)
                k = below[0]
                k = k if k == 0 or abs(theta1[k] - target) < abs(theta1[k - 1] - target) else k - 1
                return _refine(*_as_free(steps[k]), tol, kind, target)
            out[name] = solve() if mu is None else _slip_or_flip(mu, out["flip"], solve)
        else:
            key = "area" if kind == "area_max" else "delta"
            values = [getattr(st.fold, key) for st in steps]
            k = int(np.argmax(values))
            if why != "reached" or not 0 < k < len(steps) - 1:
                out[name] = _failure(f"the {key} maximum was not bracketed by the march: "
                                     f"{why}", tol)
            else:
                out[name] = _refine(*_sensitivity_guess(steps, k), tol, kind)
    return out


def _from_guesses(tol: float, mus, guess) -> dict:
    """Each threshold from its own warm start ``guess(name) -> (mesh, Y, p)``."""
    out = {}
    for name, (kind, target, mu) in _kinds(mus).items():
        def solve(name=name, kind=kind, target=target, mu=mu):
            x, Y, p = guess(name, mu)
            if kind in ("area_max", "gap_limit") and p.size == 3:
                p = np.concatenate([p, [0.0, 0.0]])
            return _refine(x, Y, p, tol, kind, target)
        out[name] = solve() if mu is None else _slip_or_flip(mu, out["flip"], solve)
    return out


def _check_order(out: dict) -> dict:
    """The thresholds must sit in their known order along the family (b increasing)."""
    b = {k: v.b for k, v in out.items()}
    order = ["flip", "area_maximum", "flat_end", "gap_limit"]
    fine = all(np.isfinite(b[k]) for k in order) and all(
        b[p] < b[q] for p, q in zip(order, order[1:]))
    fine = fine and all(b["flip"] <= v <= b["flat_end"] for k, v in b.items()
                        if k.startswith("slip"))
    if fine:
        return out
    msg = "thresholds out of order along the family: " + ", ".join(
        f"b_{k} = {v:.6g}" for k, v in b.items())
    return {k: BVPFold(**{**v.__dict__, "success": False, "message": f"{msg}; {v.message}"})
            for k, v in out.items()}


def bvp_thresholds(tol: float = 1e-8, *, start="scratch", mus=DEFAULT_MUS,
                   march_tol: float | None = None, db: float = 0.25) -> dict:
    """Every threshold of the fold family by solve_bvp (lengths in l_eg).

    Returns ``name -> dict(delta, b, H, area, end_angle, friction_ratio, success, message,
    regime, n_nodes, solution)`` for the flip, flat end, area maximum, gap limit and
    ``slip_mu_<mu>`` for each ``mu`` (the flip, with a message, when mu >= mu_flip). The
    flip's ``friction_ratio`` is mu_flip.

    ``start``: ``"scratch"`` (natural-parameter continuation in beta from a crude guess at
    ``march_tol``, default ``max(tol, 1e-3)``, the fastest measured, then one solve per
    threshold at ``tol``);
    ``"spectral"`` (warm starts from :mod:`.thresholds`, for quick cross-checks: the warm
    start selects the solution, solve_bvp alone determines it); or a previous result of
    this function (to tighten its tolerance). Nothing is cached: each call does all the work.
    """
    mus = tuple(float(m) for m in mus)
    if isinstance(start, str) and start == "scratch":
        out = _from_scratch(tol, mus, max(tol, 1e-3) if march_tol is None else march_tol, db)
    elif isinstance(start, str) and start == "spectral":
        from . import thresholds as spectral

        def guess(name, mu):
            th = spectral.slip(mu) if mu is not None else getattr(spectral, name)()
            return _guess_from_spectral(th.solution)
        out = _from_guesses(tol, mus, guess)
    elif isinstance(start, dict):
        def guess(name, mu):
            res = start[name]["solution"].raw
            return res.x, res.y, res.p
        out = _from_guesses(tol, mus, guess)
    else:
        raise ValueError(f"start must be 'scratch', 'spectral' or a previous result, got {start!r}")
    out = _check_order(out)
    return {k: {**v.as_dict(), "solution": v} for k, v in out.items()}


# --- single folds -----------------------------------------------------------------------------

def _start_of(guess):
    """(mesh, Y, p with beta third) from a BVPFold or a spectral FoldSolution."""
    if isinstance(guess, BVPFold):
        res = guess.raw
        p = res.p[:3] if res.p.size >= 3 else np.append(res.p[:2], guess.beta)
        return res.x, res.y[:5], p
    return _guess_from_spectral(guess)


def _flat_end_or(fold: BVPFold, delta: float, tol: float, start) -> BVPFold:
    """A gap past delta_+ is the delta_+ loop with a dead length (as in solve_fold).

    ``fold`` is the gap solve; when it did not land on the physical side (end at or above
    flat) the delta_+ loop, solved from ``start`` (the guess the gap solve began from, not
    its possibly stray result), decides whether the gap is past delta_+.
    """
    if fold.success and fold.end_angle >= np.pi - max(1e-9, 10.0 * tol):
        return fold
    plus = _refine(*start, tol, "end_angle", np.pi)
    if plus.success and delta > plus.delta:
        return _summarise(plus.raw, tol, dead_length=delta - plus.delta)
    return fold      # failed, or a member past delta_+ with a smaller gap: flagged by regime


def bvp_fold(*, delta: float | None = None, b: float | None = None, tol: float = 1e-8,
             guess=None, march_tol: float | None = None, db: float = 0.25) -> BVPFold:
    """One fold by solve_bvp, for a gap ``delta`` or a free length ``b`` (in l_eg).

    Without ``guess`` it starts from the crude loop: the flip, then natural-parameter
    continuation in beta until the request is bracketed. ``guess`` (a BVPFold or a
    spectral FoldSolution) skips that. As in :func:`.fold.solve_fold`, a gap past delta_+
    returns the delta_+ loop with ``dead_length = delta - delta_+``.
    """
    if (delta is None) == (b is None):
        raise ValueError("give exactly one of delta or b")
    value = float(delta if delta is not None else b)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"the gap or free length must be positive and finite, got {value!r}")
    march_tol = max(tol, 1e-3) if march_tol is None else march_tol
    if guess is not None:
        x, Y, p = _start_of(guess)
        if b is not None:
            return _summarise(_solve(x, Y, p[:2], tol, beta=b**3), tol, beta=b**3)
        if getattr(guess, "dead_length", 0.0) > 0:      # a flat-end state: try delta_+ first
            plus = _flat_end_or(_failure("", tol), delta, tol, (x, Y, p))
            if plus.success and plus.dead_length > 0:
                return plus
        return _flat_end_or(_refine(x, Y, p, tol, "delta", delta), delta, tol, (x, Y, p))
    x, Y, p = _crude_guess()
    coarse = _solve(x, Y, p, march_tol, closing=_closing("end_force", 0.0))
    first = _summarise(coarse, march_tol)
    if not first.success:
        return _failure(f"no flip from the crude guess: {first.message}", tol)
    key = "b" if b is not None else "delta"
    sign = 1 if value >= getattr(first, key) else -1

    def reached(steps):
        f = steps[-1].fold
        return sign * (getattr(f, key) - value) >= 0 or (key == "delta" and f.end_angle < np.pi)

    steps, why = _march(_Step(first.beta, coarse, first), march_tol, reached, direction=sign, db=db)
    if why != "reached":
        return _failure(f"{key} = {value:g} not bracketed: {why}", tol)
    near = min(steps[-2:], key=lambda st: abs(getattr(st.fold, key) - value))
    if key == "b":
        return _summarise(_solve(near.res.x, near.res.y, near.res.p[:2], tol, beta=value**3),
                          tol, beta=value**3)
    if steps[-1].fold.end_angle < np.pi and steps[-1].fold.delta < value:
        # passed the flat end before reaching the gap: the delta_+ loop decides (a gap solve
        # here could have no solution at all, past the gap limit)
        plus = _refine(*_as_free(steps[-2]), tol, "end_angle", np.pi)
        if not plus.success or value > plus.delta:
            return plus if not plus.success else _summarise(plus.raw, tol,
                                                            dead_length=value - plus.delta)
    return _flat_end_or(_refine(*_as_free(near), tol, "delta", value), value, tol,
                        _as_free(near))


def beta_monotonicity(tol: float = 1e-6, samples: int = 12) -> dict:
    """Check that beta is monotone along the family from the flip to the gap limit.

    At ``samples`` free lengths between b_- and the gap limit it solves the fixed-beta
    problem with its variational equations and returns d theta_1 / d beta there. Since
    theta_1 is monotone along the family, a finite d theta_1 / d beta of one sign at every
    sample (and a nonsingular fixed-beta problem) means beta is too, so the extrema of A and
    delta along the family are the roots of dA/dbeta and d delta/dbeta.
    """
    th = bvp_thresholds(tol, mus=())
    lo, hi = th["flip"]["solution"], th["gap_limit"]["solution"]
    bs = np.linspace(lo.b, hi.b, samples)
    deriv, prev = [], lo.raw
    for bb in bs:
        p = np.concatenate([prev.p[:2], [0.0, 0.0]])
        res = _solve(prev.x, _pad(prev.y[:5], 10), p, tol, beta=bb**3, sens=True)
        deriv.append(float(res.y[5, -1]) if res.status == 0 else float("nan"))
        prev = res
    d = np.array(deriv)
    ok = bool(np.all(np.isfinite(d)) and (np.all(d < 0) or np.all(d > 0)))
    return {"b": bs, "dtheta1_dbeta": d, "monotone": ok}
