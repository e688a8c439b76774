"""The Peirce cantilever: a heavy strip clamped at one end, overhanging a length L.

This is the bending test that measures l_eg = (B / rho g w h)^(1/3) for sheets whose modulus
is unknown (fabrics, crepes). The strip leaves the clamp at ``clamp_angle`` = alpha to the
horizontal (positive: pointing up) and bends under its own weight; l_eg is the only length.
Arc length s in [0, 1] is scaled by L and beta = (L / l_eg)^3. The part beyond s weighs
beta (1 - s) (in B / L^2), so the internal force on [0, s] from the part beyond is
n = (0, -beta (1 - s)) and moment balance theta'' + n_y cos(theta) - n_x sin(theta) = 0 is::

    theta'' = beta (1 - s) cos(theta),   theta(0) = alpha,   theta'(1) = 0,
    x' = cos(theta),  y' = sin(theta),   x(0) = y(0) = 0.

It droops: theta'(s) = -integral_s^1 beta (1 - t) cos(theta) dt < 0 while |theta| < pi/2.
It is the Euler-Lagrange equation of E = integral theta'^2 / 2 + beta (1 - s) sin(theta) ds
(bending plus the weight's height), so the second variation
-phi'' - beta (1 - s) sin(theta) phi (phi(0) = 0, phi'(1) = 0) decides stability; for the
straight upright column (theta = pi/2) its lowest eigenvalue vanishes at Greenhill's load.

Two exact identities check every solution (neither is imposed by the collocation):

- first integral: I = theta'^2 / 2 - beta (1 - s) sin(theta) - beta y is constant, which
  gives the tip height y(1) = sin(alpha) - theta'(0)^2 / (2 beta);
- global moment balance: -theta'(0) = beta integral_0^1 x ds (the clamp holds the weight).

Numerics: Chebyshev collocation for phi = theta - alpha (so a small deflection keeps its
relative precision), damped Newton with the analytic Jacobian, natural continuation in
log(beta) from beta <= 1 with a tangent predictor, a cap on the predicted change and a
refusal of correctors that stray from the prediction (so a step cannot hop onto another
branch: the opposite lean or a higher buckling mode of a near-upright strip), and the
number of nodes raised until the solution passes its checks. Near the clamp the strip turns
in a layer of width ~ beta^(-1/2) L; Chebyshev nodes crowd there as 1/n^2, hence
n ~ (L / l_eg)^(3/4): 49 nodes at L/l_eg = 2, 193 at 30, and the default cap of 257 nodes
reaches L/l_eg ~ 60 (beyond, a clear failure; raise ``max_n``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.polynomial import chebyshev as _cheb

from ._chebyshev import ChebGrid, cheb_grid, interpolate
from ._newton import newton

__all__ = ["CantileverSolution", "greenhill_beta", "greenhill_length", "peirce_bending_length",
           "peirce_rigidity", "solve_cantilever"]

DEFAULT_TOL = 1e-12   # Newton tolerance on the relative step
CHECK_TOL = 1e-8      # ODE residual between nodes, first integral, moment balance (relative)
TAIL_TOL = 1e-10      # Chebyshev tail of phi = theta - alpha (resolution)
N_LADDER = (16, 24, 32, 48, 64, 96, 128, 192, 256, 384)
MAX_N = 256
#: range of L / l_eg the inverse problems and the fit search (the solver itself has no cap)
L_OVER_L_RANGE = (1e-3, 40.0)


# --- input checks --------------------------------------------------------------------------

def _finite(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _positive(name: str, value) -> float:
    v = _finite(name, value)
    if v <= 0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    return v


def _clamp_angle(value) -> float:
    a = _finite("clamp_angle", value)
    if not (-np.pi / 2 < a <= np.pi / 2 + 1e-15):
        raise ValueError(f"clamp_angle must lie in (-pi/2, pi/2] radians (positive = pointing "
                         f"up), got {value!r}")
    return min(a, np.pi / 2)


# --- the collocation system ----------------------------------------------------------------

@lru_cache(maxsize=16)
def _d2_row_sums(n: int) -> np.ndarray:
    return np.abs(cheb_grid(n).D2).sum(axis=1)


def _row_scale(grid: ChebGrid, beta: float) -> np.ndarray:
    """Row equilibration: D2 rows carry entries ~ n^4, so their raw residual has a round-off
    floor far above Newton's ``residual_floor`` at n >= 128; scaled rows sit at ~eps.
    Scaling rows leaves the Newton step unchanged."""
    r = 1.0 / (_d2_row_sums(grid.n) + beta)
    r[0] = 1.0
    r[-1] = 1.0 / np.abs(grid.D[-1]).sum()
    return r


def _system(grid: ChebGrid, alpha: float, beta: float):
    """``fun(phi) -> (F, J)`` for phi(0) = 0, phi'' = beta (1 - s) cos(alpha + phi) at the
    interior nodes, phi'(1) = 0; rows scaled by :func:`_row_scale`."""
    n = grid.n
    load = beta * (1.0 - grid.s[1:n])
    rs = _row_scale(grid, beta)
    template = np.zeros((n + 1, n + 1))
    template[0, 0] = 1.0
    template[1:n] = grid.D2[1:n]
    template[n] = grid.D[-1]
    idx = np.arange(1, n)

    def fun(phi):
        th = alpha + phi[1:n]
        F = np.empty(n + 1)
        F[0] = phi[0]
        F[1:n] = grid.D2[1:n] @ phi - load * np.cos(th)
        F[n] = grid.D[-1] @ phi
        J = template.copy()
        J[idx, idx] += load * np.sin(th)
        return F * rs, J * rs[:, None]

    return fun


