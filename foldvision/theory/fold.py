"""The soft fold: the free part of a heavy elastica between lift-off and touch-down.

Dimensionless problem (paper, Eq. 2), lengths in units of l_eg, arc length scaled by b::

    theta'' + n_y cos(theta) - n_x sin(theta) = 0,     n_y' = (b / l_eg)^3,
    x(0) = y(0) = theta(0) = theta'(0) = 0,   y(1) = 0,   theta'(1) = 0,   x(1) = -delta / b.

The sheet lies on the table for s < 0 heading +x, lifts off at the origin, turns over and
lands on the lower layer a gap delta behind the lift-off point, at x = -delta (this is the
sign that puts the end on the lower layer). Forces are reported in units of B / l_eg^2
(= rho g w h l_eg, the weight of one l_eg of sheet); ``n_y_end >= 0`` is the lower layer's
push on the end.

First integral: ``I = theta'^2 / 2 + n_y sin(theta) + n_x cos(theta) - beta y`` is constant
along s (y in units of b). At s = 0 it equals n_x; at s = 1 it gives
``n_y(1) sin(theta_1) = n_x (1 - cos(theta_1))``, so the friction ratio at the end is
``n_x / n_y(1) = cot(theta_1 / 2)`` — finite at the flip, where both forces vanish.

Past delta_+ the physical end lies flat on the lower layer with a dead length and the free
loop stays the delta_+ loop: :func:`solve_fold` with ``delta > delta_+`` returns exactly that
(``regime == "flat_end"``, ``dead_length = delta - delta_+``). The mathematical branch goes
on beyond delta_+ with the end angle below pi (the tip would dig into the lower layer);
those members are returned only when asked for by free length or end angle, flagged
``regime == "penetrating"``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.polynomial import chebyshev as _cheb

from . import _collocation as col
from ._chebyshev import ChebGrid, cheb_grid, interpolate, tail_ratio
from ._newton import newton

DEFAULT_N = 64
#: Newton tolerance on the (relative) step; round-off in the step is ~1e-12 at DEFAULT_N
DEFAULT_TOL = 1e-12

REGIMES = ("fold", "flat_end", "pulling", "penetrating", "none")


@dataclass(frozen=True)
class FoldSolution:
    """One member of the fold family, in units of l_eg; arrays are at the collocation nodes.

    ``success`` means Newton converged *and* the solution passed its checks (ODE residual
    between the nodes, first integral, resolution). ``is_fold`` additionally requires the
    shape to be physical (end force >= 0, end not below the lower layer).
    """

    success: bool
    status: int          # 0 ok; 1 no convergence; 2 failed checks; 3 bad request
    message: str
    regime: str          # one of REGIMES
    s: np.ndarray        # arc length from lift-off, in l_eg (0 .. b)
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    kappa: np.ndarray    # curvature, per l_eg
    n_y: np.ndarray      # vertical internal force along s, in B / l_eg^2
    n_x: float           # horizontal force (constant), in B / l_eg^2
    b: float             # free length
    delta: float         # gap between the contacts (including any dead length)
    H: float             # fold height
    s_H: float           # arc length of the highest point
    area: float          # enclosed area / l_eg^2 (volume / (l_eg^2 w))
    end_angle: float     # theta at the free end, radians (pi = arrives flat)
    n_y_end: float       # lower layer's push on the end, in B / l_eg^2
    friction_ratio: float  # |n_x| / n_y_end from the first integral, |cot(theta_1 / 2)|
    dead_length: float   # flat end length past delta_+ (0 otherwise)
    residual: float      # max ODE residual between the nodes, relative to beta
    first_integral_error: float
    resolution: float    # Chebyshev tail / max coefficient
    n_nodes: int
    _u: np.ndarray = field(repr=False, default=None)

    @property
    def is_fold(self) -> bool:
        return self.success and self.regime in ("fold", "flat_end")

    def sample(self, n_points: int = 400) -> dict[str, np.ndarray]:
        """The shape at ``n_points`` equally spaced arc lengths (spectrally interpolated)."""
        grid = cheb_grid(self.n_nodes - 1)
        s = np.linspace(0.0, 1.0, n_points)
        x, y, th, k = interpolate(grid, np.vstack([self.x, self.y, self.theta, self.kappa]), s)
        return {"s": s * self.b, "x": x, "y": y, "theta": th, "kappa": k}


@lru_cache(maxsize=16)
def _midpoint_operators(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodal values -> (values, second derivatives) at the n mid-points between nodes."""
    grid = cheb_grid(n)
    t_mid = -np.cos(np.pi * (np.arange(n) + 0.5) / n)
    V = _cheb.chebvander(t_mid, n)
    d2 = np.array([np.pad(_cheb.chebder(np.eye(n + 1)[k], 2), (0, 2)) for k in range(n + 1)]).T
    M0 = V @ grid.to_coef
    M2 = 4.0 * V @ d2 @ grid.to_coef
    for a in (M0, M2):
        a.setflags(write=False)
    return M0, M2


