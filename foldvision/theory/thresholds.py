"""The fold family's critical points, each solved directly (not read off a table).

=================  ==========================================  ============================
threshold          defining condition                          paper
=================  ==========================================  ============================
flip (delta_-)     end force vanishes, n_y(1) = 0              delta 1.21, b 3.57, H 0.93
flat end (delta_+) end arrives flat, theta(1) = pi             delta 2.48, b 4.68
area maximum       dA / dtheta_1 = 0 along the family          delta 2.02, V 1.51 l^2 w
gap limit point    d delta / dtheta_1 = 0 (largest gap)        (not printed)
flip-only mu       |cot(theta_1 / 2)| at the flip              0.39
slip (mu)          |n_x| = mu n_y(1)  <=>  theta_1 = 2 pi - 2 atan(1 / mu)   mu 0.28 -> 1.61
=================  ==========================================  ============================

The end angle theta_1 parametrises the family monotonically from the pulling side, through
the flip, delta_+, the area maximum and the gap's limit point (it falls from ~261 degrees to
below 90), so the extrema are roots of a derivative along the family, computed exactly from
the bordered Jacobian: du/dtheta_1 = J^-1 e, no finite differences.

The slip condition uses the first integral: n_x / n_y(1) = cot(theta_1 / 2) exactly, so the
friction ratio is never formed as 0/0 at the flip, where both forces vanish.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import _collocation as col
from ._chebyshev import cheb_grid
from .fold import DEFAULT_N, FoldSolution, _seed, _summarise, solve_condition


@dataclass(frozen=True)
class Threshold:
    """A critical member of the family; lengths in l_eg."""

    name: str
    success: bool
    message: str
    delta: float
    b: float
    H: float
    area: float
    end_angle: float
    friction_ratio: float
    solution: FoldSolution

    def as_dict(self) -> dict:
        return {"delta": self.delta, "b": self.b, "H": self.H, "area": self.area,
                "end_angle_deg": float(np.degrees(self.end_angle)),
                "friction_ratio": self.friction_ratio}


def _threshold(name: str, sol: FoldSolution, message: str = "") -> Threshold:
    return Threshold(name=name, success=sol.success, message=message or sol.message,
                     delta=sol.delta, b=sol.b, H=sol.H, area=sol.area,
                     end_angle=sol.end_angle, friction_ratio=sol.friction_ratio, solution=sol)


@lru_cache(maxsize=8)
def flip(n: int = DEFAULT_N) -> Threshold:
    """delta_-: the lower layer's push on the end vanishes; beyond it the fold flips open."""
    grid = cheb_grid(n)
    return _threshold("flip", _summarise(grid, np.array(_seed(n)), True, "converged"))


class _FamilyWalker:
    """Moves along the family in the end angle theta_1, which is monotone along it.

    Each move predicts with the tangent du/dtheta_1 (one solve of the bordered Jacobian,
    which the extremum searches need anyway) and corrects with Newton at fixed theta_1, so
    a move costs two or three Newton iterations; moves longer than ``max_move`` are split.
    """

    max_move = np.radians(25.0)

    def __init__(self, n: int, u: np.ndarray):
        self.n = n
        self.grid = cheb_grid(n)
        self.u = np.array(u, dtype=float)
        self.du = self._tangent(self.u)
        self.ok, self.message = True, "converged"

    def _tangent(self, u: np.ndarray) -> np.ndarray:
        n = self.n
        J = np.empty((n + 4, n + 4))
        J[:-1] = col.core_jacobian(self.grid, u)
        J[-1] = 0.0
        J[-1, n] = 1.0
        rhs = np.zeros(n + 4)
        rhs[-1] = 1.0
        return np.linalg.solve(J, rhs)

    def move_to(self, theta1: float) -> bool:
        n = self.n
        start = self.u[n]
        moves = max(1, int(np.ceil(abs(theta1 - start) / self.max_move)))
        for target in np.linspace(start, theta1, moves + 1)[1:]:
            guess = self.u + self.du * (target - self.u[n])
            out = solve_condition(self.grid, guess, col.end_angle_condition, target)
            if not out.converged:
                self.ok, self.message = False, f"{out.message} at theta_1 = {np.degrees(target):.4f} deg"
                return False
            self.u = out.u
            self.du = self._tangent(self.u)
        self.ok, self.message = True, "converged"
        return True

    def derivative(self, quantity: str) -> float:
        """d(quantity)/d(theta_1) along the family at the current point."""
        grad = {"area": col.area_value, "delta": col.gap_condition,
                "beta": col.free_length_condition}[quantity]
        return float(grad(self.grid, self.u)[1] @ self.du)

    def solution(self) -> FoldSolution:
        return _summarise(self.grid, self.u, self.ok, self.message)