def _sensitivity(grid: ChebGrid, alpha: float, beta: float, phi: np.ndarray,
                 wrt: str = "beta") -> np.ndarray:
    """d phi / d beta or d phi / d alpha of the solution: J dphi = -dF (exact, no differencing)."""
    n = grid.n
    _, J = _system(grid, alpha, beta)(phi)
    dF = np.zeros(n + 1)
    th = alpha + phi[1:n]
    if wrt == "beta":
        dF[1:n] = -(1.0 - grid.s[1:n]) * np.cos(th)
    else:
        dF[1:n] = beta * (1.0 - grid.s[1:n]) * np.sin(th)
    return np.linalg.solve(J, -dF * _row_scale(grid, beta))


def _continue(grid: ChebGrid, alpha: float, beta: float, phi: np.ndarray, target: float,
              tol: float, *, wrt: str = "beta", max_change: float = 0.6):
    """Natural continuation of a solution at (alpha, beta) to beta = target (in log beta) or
    to alpha = target (``wrt="alpha"``).

    The step is capped so the tangent predicts a change of at most ``max_change`` rad, and a
    corrector that lands far from its prediction is refused (the Euler error is O(dt^2)
    against a change O(dt), so a large correction means it left the branch): otherwise a
    step past Greenhill's load can converge onto another branch (the opposite lean, a higher
    buckling mode). Returns (phi, converged, message, iterations).
    """
    by_beta = wrt == "beta"
    t, t1 = (math.log(beta), math.log(target)) if by_beta else (alpha, target)
    dt_max = math.log(8.0) if by_beta else 0.1
    dt = math.copysign(min(abs(t1 - t), dt_max / 2), t1 - t)
    its = 0
    while t != t1:
        tangent = _sensitivity(grid, alpha, beta, phi, wrt) * (beta if by_beta else 1.0)
        speed = float(np.max(np.abs(tangent)))
        if speed * abs(dt) > max_change:
            dt *= max_change / (speed * abs(dt))
        last = abs(t1 - t) <= abs(dt) * (1 + 1e-12)
        t_new = t1 if last else t + dt
        change = speed * abs(t_new - t)
        if by_beta:
            a_new, b_new = alpha, (target if last else math.exp(t_new))
        else:
            a_new, b_new = t_new, beta
        guess = phi + tangent * (t_new - t)
        # intermediate points only seed the next prediction: a looser tolerance is enough
        out = newton(_system(grid, a_new, b_new), guess, tol=tol if last else max(tol, 1e-9),
                     max_iter=15, max_step=1.0)
        its += out.iterations
        if out.converged and np.max(np.abs(out.u - guess)) <= 0.3 * change + 1e-4:
            phi, t, alpha, beta = out.u, t_new, a_new, b_new
            if out.iterations <= 4:
                dt = math.copysign(min(2.0 * abs(dt), dt_max), dt)
        else:
            dt *= 0.5
            if abs(dt) < 1e-7:
                where = f"beta = {beta:.6g}" if by_beta else f"clamp angle {alpha:.9f}"
                return phi, False, f"continuation stalled at {where} ({out.message})", its
    return phi, True, "converged", its


