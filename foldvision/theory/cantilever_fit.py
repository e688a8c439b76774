"""Inverse problems of the Peirce cantilever: l_eg from one measured number, or from a
whole measured centreline (least squares, point-to-curve).

The forward problem (shape for a given L / l_eg) is :mod:`foldvision.theory.cantilever`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._chebyshev import cheb_grid, interpolate

__all__ = ["CantileverFit", "CantileverInversion", "cantilever_l_eg_from", "fit_cantilever"]

CHECK_TOL = 1e-8      # ODE residual between nodes, first integral, moment balance (relative)
TAIL_TOL = 1e-10      # Chebyshev tail of phi = theta - alpha (resolution)
N_LADDER = (16, 24, 32, 48, 64, 96, 128, 192, 256, 384)
MAX_N = 256
#: range of L / l_eg the inverse problems and the fit search (the solver itself has no cap)
L_OVER_L_RANGE = (1e-3, 40.0)



from .cantilever import (CantileverSolution, _clamp_angle, _finite, _positive, _sensitivity,
                         solve_cantilever)

# --- inverse problems: l_eg from one measured number ----------------------------------------------

@dataclass(frozen=True)
class CantileverInversion:
    """l_eg from an overhang and one measurement. ``l_eg`` is in the unit of ``L``."""

    success: bool
    status: int          # 0 ok; 1 a forward solve failed; 3 measurement out of range
    message: str
    quantity: str        # "tip_drop", "end_angle" or "chord_angle"
    value: float         # the measurement (tip drop in the unit of L; angles in radians)
    l_eg: float
    L_over_l: float
    solution: CantileverSolution | None
    evaluations: int
    #: d(measurement) / d ln(L / l_eg) at the answer (tip drop in units of L): a measurement
    #: error sigma gives a relative error sigma / |sensitivity| in l_eg
    sensitivity: float = float("nan")


# each measurement as a function of the solution, and whether it rises with L / l_eg
_MEASURES = {
    "tip_drop": (lambda sol: sol.tip_drop_over_L, +1.0),
    "end_angle": (lambda sol: sol.end_angle, -1.0),
    "chord_angle": (lambda sol: sol.chord_angle, +1.0),
}


def _measure_slope(sol: CantileverSolution, quantity: str) -> float:
    """d(measurement) / d ln(L / l_eg), exactly, from the solution's sensitivity to beta."""
    grid = cheb_grid(sol.n_nodes - 1)
    dphi = 3.0 * sol.beta * _sensitivity(grid, sol.clamp_angle, sol.beta, sol._phi)
    th = sol.theta
    dY1, dX1 = float(grid.w @ (np.cos(th) * dphi)), -float(grid.w @ (np.sin(th) * dphi))
    if quantity == "tip_drop":
        return -dY1
    if quantity == "end_angle":
        return float(dphi[-1])
    X1, Y1 = sol.tip_x_over_L, -sol.tip_drop_over_L
    return (-dY1 * X1 + Y1 * dX1) / (X1 * X1 + Y1 * Y1)


def _limits(quantity: str, alpha: float) -> tuple[float, float]:
    """The measurement's values as L / l_eg -> 0 (rigid strip) and -> infinity (hanging)."""
    return {"tip_drop": (-math.sin(alpha), 1.0), "end_angle": (alpha, -np.pi / 2),
            "chord_angle": (-alpha, np.pi / 2)}[quantity]


def _first_guess(quantity: str, target: float, alpha: float) -> float:
    """L / l_eg from the small-deflection solution (tip drop q L^4 / 8B, end rotation
    q L^3 / 6B, chord ~ tip drop / L)."""
    ca = max(math.cos(alpha), 0.1)
    if quantity == "tip_drop":
        lam3 = 8.0 * (target + math.sin(alpha)) / ca
    elif quantity == "end_angle":
        lam3 = 6.0 * (alpha - target) / ca
    else:
        lam3 = 8.0 * math.tan(min(target + alpha, 1.5)) / ca
    return float(np.clip(np.cbrt(max(lam3, 1e-12)), *L_OVER_L_RANGE))