def _secant_root(f, a: float, b: float, fa: float, fb: float, *, xtol: float = 1e-13,
                 max_iter: int = 40) -> float:
    """Root of f in the bracket [a, b]: secant steps, bisection whenever one leaves it."""
    if fa * fb > 0:
        raise ValueError(f"no sign change between {a:.6g} and {b:.6g}")
    x0, f0, x1, f1 = a, fa, b, fb
    lo, flo, hi = a, fa, b
    for _ in range(max_iter):
        x = x1 - f1 * (x1 - x0) / (f1 - f0) if f1 != f0 else 0.5 * (lo + hi)
        if not min(lo, hi) < x < max(lo, hi):
            x = 0.5 * (lo + hi)
        fx = f(x)
        if fx == 0 or abs(x - x1) < xtol:
            return x
        if np.sign(fx) == np.sign(flo):
            lo, flo = x, fx
        else:
            hi = x
        x0, f0, x1, f1 = x1, f1, x, fx
    return x1


@lru_cache(maxsize=8)
def flat_end(n: int = DEFAULT_N) -> Threshold:
    """delta_+: the end arrives flat (theta_1 = pi); past it the end lies flat."""
    walk = _FamilyWalker(n, np.array(_seed(n)))
    walk.move_to(np.pi)
    return _threshold("flat_end", walk.solution())


def _extremum(n: int, quantity: str, known: list[np.ndarray], name: str, *,
              search_below: float | None = None) -> Threshold:
    """Where d(quantity)/d(theta_1) = 0, bracketed by solutions ``known`` on the family.

    Every evaluated point is kept and each new end angle starts from the nearest one, so
    the secant iterates cost one short move each. With ``search_below`` the bracket's lower
    end is not known: the search steps down in end angle from the lowest known point, by
    ``search_below`` radians at a time, until the derivative changes sign.
    """
    walkers = [_FamilyWalker(n, u) for u in known]
    points = {float(w.u[n]): (w.u, w.du) for w in walkers}
    walk = walkers[0]

    def g(th1):
        near = min(points, key=lambda t: abs(t - th1))
        walk.u, walk.du = points[near]
        if not walk.move_to(th1):
            raise RuntimeError(walk.message)
        points[float(th1)] = (walk.u, walk.du)
        return walk.derivative(quantity)

    try:
        angles = sorted(points)
        values = {t: g(t) for t in angles}
        if search_below is not None:
            t = angles[0]
            while values[t] * values[angles[-1]] > 0 and t > np.radians(30.0):
                t -= search_below
                values[t] = g(t)
            angles = sorted(values)
            lo = angles[0]
        else:
            lo = angles[0]
        hi = angles[-1] if search_below is None else min(a for a in angles if a > lo)
        root = _secant_root(g, lo, hi, values[lo], values[hi])
        g(root)
    except (ValueError, RuntimeError) as exc:
        walk.ok, walk.message = False, f"could not locate the {quantity} extremum: {exc}"
    return _threshold(name, walk.solution())


@lru_cache(maxsize=8)
def area_maximum(n: int = DEFAULT_N) -> Threshold:
    """delta_*: the enclosed area (volume per width) is largest; between delta_- and delta_+."""
    known = [flat_end(n).solution._u, flip(n).solution._u]
    return _extremum(n, "area", known, "area_maximum")


@lru_cache(maxsize=8)
def gap_limit(n: int = DEFAULT_N) -> Threshold:
    """The largest gap on the family (its limit point), past delta_+: not a physical fold."""
    return _extremum(n, "delta", [flat_end(n).solution._u], "gap_limit",
                     search_below=np.radians(15.0))


@lru_cache(maxsize=8)
def free_length_maximum(n: int = DEFAULT_N) -> Threshold:
    """The family's largest free length (its turning point in b), past the gap limit.

    No member of the fold family, physical or not, has a free length above this: a request
    for a longer fold is refused rather than sent to Newton from a guess it cannot reach.
    """
    return _extremum(n, "beta", [gap_limit(n).solution._u], "free_length_maximum",
                     search_below=np.radians(15.0))


@lru_cache(maxsize=8)
def family_anchors(n: int = DEFAULT_N) -> tuple:
    """Members of the family every 5 degrees of end angle, from the pulling side (261 deg)
    to the free-length turning point: warm starts for single solves (deterministic, cheap).
    """
    top = free_length_maximum(n)
    flip_angle = flip(n).end_angle
    grid_deg = np.arange(95.0, 261.0, 5.0)
    up = [a for a in np.radians(grid_deg) if a > flip_angle]
    down = [a for a in np.radians(grid_deg[::-1]) if top.end_angle < a < flip_angle]
    anchors = []
    for path in (up, down):
        walk = _FamilyWalker(n, np.array(_seed(n)))
        for th in path:
            if not walk.move_to(th):
                break
            anchors.append(walk.u.copy())
    anchors.append(top.solution._u)
    return tuple(anchors)