def _linear_guess(grid: ChebGrid, alpha: float, beta: float) -> np.ndarray:
    """Small-deflection solution: phi'' = beta (1 - s) cos(alpha) (error O(beta^2))."""
    return -beta * math.cos(alpha) * (1.0 - (1.0 - grid.s) ** 3) / 6.0


def _auto_n(L_over_l: float, max_n: int) -> int:
    need = 10.0 * L_over_l ** 0.75 + 16.0
    for n in N_LADDER:
        if n >= need or n >= max_n:
            return min(n, max_n)
    return max_n


def _resample(phi: np.ndarray, n_new: int) -> np.ndarray:
    n_old = phi.size - 1
    return phi.copy() if n_old == n_new else interpolate(cheb_grid(n_old), phi, cheb_grid(n_new).s)


# --- result ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class CantileverSolution:
    """A clamped heavy strip. Lengths in l_eg, angles in radians, arrays at the nodes.

    ``success`` means Newton converged, the solution passed its checks (ODE residual between
    the nodes, first integral, moment balance, resolution) and it is stable. ``tip_drop`` is
    -y at the free end (positive when the tip is below the clamp); ``end_angle`` is theta at
    the free end (negative when pointing down); ``chord_angle`` = atan2(-y_tip, x_tip), the
    droop of the clamp-to-tip chord below the horizontal (Peirce's angle); ``clamp_moment``
    is the moment the clamp applies, in B / l_eg (= rho g w h l_eg^2), counter-clockwise
    positive: the overhang's weight (L/l_eg) times its centre of mass's lever arm.
    """

    success: bool
    status: int          # 0 ok; 1 no convergence; 2 failed checks; 4 unstable equilibrium
    message: str
    L_over_l: float
    clamp_angle: float
    beta: float          # (L / l_eg)^3
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    kappa: np.ndarray    # curvature, per l_eg
    tip_drop: float
    tip_x: float
    end_angle: float
    chord_angle: float
    clamp_moment: float
    stable: bool
    stability_eigenvalue: float  # lowest eigenvalue of the second variation (1/L^2); nan
    #                              when the Rayleigh bound already guarantees stability
    residual: float
    first_integral_error: float
    moment_balance_error: float
    resolution: float
    n_nodes: int
    iterations: int
    _phi: np.ndarray = field(repr=False, default=None)

    @property
    def tip_drop_over_L(self) -> float:
        return self.tip_drop / self.L_over_l

    @property
    def tip_x_over_L(self) -> float:
        return self.tip_x / self.L_over_l

    def shape(self, unit: str = "l_eg") -> dict[str, np.ndarray]:
        """s, x, y, theta, kappa at the nodes, lengths in ``unit`` ("l_eg" or "L")."""
        k = {"l_eg": 1.0, "L": 1.0 / self.L_over_l}.get(unit)
        if k is None:
            raise ValueError(f"unit must be 'l_eg' or 'L', got {unit!r}")
        return {"s": self.s * k, "x": self.x * k, "y": self.y * k, "theta": self.theta,
                "kappa": self.kappa / k}

    def sample(self, n_points: int = 400, unit: str = "l_eg") -> dict[str, np.ndarray]:
        """The shape at ``n_points`` equally spaced arc lengths (spectrally interpolated)."""
        grid = cheb_grid(self.n_nodes - 1)
        sh = self.shape(unit)
        s = np.linspace(0.0, 1.0, n_points)
        x, y, th, kap = interpolate(grid, np.vstack([sh["x"], sh["y"], sh["theta"], sh["kappa"]]), s)
        return {"s": s * sh["s"][-1], "x": x, "y": y, "theta": th, "kappa": kap}