def _invert(quantity: str, target: float, alpha: float, *, xtol: float = 1e-13,
            n: int | None = None):
    """Root of measure(L / l_eg) = target in log(L / l_eg); returns (lam, sol, status, msg, k).

    Every solve starts from the nearest solution already found, so the root finder's
    evaluations cost a short continuation each."""
    from scipy.optimize import brentq

    measure, sign = _MEASURES[quantity]
    found: dict[float, CantileverSolution] = {}

    class _Failed(Exception):
        pass

    def g(q: float) -> float:
        if q in found:   # brentq re-evaluates the bracket ends: give the same numbers back
            return sign * (measure(found[q]) - target)
        near = min(found, key=lambda k: abs(k - q)) if found else None
        sol = solve_cantilever(math.exp(q), clamp_angle=alpha, n=n,
                               guess=found[near] if near is not None else None)
        if not sol.success:
            raise _Failed(f"the forward solve failed at L/l_eg = {math.exp(q):.6g}: {sol.message}")
        found[q] = sol
        return sign * (measure(sol) - target)

    lo_q, hi_q = (math.log(v) for v in L_OVER_L_RANGE)
    try:
        q = math.log(_first_guess(quantity, target, alpha))
        gq = g(q)
        # expand by factors of two toward the root until the sign changes
        step = math.log(2.0) * (1.0 if gq < 0 else -1.0)
        a, ga = q, gq
        while True:
            b = min(max(a + step, lo_q), hi_q)
            gb = g(b)
            if gb == 0 or np.sign(gb) != np.sign(ga):
                break
            if b in (lo_q, hi_q):
                reach = measure(found[b])
                return (float("nan"), None, 3,
                        f"{quantity} = {target:.6g} needs L/l_eg outside the searched range "
                        f"[{L_OVER_L_RANGE[0]:g}, {L_OVER_L_RANGE[1]:g}]: at L/l_eg = "
                        f"{math.exp(b):g} it is {reach:.6g}", len(found))
            a, ga = b, gb
        root = b if gb == 0 else brentq(g, min(a, b), max(a, b), xtol=xtol, rtol=1e-15)
        g(root)
    except _Failed as exc:
        return float("nan"), None, 1, str(exc), len(found)
    return math.exp(root), found[root], 0, "converged", len(found)


def cantilever_l_eg_from(*, L: float, tip_drop: float | None = None,
                         end_angle: float | None = None, chord_angle: float | None = None,
                         clamp_angle: float = 0.0, n: int | None = None) -> CantileverInversion:
    """l_eg from a measured overhang ``L`` and exactly one of its tip drop, end angle or chord
    angle (the Peirce test without Peirce's empirical formula).

    ``tip_drop`` is in the unit of L (positive: tip below the clamp); ``end_angle`` is the
    tangent angle at the tip (radians, negative pointing down); ``chord_angle`` is the droop
    of the clamp-to-tip line below the horizontal (radians). Each rises or falls
    monotonically with L / l_eg, between the rigid strip and the hanging one; a measurement
    outside that range, or needing L / l_eg outside ``L_OVER_L_RANGE``, returns ``status=3``.

    Examples
    --------
    >>> inv = cantilever_l_eg_from(L=0.1, chord_angle=np.radians(41.487))
    >>> inv.success, round(inv.l_eg, 4)
    (True, 0.05)
    """
    Lv = _positive("L", L)
    alpha = _clamp_angle(clamp_angle)
    given = {k: v for k, v in (("tip_drop", tip_drop), ("end_angle", end_angle),
                               ("chord_angle", chord_angle)) if v is not None}
    if len(given) != 1:
        raise ValueError(f"give exactly one of tip_drop, end_angle or chord_angle; got "
                         f"{sorted(given) or 'none'}")
    (quantity, value), = given.items()
    value = _finite(quantity, value)
    target = value / Lv if quantity == "tip_drop" else value
    rigid, hanging = _limits(quantity, alpha)
    lo, hi = sorted((rigid, hanging))
    nan = float("nan")
    if not lo < target < hi:
        unit = " L" if quantity == "tip_drop" else " rad"
        why = {"tip_drop": "the tip cannot drop more than the overhang, nor rise above the "
                           "rigid strip",
               "end_angle": "the tip's tangent lies between the clamp's and straight down",
               "chord_angle": "the chord lies between the clamp's direction and straight down"}
        return CantileverInversion(False, 3, f"{quantity} = {target:.6g}{unit} is outside the "
                                   f"achievable range ({lo:.6g}, {hi:.6g}){unit}: {why[quantity]}",
                                   quantity, value, nan, nan, None, 0)
    lam, sol, status, msg, k = _invert(quantity, target, alpha, n=n)
    if status != 0:
        return CantileverInversion(False, status, msg, quantity, value, nan, nan, None, k)
    slope = _measure_slope(sol, quantity)
    if abs(slope) < 1e-9:
        # e.g. the end angle of a long strip: it is -pi/2 to round-off for any L/l_eg > ~15
        return CantileverInversion(
            False, 3, f"{quantity} does not determine l_eg here: its derivative with respect "
            f"to ln(L/l_eg) is {slope:.1e} at L/l_eg = {lam:.6g}", quantity, value, nan,
            nan, sol, k, slope)
    return CantileverInversion(True, 0, msg, quantity, value, Lv / lam, lam, sol, k, slope)