def ode_residual_between_nodes(grid: ChebGrid, u: np.ndarray) -> float:
    """Max |theta'' + n_y cos(theta) - n_x sin(theta)| at the mid-points between the nodes.

    The operators go through the Chebyshev coefficients of the interpolant (round-off
    ~ n^2 eps) rather than a differentiation matrix on a finer grid (~ n^4 eps), so the
    number measures truncation error, not the way it was computed.
    """
    th = u[:-3]
    n_x, n_y1, beta = u[col.NX], u[col.NY1], u[col.BETA]
    M0, M2 = _midpoint_operators(grid.n)
    th_m = M0 @ th
    s_m = 0.5 * (1.0 - np.cos(np.pi * (np.arange(grid.n) + 0.5) / grid.n))
    ode = M2 @ th + (n_y1 - beta * (1.0 - s_m)) * np.cos(th_m) - n_x * np.sin(th_m)
    return float(np.max(np.abs(ode)))


def _summarise(grid: ChebGrid, u: np.ndarray, converged: bool, newton_msg: str,
               *, tol_check: float = 1e-8, dead_length: float = 0.0,
               end_height: float = 0.0) -> FoldSolution:
    th = u[:-3].copy()
    n_x, n_y1, beta = float(u[col.NX]), float(u[col.NY1]), float(u[col.BETA])
    b = float(np.cbrt(beta)) if beta > 0 else float("nan")
    c, sn = np.cos(th), np.sin(th)
    xb, yb = grid.Q @ c, grid.Q @ sn                       # in units of b
    dth = grid.D @ th
    n_y_b = n_y1 - beta * (1.0 - grid.s)
    # first integral, in units of B / b^2, measured against the size of the forces
    I = 0.5 * dth**2 + n_y_b * sn + n_x * c - beta * yb
    force_scale = max(1.0, beta, abs(n_x))
    fi_err = float(np.max(np.abs(I - n_x)) / force_scale)
    # ODE residual between the nodes: the degree-n interpolant on a grid twice as fine
    resid = ode_residual_between_nodes(grid, u) / force_scale
    tail = tail_ratio(grid, th)
    # highest point: refine the node maximum with Newton on y' = sin(theta) = 0
    j = int(np.argmax(yb))
    s_h = float(grid.s[j])
    if 0 < j < grid.n:
        for _ in range(30):
            t_h, dt_h = interpolate(grid, np.vstack([th, dth]), s_h)[:, 0]
            step = np.sin(t_h) / (np.cos(t_h) * dt_h) if np.cos(t_h) * dt_h != 0 else 0.0
            s_h = float(np.clip(s_h - step, 0.0, 1.0))
            if abs(step) < 1e-15:
                break
    y_h = float(interpolate(grid, grid.Q @ sn, s_h)[0]) if 0 < j < grid.n else float(yb[j])
    area_l2 = float(col.area_value(grid, u)[0])
    theta1 = float(th[-1])
    if end_height == 0.0:
        # first integral: n_x / n_y(1) = cot(theta_1 / 2), finite at the flip (0/0 there)
        ratio = abs(1.0 / np.tan(0.5 * theta1)) if np.sin(0.5 * theta1) != 0 else float("inf")
    else:
        # a raised end breaks that identity (n_y(1) sin = n_x (1 - cos) + beta e / b): the
        # ratio really does diverge at the flip, so a thick fold always slips just before it
        ratio = abs(n_x) / n_y1 if n_y1 > 0 else float("inf")
    scale = b * b
    ok_checks = resid < tol_check and fi_err < tol_check and tail < 1e-8
    if n_y1 / scale < -1e-9:
        regime = "pulling"
    elif theta1 < np.pi - 1e-9:
        regime = "penetrating"
    else:
        regime = "flat_end" if dead_length > 0 else "fold"
    if not converged:
        status, msg = 1, newton_msg
    elif not ok_checks:
        status = 2
        msg = (f"converged but failed its checks: residual {resid:.1e}, first integral "
               f"{fi_err:.1e}, Chebyshev tail {tail:.1e} (raise n)")
    else:
        status = 0
        msg = {
            "fold": "a fold",
            "flat_end": f"past delta_+: the delta_+ loop with a dead length {dead_length:.6g} l_eg",
            "pulling": "not a fold: the end would have to pull on the lower layer (below the flip threshold)",
            "penetrating": "not a fold: the end would dig into the lower layer (past delta_+; the "
                           "physical state is the delta_+ loop with a dead length)",
        }[regime]
    return FoldSolution(
        success=bool(converged and ok_checks), status=status, message=msg, regime=regime,
        s=grid.s * b, x=xb * b, y=yb * b, theta=th, kappa=dth / b,
        n_y=n_y_b / scale, n_x=n_x / scale, b=b, delta=float(-xb[-1] * b) + dead_length,
        H=y_h * b, s_H=s_h * b, area=area_l2, end_angle=theta1, n_y_end=n_y1 / scale,
        friction_ratio=float(ratio), dead_length=dead_length, residual=resid,
        first_integral_error=fi_err, resolution=tail, n_nodes=grid.n + 1, _u=u.copy(),
    )