def _ode_residual_between_nodes(grid: ChebGrid, alpha: float, beta: float, phi: np.ndarray) -> float:
    """Max |phi'' - beta (1 - s) cos(alpha + phi)| at the mid-points between the nodes, with
    derivatives from the Chebyshev coefficients (round-off ~ n^2 eps rather than the n^4 eps
    of a differentiation matrix), so it measures truncation error (see fold.py)."""
    c = grid.to_coef @ phi
    t_mid = -np.cos(np.pi * (np.arange(grid.n) + 0.5) / grid.n)
    ph = _cheb.chebval(t_mid, c)
    d2 = 4.0 * _cheb.chebval(t_mid, _cheb.chebder(c, 2))
    return float(np.max(np.abs(d2 - beta * 0.5 * (1.0 - t_mid) * np.cos(alpha + ph))))


def _lowest_eigenvalue(grid: ChebGrid, potential: np.ndarray) -> float:
    """Lowest eigenvalue of -phi'' + potential phi, phi(0) = 0, phi'(1) = 0, collocated.

    The boundary rows are eliminated (phi_0 = 0; phi_n from D[-1] phi = 0), leaving a
    standard eigenproblem on the interior nodes."""
    n = grid.n
    A = -grid.D2[1:n, 1:n] + np.diag(potential[1:n])
    elim = -grid.D[-1, 1:n] / grid.D[-1, n]            # phi_n in terms of the interior
    A = A - np.outer(grid.D2[1:n, n], elim)
    ev = np.linalg.eigvals(A)
    ev = ev[np.abs(ev.imag) <= 1e-6 * np.abs(ev.real) + 1e-9]
    return float(np.min(ev.real))


def _summarise(grid: ChebGrid, alpha: float, beta: float, phi: np.ndarray, converged: bool,
               message: str, iterations: int) -> CantileverSolution:
    lam = float(np.cbrt(beta))
    th = alpha + phi
    c, sn = np.cos(th), np.sin(th)
    X, Y = grid.Q @ c, grid.Q @ sn                       # in units of L
    dth = grid.D @ phi
    load = beta * (1.0 - grid.s)
    # first integral I = theta'^2/2 - beta (1-s) sin(theta) - beta y, against its terms' size
    terms = np.vstack([0.5 * dth**2, -load * sn, -beta * Y])
    I = terms.sum(axis=0)
    fi_err = float(np.max(np.abs(I - I[0])) / max(np.max(np.abs(terms).sum(axis=0)), 1e-300))
    # relative to the weight's moment about the clamp were the strip horizontal (beta):
    # an upright column has no lever arm to be relative to
    mb_err = abs(dth[0] + beta * float(grid.w @ X)) / beta
    resid = _ode_residual_between_nodes(grid, alpha, beta, phi) / beta
    # Chebyshev tail of the deflection; a deflection below 1e-12 rad (an upright column,
    # where cos(pi/2) = 6e-17 drives it) is measured against 1e-12, Newton's resolution
    coef = np.abs(grid.to_coef @ phi)
    tail = float(coef[-3:].max() / max(coef.max(), 1e-12))
    # Rayleigh: integral phi'^2 >= (pi/2)^2 integral phi^2, so a potential above -(pi/2)^2
    # cannot destabilise; only then is the eigenproblem worth solving
    potential = -load * sn
    if potential.min() > -(np.pi / 2) ** 2 * (1 - 1e-9):
        ev, stable = float("nan"), True
    else:
        ev = _lowest_eigenvalue(grid, potential)
        stable = ev > 0
    ok = resid < CHECK_TOL and fi_err < CHECK_TOL and mb_err < CHECK_TOL and tail < TAIL_TOL
    if not converged:
        status, msg = 1, message
    elif not ok:
        status = 2
        msg = (f"converged but failed its checks: residual {resid:.1e}, first integral "
               f"{fi_err:.1e}, moment balance {mb_err:.1e}, Chebyshev tail {tail:.1e} (raise n or max_n)")
    elif not stable:
        status = 4
        msg = (f"an equilibrium, but unstable (lowest eigenvalue {ev:.3g} < 0): the straight "
               f"column above Greenhill's load; the strip would buckle")
    else:
        status, msg = 0, "converged; checks passed"
    return CantileverSolution(
        success=status == 0, status=status, message=msg, L_over_l=lam, clamp_angle=alpha,
        beta=beta, s=grid.s * lam, x=X * lam, y=Y * lam, theta=th, kappa=dth / lam,
        tip_drop=float(-Y[-1] * lam), tip_x=float(X[-1] * lam), end_angle=float(th[-1]),
        chord_angle=float(math.atan2(-Y[-1], X[-1])), clamp_moment=float(-dth[0] / lam),
        stable=bool(stable), stability_eigenvalue=ev, residual=resid,
        first_integral_error=fi_err, moment_balance_error=mb_err, resolution=tail,
        n_nodes=grid.n + 1, iterations=iterations, _phi=phi.copy())