# --- least-squares fit of the shape to a measured centreline ---------------------------------------

@dataclass(frozen=True)
class CantileverFit:
    """The elastica fitted to a measured centreline; lengths in the points' unit.

    ``residuals`` are signed point-to-curve distances (positive above/left of the curve);
    standard errors come from the Jacobian of those residuals at the optimum, scaled by the
    residual variance, so they assume independent scatter about an elastica. A material
    that is not linearly elastic (most fabrics) shows up as an RMS residual well above the
    measurement's own scatter, and then the standard error understates the error in l_eg.
    """

    success: bool
    status: int          # 0 ok; 1 optimiser failed; 2 L/l_eg at the searched range's edge; 3 solve failed
    message: str
    l_eg: float
    l_eg_stderr: float
    length: float        # overhang L (fitted, or as given)
    length_stderr: float  # nan when L was given
    length_fitted: bool
    L_over_l: float
    rms_residual: float
    residuals: np.ndarray
    foot_s: np.ndarray   # arc length of each point's nearest model point
    n_points: int
    nfev: int
    clamp_xy: tuple[float, float]
    solution: CantileverSolution | None = field(repr=False, default=None)

    def model_curve(self, n_points: int = 200) -> tuple[np.ndarray, np.ndarray]:
        """The fitted centreline (x, y) in the points' unit, for overlays."""
        sh = self.solution.sample(n_points, unit="L")
        return (self.clamp_xy[0] + self.length * sh["x"], self.clamp_xy[1] + self.length * sh["y"])