def mu_flip_only(n: int = DEFAULT_N) -> float:
    """The friction coefficient above which the fold can only flip, never slip."""
    return flip(n).friction_ratio


def slip_end_angle(mu: float) -> float:
    """End angle at which |n_x| = mu n_y(1): theta_1 = 2 pi - 2 atan(1 / mu)."""
    return 2.0 * np.pi - 2.0 * np.arctan2(1.0, mu)


def _friction_condition(mu: float):
    """|n_x| = mu n_y(1) with n_x < 0 (the lower layer pushes the end away from the fold)."""
    def condition(grid, u):
        g = np.zeros_like(u)
        g[col.NX] = 1.0
        g[col.NY1] = mu
        return u[col.NX] + mu * u[col.NY1], g
    return condition


def slip(mu: float, n: int = DEFAULT_N, *, end_height: float = 0.0) -> Threshold:
    """The gap at which an end with static friction ``mu`` starts to slip.

    Coming down from delta_+ the friction ratio grows from 0 to mu_flip at the flip; with
    ``mu < mu_flip`` the end slips first, at a gap above delta_-. With ``mu >= mu_flip`` it
    never slips: the result is the flip, and the message says so. ``mu = 0`` slips at
    delta_+ (any end not arriving flat pushes sideways).
    """
    mu = float(mu)
    if not np.isfinite(mu) or mu < 0:
        raise ValueError(f"mu must be a non-negative friction coefficient, got {mu!r}")
    fl = flip(n)
    if mu >= fl.friction_ratio:
        return Threshold(**{**fl.__dict__, "name": "slip",
                            "message": f"mu = {mu:g} >= mu_flip = {fl.friction_ratio:.6f}: "
                                       "the fold flips (delta_-) before it can slip"})
    target = slip_end_angle(mu)
    start = min((flat_end(n), fl), key=lambda t: abs(t.end_angle - target))
    walk = _FamilyWalker(n, start.solution._u)
    walk.move_to(target)
    if end_height == 0.0 or not walk.ok:
        return _threshold("slip", walk.solution())
    # a raised end (thickness): |n_x| = mu n_y(1) directly, continued from the thin slip
    from .fold import _thicken

    grid = cheb_grid(n)
    out = _thicken(grid, walk.u, _friction_condition(mu), 0.0, end_height, 1e-12)
    return _threshold("slip", _summarise(grid, out.u, out.converged, out.message,
                                         end_height=end_height))


def slip_gap(mu, n: int = DEFAULT_N, *, end_height: float = 0.0):
    """delta_slip(mu) / l_eg, vectorised over mu (the flip gap where mu >= mu_flip)."""
    mus = np.atleast_1d(np.asarray(mu, dtype=float))
    out = np.array([slip(m, n, end_height=end_height).delta for m in mus])
    return out if np.ndim(mu) else float(out[0])


def mu_from_slip_gap(delta: float, n: int = DEFAULT_N) -> float:
    """Inverse of :func:`slip_gap`: the mu whose slip threshold is at ``delta`` (in l_eg).

    Defined on [delta_-, delta_+]; outside it raises ValueError (below delta_- only a
    lower bound mu >= mu_flip is known, which the caller must treat as such).
    """
    lo, hi = flip(n).delta, flat_end(n).delta
    if not lo <= delta <= hi:
        raise ValueError(f"a slip gap must lie in [delta_-, delta_+] = [{lo:.6f}, {hi:.6f}] l_eg, got {delta!r}")
    from .fold import solve_fold

    return float(solve_fold(delta=delta, n=n).friction_ratio)


def fold_length_range(n: int = DEFAULT_N) -> tuple[float, float]:
    """Sheet length one fold uses, (delta_- + b_-, delta_+ + b_+) in l_eg (paper: 4.8, 7.2)."""
    lo, hi = flip(n), flat_end(n)
    return lo.delta + lo.b, hi.delta + hi.b


def all_thresholds(n: int = DEFAULT_N) -> dict[str, Threshold]:
    """Every threshold of the family, keyed by name (slip at the paper's mu = 0.28)."""
    return {"flip": flip(n), "flat_end": flat_end(n), "area_maximum": area_maximum(n),
            "gap_limit": gap_limit(n), "slip_mu_0.28": slip(0.28, n)}