# --- the forward problem ---------------------------------------------------------------------

def _solve_fixed_n(n: int, alpha: float, beta: float, tol: float,
                   start: tuple[np.ndarray, float] | None):
    grid = cheb_grid(n)
    its = 0
    if start is None:
        b0 = min(beta, 1.0)
        out = newton(_system(grid, alpha, b0), _linear_guess(grid, alpha, b0), tol=tol,
                     max_step=1.0)
        its += out.iterations
        if not out.converged:
            return grid, out.u, False, out.message, its
        phi, b_start = out.u, b0
    else:
        phi, b_start = _resample(start[0], n), start[1]
    if b_start == beta:   # a start at this beta from another resolution: correct it
        out = newton(_system(grid, alpha, beta), phi, tol=tol, max_step=1.0)
        return grid, out.u, out.converged, out.message, its + out.iterations
    phi, ok, msg, k = _continue(grid, alpha, b_start, phi, beta, tol)
    return grid, phi, ok, msg, its + k


def solve_cantilever(L_over_l: float, *, clamp_angle: float = 0.0, n: int | None = None,
                     max_n: int = MAX_N, tol: float = DEFAULT_TOL,
                     guess: CantileverSolution | None = None) -> CantileverSolution:
    """Solve the clamped heavy strip of overhang ``L_over_l`` = L / l_eg.

    Parameters
    ----------
    L_over_l : overhang in units of l_eg (> 0).
    clamp_angle : angle of the clamp to the horizontal, radians, in (-pi/2, pi/2].
    n : Chebyshev intervals, fixed; default: chosen from L/l_eg and raised along
        ``N_LADDER`` (up to ``max_n``) until the solution passes its checks.
    tol : Newton tolerance on the relative step.
    guess : a solution at another L/l_eg with the same clamp angle to continue from
        (inverse problems and fits use this); ignored if the clamp angle differs.

    An upright clamp (``clamp_angle = pi/2``) above Greenhill's load returns the buckled
    state leaning toward +x (one of two mirror images): the natural branch of a clamp tilted
    by 1e-3 rad, continued in the clamp angle to exactly pi/2. A solve that does not
    converge or fails its checks has ``success=False`` and a message saying why.

    Examples
    --------
    >>> sol = solve_cantilever(2.0)
    >>> sol.success, round(float(np.degrees(sol.chord_angle)), 2)
    (True, 41.49)
    """
    lam = _positive("L_over_l", L_over_l)
    alpha = _clamp_angle(clamp_angle)
    beta = lam**3
    for name, v in (("n", n), ("max_n", max_n)):
        if v is not None and not (isinstance(v, (int, np.integer)) and v >= 8):
            raise ValueError(f"{name} must be an integer >= 8, got {v!r}")
    if guess is not None and abs(guess.clamp_angle - alpha) > 1e-15:
        guess = None
    start = (guess._phi, guess.beta) if guess is not None and guess.success else None
    upright = alpha == np.pi / 2 and beta > greenhill_beta()
    if alpha == np.pi / 2 and (start is None or not np.any(start[0]) or not upright):
        start = None   # a straight start stays straight; a buckled one is wrong below beta_G
    total = 0
    sizes = [int(n)] if n is not None else [m for m in N_LADDER if _auto_n(lam, max_n) <= m <= max_n]
    if not sizes:
        sizes = [max_n]
    for m in sizes:
        if upright and start is None:
            # the straight column solves the problem at any beta; above Greenhill's load
            # follow the buckled branch instead, leaning toward +x: the natural branch of a
            # clamp tilted by 1e-3 rad, then continued in the clamp angle to pi/2
            grid, phi, ok, msg, its = _solve_fixed_n(m, alpha - 1e-3, beta, tol, None)
            total += its
            if ok:
                phi, ok, msg, its = _continue(grid, alpha - 1e-3, beta, phi, alpha, tol,
                                              wrt="alpha")
                total += its
        else:
            grid, phi, ok, msg, its = _solve_fixed_n(m, alpha, beta, tol, start)
            total += its
        sol = _summarise(grid, alpha, beta, phi, ok, msg, total)
        if sol.status in (0, 4):
            return sol
        if ok:   # converged but under-resolved: the next size starts from this answer
            start = (phi, beta)
    return sol