class _CurveModel:
    """Point-to-curve residuals of the measured points against the elastica, and their
    Jacobian in p = (ln L/l_eg[, ln L]). The foot of each point is found by Newton on
    (C(s) - P) . C'(s) = 0 from the nearest of a dense sample; at an interior foot the
    residual's derivative is the normal component of dC/dp (the foot's own motion is
    tangential and drops out); a foot clipped to an end uses the full offset direction."""

    def __init__(self, P: np.ndarray, clamp: np.ndarray, alpha: float, L_fixed: float | None):
        self.P, self.clamp, self.alpha, self.L_fixed = P, clamp, alpha, L_fixed
        self.cache: dict[tuple, tuple] = {}
        self.last: CantileverSolution | None = None

    def _solve(self, lam: float) -> CantileverSolution:
        sol = solve_cantilever(lam, clamp_angle=self.alpha, guess=self.last)
        if not sol.success:
            raise RuntimeError(sol.message)
        self.last = sol
        return sol

    def evaluate(self, p: np.ndarray):
        key = tuple(float(v) for v in p)
        if key in self.cache:
            return self.cache[key]
        lam = math.exp(p[0])
        L = self.L_fixed if self.L_fixed is not None else math.exp(p[1])
        sol = self._solve(lam)
        grid = cheb_grid(sol.n_nodes - 1)
        th = sol.theta
        X, Y = sol.x / lam, sol.y / lam                       # in units of L
        dth = sol.kappa * lam
        dphi = 3.0 * sol.beta * _sensitivity(grid, self.alpha, sol.beta, sol._phi)
        dX, dY = -(grid.Q @ (np.sin(th) * dphi)), grid.Q @ (np.cos(th) * dphi)
        rel = (self.P - self.clamp) / L                        # points in units of L
        # feet: nearest dense sample, then Newton on the tangency condition
        sd = np.linspace(0.0, 1.0, 801)
        Xd, Yd = interpolate(grid, np.vstack([X, Y]), sd)
        d2 = (rel[:, :1] - Xd[None, :]) ** 2 + (rel[:, 1:] - Yd[None, :]) ** 2
        sf = sd[np.argmin(d2, axis=1)]
        for _ in range(8):
            x, y, t, k = interpolate(grid, np.vstack([X, Y, th, dth]), sf)
            ex, ey = rel[:, 0] - x, rel[:, 1] - y
            f = ex * np.cos(t) + ey * np.sin(t)                # -(C - P) . T
            fp = 1.0 - k * (-ex * np.sin(t) + ey * np.cos(t))  # d/ds of -f, >0 near the curve
            step = np.where(fp > 0.1, f / np.maximum(fp, 0.1), 0.0)
            sf = np.clip(sf + step, 0.0, 1.0)
            if np.max(np.abs(step)) < 1e-14:
                break
        x, y, t, dx, dy = interpolate(grid, np.vstack([X, Y, th, dX, dY]), sf)
        ex, ey = rel[:, 0] - x, rel[:, 1] - y
        dist = np.hypot(ex, ey)
        nx, ny = -np.sin(t), np.cos(t)
        sign = np.where(ex * nx + ey * ny >= 0, 1.0, -1.0)
        safe = dist > 1e-14
        ux = np.where(safe, ex / np.where(safe, dist, 1.0), sign * nx)
        uy = np.where(safe, ey / np.where(safe, dist, 1.0), sign * ny)
        r = sign * dist * L
        cols = [-sign * (ux * dx + uy * dy) * L]               # d r / d ln(L/l_eg)
        if self.L_fixed is None:
            cols.append(-sign * (ux * x + uy * y) * L)         # d r / d ln L, shape fixed
        out = (r, np.column_stack(cols), sol, sf * L)
        self.cache = {key: out}
        return out


def _as_points(x, y) -> np.ndarray:
    try:
        P = np.column_stack([np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()])
    except ValueError:
        raise ValueError(f"x and y must be 1-D arrays of the same length, got sizes "
                         f"{np.size(x)} and {np.size(y)}") from None
    if np.ndim(x) != 1 or np.ndim(y) != 1:
        raise ValueError("x and y must be 1-D arrays")
    if not np.all(np.isfinite(P)):
        raise ValueError("x and y must be finite (drop missing points first)")
    return P