CONDITIONS = {
    "delta": col.gap_condition,
    "b": col.free_length_condition,
    "end_angle": col.end_angle_condition,
    "end_force": col.end_force_condition,
}


def solve_condition(grid: ChebGrid, u0: np.ndarray, condition, target: float,
                    *, tol: float = DEFAULT_TOL, end_height: float = 0.0):
    """Newton on the core system closed by ``condition(u) = target``."""
    n = grid.n

    def fun(u):
        F = np.empty(n + 4)
        J = np.empty((n + 4, n + 4))
        F[:-1] = col.core_residual(grid, u, end_height)
        J[:-1] = col.core_jacobian(grid, u, end_height)
        val, g = condition(grid, u)
        F[-1] = val - target
        J[-1] = g
        return F, J

    return newton(fun, u0, tol=tol, max_step=1.0, capped=slice(0, n + 1))


def initial_guess(grid: ChebGrid, *, beta: float = 45.6, theta1: float = 3.9) -> np.ndarray:
    """A loop-shaped guess: theta rising smoothly from 0 to theta1 with zero end slopes."""
    s = grid.s
    u = np.zeros(grid.n + 4)
    u[:-3] = theta1 * s * s * (3.0 - 2.0 * s)
    u[col.BETA] = beta
    return u


def resample(u: np.ndarray, n_new: int) -> np.ndarray:
    """Move an unknown vector to another Chebyshev resolution (spectral interpolation)."""
    n_old = u.size - 4
    if n_old == n_new:
        return u.copy()
    th = interpolate(cheb_grid(n_old), u[:-3], cheb_grid(n_new).s)
    return np.concatenate([th, u[-3:]])


@lru_cache(maxsize=4)
def _seed(n: int) -> tuple:
    """The flip solution, from the loop guess: the seed every other solve starts from."""
    grid = cheb_grid(n)
    out = solve_condition(grid, initial_guess(grid), col.end_force_condition, 0.0)
    if not out.converged:  # pragma: no cover - the guess is close; this would be a bug
        raise RuntimeError(f"could not seed the fold family: {out.message}")
    return tuple(out.u)


def _warm_start(n: int, key: str, value: float) -> np.ndarray:
    """A start for a request: the anchor of the family nearest in the requested quantity.

    For a gap only the anchors with the end at or above flat are used: on that part of the
    family the gap rises monotonically, so the nearest anchor is on the right side.
    """
    from .thresholds import family_anchors  # local import: thresholds builds on this module

    grid = cheb_grid(n)
    anchors = family_anchors(n)
    if key == "delta":
        pool = [u for u in anchors if u[n] >= np.pi - 1e-12]
        score = [abs(col.gap_condition(grid, u)[0] - value) for u in pool]
    elif key == "b":
        pool = list(anchors)
        score = [abs(np.cbrt(u[col.BETA]) - value) for u in pool]
    else:
        pool = list(anchors)
        score = [abs(u[n] - value) for u in pool]
    return np.array(pool[int(np.argmin(score))])