# --- Greenhill ---------------------------------------------------------------------------------

@lru_cache(maxsize=8)
def greenhill_beta(n: int = 48) -> float:
    """Self-weight buckling load of an upright clamped column, beta_G = rho g A L^3 / B.

    The linearisation of the collocation operator about theta = pi/2 is
    J(beta) = [phi(0); D2 + beta diag(1 - s); D(1)] (from ``_system``), linear in beta, so
    beta_G is the smallest positive eigenvalue of -D2 phi = beta (1 - s) phi with the
    boundary rows eliminated. Exact: (9/4) j^2, j the first zero of J_{-1/3} (7.8373).

    >>> round(greenhill_beta(), 4)
    7.8373
    """
    grid = cheb_grid(n)
    phi0 = np.zeros(n + 1)
    _, J0 = _system(grid, np.pi / 2, 0.0)(phi0)
    _, J1 = _system(grid, np.pi / 2, 1.0)(phi0)
    rs0, rs1 = _row_scale(grid, 0.0), _row_scale(grid, 1.0)
    J0, J1 = J0 / rs0[:, None], J1 / rs1[:, None]          # unscaled: J(beta) = J0 + beta dJ
    dJ = J1 - J0
    elim = -J0[n, 1:n] / J0[n, n]
    A = -(J0[1:n, 1:n] + np.outer(J0[1:n, n], elim))
    Bm = dJ[1:n, 1:n] + np.outer(dJ[1:n, n], elim)        # diag(1 - s) on the interior
    ev = np.linalg.eigvals(np.linalg.solve(Bm, A))
    ev = ev.real[(np.abs(ev.imag) < 1e-8 * np.abs(ev.real)) & (ev.real > 0)]
    return float(ev.min())


def greenhill_length(n: int = 48) -> float:
    """Tallest upright clamped column that stands, in l_eg: beta_G^(1/3) (about 1.986)."""
    return float(np.cbrt(greenhill_beta(n)))


# --- Peirce / ASTM D1388 -------------------------------------------------------------------------

def _peirce_factor(chord_angle) -> float:
    th = _finite("chord_angle", chord_angle)
    if not 0.0 < th < np.pi / 2:
        raise ValueError(f"chord_angle must lie in (0, pi/2) radians, got {chord_angle!r}")
    return math.cos(th / 2) / (8.0 * math.tan(th))


def peirce_bending_length(L: float, chord_angle: float) -> float:
    """Peirce's bending length c = L (cos(theta/2) / (8 tan theta))^(1/3), same unit as L.

    ``chord_angle`` (radians) is the droop of the clamp-to-tip line below the horizontal.
    Peirce's formula is an empirical fit to the heavy elastica of a horizontal clamp; c is
    then l_eg, since c^3 = B / (rho g w h).

    >>> round(peirce_bending_length(0.1, np.radians(41.5)), 4)
    0.0509
    """
    return _positive("L", L) * _peirce_factor(chord_angle) ** (1.0 / 3.0)


def peirce_rigidity(areal_weight: float, L: float, chord_angle: float) -> float:
    """Flexural rigidity per width G = W c^3 = W L^3 cos(theta/2) / (8 tan theta).

    N m for the areal weight W in N/m^2 and L in m (ASTM D1388, option A).

    >>> round(peirce_rigidity(1.0, 0.1, np.radians(41.5)) * 1e6, 1)   # micro N m
    132.1
    """
    W = _positive("areal_weight", areal_weight)
    return W * _positive("L", L) ** 3 * _peirce_factor(chord_angle)