def fit_cantilever(x, y, *, clamp_angle: float = 0.0, clamp_xy=(0.0, 0.0),
                   length: float | None = None, fit_length: bool | None = None) -> CantileverFit:
    """Fit l_eg (and the overhang, unless given) to a measured cantilever centreline.

    Parameters
    ----------
    x, y : the measured centreline, in any one length unit, ordered from the clamp; x along
        the overhang, y up (a drooping strip has y < 0).
    clamp_angle : the clamp's angle to the horizontal, radians (positive up).
    clamp_xy : where the strip leaves the clamp, in the points' frame.
    length : the overhang L; default: the arc length of the polyline clamp -> points (which
        noise lengthens and chords shorten).
    fit_length : fit L too (from ``length`` or that arc length); default: fit it when
        ``length`` is not given. A fitted L is set by the shape alone (the curvature near
        the clamp carries the weight beyond), so its error is several times the scatter.

    Minimises the RMS point-to-curve distance (each point against its nearest model point,
    not index to index, so uneven or partial sampling is fine) over ln(L/l_eg) [and ln L]
    with ``scipy.optimize.least_squares`` and the exact Jacobian.

    Examples
    --------
    >>> sol = solve_cantilever(2.0)
    >>> xs, ys = 50.0 * sol.x[1:], 50.0 * sol.y[1:]      # an l_eg = 50 mm strip, in mm
    >>> fit = fit_cantilever(xs, ys)
    >>> fit.success, round(fit.l_eg, 6), round(fit.length, 6)
    (True, 50.0, 100.0)
    """
    from scipy.optimize import least_squares

    P = _as_points(x, y)
    alpha = _clamp_angle(clamp_angle)
    try:
        cx, cy = (float(v) for v in clamp_xy)
    except (TypeError, ValueError):
        raise ValueError(f"clamp_xy must be two numbers, got {clamp_xy!r}") from None
    if not (math.isfinite(cx) and math.isfinite(cy)):
        raise ValueError(f"clamp_xy must be finite, got {clamp_xy!r}")
    clamp = np.array([cx, cy])
    fit_L = bool(length is None if fit_length is None else fit_length)
    if len(P) < 3 + fit_L:
        raise ValueError(f"need at least {3 + fit_L} points to fit {1 + fit_L} parameter(s), "
                         f"got {len(P)}")
    arc = float(np.sum(np.hypot(*np.diff(np.vstack([clamp, P]), axis=0).T)))
    L0 = _positive("length", length) if length is not None else arc
    if not L0 > 0:
        raise ValueError("the points coincide with the clamp: nothing to fit")
    # start: l_eg from the chord to the last point (exact inversion, coarse tolerance)
    chord = math.atan2(-(P[-1, 1] - cy), P[-1, 0] - cx)
    lam0 = 1.0
    if _limits("chord_angle", alpha)[0] < chord < np.pi / 2:
        lam_c, _, st, _, _ = _invert("chord_angle", chord, alpha, xtol=1e-3)
        lam0 = lam_c if st == 0 else lam0
    model = _CurveModel(P, clamp, alpha, None if fit_L else L0)
    p0 = np.array([math.log(lam0)] + ([math.log(L0)] if fit_L else []))
    lo_q, hi_q = (math.log(v) for v in L_OVER_L_RANGE)
    lb = np.array([lo_q] + ([-np.inf] if fit_L else []))
    ub = np.array([hi_q] + ([np.inf] if fit_L else []))
    nan = float("nan")
    try:
        res = least_squares(lambda p: model.evaluate(p)[0], p0, jac=lambda p: model.evaluate(p)[1],
                            bounds=(lb, ub), method="trf", x_scale=1.0,
                            xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200)
    except RuntimeError as exc:
        return CantileverFit(False, 3, f"the model solve failed: {exc}", nan, nan, L0, nan,
                             fit_L, nan, nan, np.full(len(P), nan), np.full(len(P), nan),
                             len(P), 0, (cx, cy), None)
    r, J, sol, foot = model.evaluate(res.x)
    lam = math.exp(res.x[0])
    L = math.exp(res.x[1]) if fit_L else L0
    dof = len(P) - len(res.x)
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.pinv(J.T @ J)
    grad = np.array([-1.0] + ([1.0] if fit_L else []))    # ln l_eg = ln L - ln(L/l_eg)
    l_eg = L / lam
    l_se = l_eg * math.sqrt(max(float(grad @ cov @ grad), 0.0))
    L_se = L * math.sqrt(max(cov[1, 1], 0.0)) if fit_L else nan
    at_edge = min(res.x[0] - lo_q, hi_q - res.x[0]) < 1e-6
    if res.status <= 0:
        status, msg = 1, f"least squares did not converge: {res.message}"
    elif at_edge:
        status, msg = 2, (f"L/l_eg ran to the edge of the searched range {L_OVER_L_RANGE}: "
                          f"the points do not look like a cantilever with this clamp")
    else:
        status, msg = 0, f"converged ({res.message})"
    return CantileverFit(status == 0, status, msg, l_eg, l_se, L, L_se, fit_L, lam,
                         float(np.sqrt(np.mean(r * r))), r, foot, len(P), int(res.nfev),
                         (cx, cy), sol)