def solve_fold(*, delta: float | None = None, b: float | None = None,
               end_angle: float | None = None, n: int = DEFAULT_N,
               tol: float = DEFAULT_TOL, guess: FoldSolution | None = None,
               end_height: float = 0.0) -> FoldSolution:
    """Solve the soft fold for a gap, a free length or an end angle (lengths in l_eg).

    Exactly one of ``delta``, ``b`` (free length) or ``end_angle`` (radians) is given.

    ``delta > delta_+`` returns the delta_+ loop with ``dead_length = delta - delta_+``
    (``regime="flat_end"``): the free loop cannot grow past delta_+. Requests below the flip
    converge to the mathematical solution and are flagged ``regime="pulling"``,
    ``is_fold=False``; free lengths or end angles past delta_+ are flagged
    ``"penetrating"``. A solve that does not converge has ``success=False`` and a message.

    ``end_height`` (t / l_eg for a sheet of thickness t) raises the end onto the lower
    layer's top surface; 0 is the paper's thin-sheet theory. The thick solution is reached
    from the thin one by continuation in the end height.

    Examples
    --------
    >>> from foldvision.theory import solve_fold
    >>> f = solve_fold(delta=1.8)
    >>> f.is_fold, round(f.H, 4), round(f.b, 4)
    (True, 0.9495, 4.0892)
    """
    given = {k: v for k, v in (("delta", delta), ("b", b), ("end_angle", end_angle)) if v is not None}
    if len(given) != 1:
        raise ValueError(f"give exactly one of delta, b or end_angle; got {sorted(given) or 'none'}")
    (key, value), = given.items()
    value = float(value)
    if not np.isfinite(value) or (key != "end_angle" and value <= 0):
        raise ValueError(f"{key} must be a positive finite number (in units of l_eg), got {value!r}")
    end_height = float(end_height)
    if not (np.isfinite(end_height) and 0.0 <= end_height < 0.5):
        raise ValueError(f"end_height must be a sheet thickness in l_eg in [0, 0.5), got {end_height!r}")
    if end_height > 0.0:
        return _solve_thick(key, value, n=n, tol=tol, end_height=end_height)
    from .thresholds import flat_end, free_length_maximum  # local: thresholds builds on this

    grid = cheb_grid(n)
    if key == "delta":
        plus = flat_end(n=n)
        if value > plus.delta:
            return _summarise(grid, plus.solution._u, True, "converged",
                              dead_length=value - plus.delta)
    if key == "b":
        top = free_length_maximum(n=n)
        if value > top.b:
            return _refusal(grid, top.solution._u,
                            f"no fold has free length b = {value:g} l_eg: the fold family's free "
                            f"length peaks at b = {top.b:.6f} l_eg (its turning point, past "
                            f"delta_+), and physical folds end at b_+ (delta_+)")
    u0 = resample(guess._u, n) if guess is not None else _warm_start(n, key, value)
    target = value ** 3 if key == "b" else value
    out = solve_condition(grid, u0, CONDITIONS[key], target, tol=tol)
    return _summarise(grid, out.u, out.converged, out.message)


def _thicken(grid: ChebGrid, u: np.ndarray, condition, target: float, end_height: float,
             tol: float):
    """Continue a solution from end height 0 to ``end_height`` at a fixed closing condition."""
    steps = max(1, int(np.ceil(end_height / 0.02)))
    out = None
    for e in np.linspace(0.0, end_height, steps + 1)[1:]:
        out = solve_condition(grid, u, condition, target, tol=tol, end_height=e)
        if not out.converged:
            return out
        u = out.u
    return out


def _solve_thick(key: str, value: float, *, n: int, tol: float, end_height: float) -> FoldSolution:
    grid = cheb_grid(n)
    if key == "delta":
        from .thresholds import flat_end

        plus = _thicken(grid, flat_end(n).solution._u, col.end_angle_condition, np.pi,
                        end_height, tol)
        if not plus.converged:
            return _summarise(grid, plus.u, False, plus.message, end_height=end_height)
        plus_delta = float(col.gap_condition(grid, plus.u)[0])
        if value > plus_delta:
            return _summarise(grid, plus.u, True, "converged", dead_length=value - plus_delta,
                              end_height=end_height)
    thin = solve_fold(**{key: value}, n=n, tol=tol)
    if not thin.success:
        return thin
    target = value ** 3 if key == "b" else value
    out = _thicken(grid, thin._u, CONDITIONS[key], target, end_height, tol)
    return _summarise(grid, out.u, out.converged, out.message, end_height=end_height)


def _refusal(grid: ChebGrid, u: np.ndarray, message: str) -> FoldSolution:
    """A request with no solution: a result that says so, with NaN numbers, never a shape."""
    nan = float("nan")
    empty = np.full(grid.n + 1, nan)
    return FoldSolution(
        success=False, status=3, message=message, regime="none", s=empty, x=empty, y=empty,
        theta=empty, kappa=empty, n_y=empty, n_x=nan, b=nan, delta=nan, H=nan, s_H=nan,
        area=nan, end_angle=nan, n_y_end=nan, friction_ratio=nan, dead_length=0.0,
        residual=nan, first_integral_error=nan, resolution=nan, n_nodes=grid.n + 1,
        _u=np.full_like(u, nan))
