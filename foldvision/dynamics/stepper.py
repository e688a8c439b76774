"""One time step of the constrained sheet with unilateral contact and Coulomb friction.

The scheme is the constrained variational (SHAKE-type) integrator of the discrete
Lagrangian with the bending energy taken at the step's midpoint::

    M (x+ - 2 x + x-) / dt^2 = f_g - K (a x+ + (1 - 2a) x + a x-) + G(x)^T lam / dt^2
                               + contact and friction impulses / dt^2,
    |x+_{i+1} - x+_i| = h for every segment,

with a = 1/4 (``implicit``) or a = 0 (``explicit``, which is Stormer-Verlet + SHAKE).
Why this one:

* a = 1/4 is the discrete Euler-Lagrange equation of L_d = dt [ |dx/dt|^2_M / 2 -
  U((x + x+) / 2) ] for the quadratic bending energy, so the step is symplectic and
  momentum-preserving; for the linear (bending + gravity) part it conserves
  E = |v+|^2_M / 2 + U((x + x+) / 2) exactly, and it is unconditionally stable, so the
  step is set by the motion, not by the bending time h^2 sqrt(rho h w / B) of the finest
  segment. Inextensibility is exact (to the Newton tolerance) at every step: no stiff
  springs at all.
* Because K is constant, the implicit part needs no Newton; the only nonlinearity is the
  segment lengths, and each Newton iteration is one *banded* linear solve: the unknowns are
  interleaved node by node (x, y, normal impulse, tangential impulse, segment multiplier),
  which keeps the saddle-point matrix within 10 diagonals of the main one. Cost O(N) per
  iteration, 2-4 iterations per step.
* Contact is Moreau-Jean-like, at the position level: a node that would go below the table
  (y < 0; thin sheets, so the lower layer's centreline *is* the table) becomes active with
  y+ = 0 and a normal impulse p >= 0; it is released when p < 0 (peeling). The impact is
  perfectly inelastic, which is what a sheet landing on a table does. The active set is
  found by iterating to a fixed point together with the Newton iterations.
* Coulomb friction on every active node, regularised below a slip speed V_SLIP:
  q = -mu p dx / sqrt(dx^2 + (V_SLIP dt)^2). Tried first: exact stick/slide modes. On a flat run
  of nodes the stick rows and the length rows fix the same coordinates (the friction
  distribution along a rigid run is indeterminate), the matrix is singular, and the modes
  of a run on the verge of sliding cycle without end. The regularised law has neither
  problem; it lets a stuck sheet creep at most at V_SLIP = 1e-4 sqrt(g l_eg). It is
  Newton-linearised inside the same iterations; lagged coefficients (iteratively
  reweighted) converged too slowly near the stick/slip edge, and a clipped-linear law made
  Newton cycle at its kink.
  A step that does not settle is reported, not hidden.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgbsv as _gbsv

from .rod import bending_bands

NV = 5                # unknowns per node: x, y, p (normal), q (tangential), lam (segment)
BW = 10               # half bandwidth of the interleaved saddle-point matrix
FREE, STICK, CREEP = 0, 1, 3     # no friction / held in place / Coulomb (regularised)
V_SLIP = 1e-4         # slip speed (sqrt(g l_eg)) below which friction is the regularised stick
FRICTION_TOL = 1e-3   # |q| within this fraction of mu m dt^2 of its Coulomb value
NEWTON_FRICTION_ITERS = 8    # then lagged friction coefficients (see Stepper.step)
EPS = 1e-14           # compliance of the length rows: a guard against redundant rows (see step)


@dataclass
class ContactState:
    """Which nodes touch the table, and how (mutable, carried from step to step)."""

    active: np.ndarray    # bool (n,)
    mode: np.ndarray      # int (n,): FREE (frictionless), STICK (held), CREEP (Coulomb)
    held: np.ndarray      # bool (n,): nodes pinned in place (bilateral, for equilibrium checks)


@dataclass(frozen=True)
class StepOutcome:
    x: np.ndarray         # x+ (n, 2)
    impulse: np.ndarray   # contact impulses (q, p) per node, (n, 2): force x dt^2
    iterations: int
    constraint_error: float   # max | |e| - h | / h after the step
    converged: bool


def _band_index(rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row in LAPACK gbsv's band storage (BW spare rows on top for the LU's fill-in)."""
    return 2 * BW + rows - cols, cols


class Stepper:
    """Steps one discrete sheet (masses, segment length) with time step dt."""

    def __init__(self, mass: np.ndarray, h: float, dt: float, *, mu: float,
                 bending: str = "implicit", max_iter: int = 300, tol: float = 1e-10):
        if bending not in ("implicit", "explicit"):
            raise ValueError(f"bending must be 'implicit' or 'explicit', got {bending!r}")
        self.m, self.h, self.dt, self.mu = mass, h, dt, float(mu)
        self.alpha = 0.25 if bending == "implicit" else 0.0
        self.n = n = mass.size
        self.max_iter, self.tol = max_iter, tol
        self._Kb = bending_bands(n, h)
        self._template = {c: self._constant_part(c) for c in (1.0, 2.0)}
        self.gravity = np.column_stack([np.zeros(n), -mass])
        j, seg = np.arange(n), np.arange(n - 1)
        self._j, self._seg = j, seg
        # the fixed sparsity of the variable entries, as band indices
        self._ix = {
            "lam_i": [_band_index(NV * seg + k, NV * seg + 4) for k in (0, 1)],
            "lam_i1": [_band_index(NV * (seg + 1) + k, NV * seg + 4) for k in (0, 1)],
            "c_y": _band_index(NV * j + 2, NV * j + 1),
            "c_p": _band_index(NV * j + 2, NV * j + 2),
            "f_x": _band_index(NV * j + 3, NV * j),
            "f_q": _band_index(NV * j + 3, NV * j + 3),
            "f_p": _band_index(NV * j + 3, NV * j + 2),
            "g_i": [_band_index(NV * seg + 4, NV * seg + k) for k in (0, 1)],
            "g_i1": [_band_index(NV * seg + 4, NV * (seg + 1) + k) for k in (0, 1)],
        }
        # the same entries as flat indices, in one array per phase: one assignment each
        ncol = NV * n

        def flat(*pairs):
            return np.concatenate([r * ncol + c for r, c in pairs])

        ix = self._ix
        self._flat_step = flat(*ix["lam_i"], *ix["lam_i1"])
        self._flat_iter = flat(ix["c_y"], ix["c_p"], ix["f_x"], ix["f_q"], ix["f_p"],
                               *ix["g_i"], *ix["g_i1"])

    def _constant_part(self, c: float) -> np.ndarray:
        """Banded (c M + c a dt^2 K) on both coordinates, the impulses' -1, the last row."""
        n = self.n
        ab = np.zeros((3 * BW + 1, NV * n))
        for d in range(3):
            band = c * self.alpha * self.dt**2 * self._Kb[d, : n - d]
            if d == 0:
                band = band + c * self.m
            i = np.arange(n - d)
            for k in (0, 1):
                ab[_band_index(NV * i + k, NV * (i + d) + k)] = band
                ab[_band_index(NV * (i + d) + k, NV * i + k)] = band
        j = np.arange(n)
        ab[_band_index(NV * j + 1, NV * j + 2)] = -1.0      # normal impulse on mom y
        ab[_band_index(NV * j, NV * j + 3)] = -1.0          # tangential impulse on mom x
        ab[_band_index(np.array([NV * n - 1]), np.array([NV * n - 1]))] = 1.0   # no segment n
        ab[_band_index(NV * j[:-1] + 4, NV * j[:-1] + 4)] = -EPS
        return ab

    def K_apply(self, x: np.ndarray) -> np.ndarray:
        kb = self._Kb
        out = kb[0][:, None] * x
        out[:-1] += kb[1, :-1, None] * x[1:]
        out[1:] += kb[1, :-1, None] * x[:-1]
        out[:-2] += kb[2, :-2, None] * x[2:]
        out[2:] += kb[2, :-2, None] * x[:-2]
        return out

    def rhs_regular(self, x: np.ndarray, x_prev: np.ndarray, force: np.ndarray) -> np.ndarray:
        a, dt = self.alpha, self.dt
        return (self.m[:, None] * (2 * x - x_prev)
                + dt**2 * (force - self.K_apply((1 - 2 * a) * x + a * x_prev)))

    def rhs_first(self, x: np.ndarray, v: np.ndarray, force: np.ndarray) -> np.ndarray:
        """First step from (x, v): the ghost x- = x+ - 2 dt v makes it second order."""
        a, dt = self.alpha, self.dt
        return (2 * self.m[:, None] * (x + dt * v)
                + dt**2 * (force - self.K_apply((1 - 2 * a) * x - 2 * a * dt * v)))

    def step(self, x: np.ndarray, rhs: np.ndarray, state: ContactState, *, first: bool = False,
             guess: np.ndarray | None = None) -> StepOutcome:
        """Solve for x+ (``state`` is updated in place to the converged contact set).

        Each iteration is one banded solve of the saddle-point system linearised at the
        current iterate: the length rows are Newton-linearised, the friction coefficients
        lagged. A flat run of contact nodes over-determines its multipliers; the compliance
        EPS on the length rows (a stretch of EPS x impulse, orders below the tolerance) picks
        the least-squares ones and changes nothing else.
        """
        n, h, mu, ix = self.n, self.h, self.mu, self._ix
        e_n = np.diff(x, axis=0) / h               # constraint directions at x (SHAKE)
        template = self._template[2.0 if first else 1.0].copy()
        # constraint forces -G(x)^T lam (lam_i, then lam_i1 entries, x then y)
        template.reshape(-1)[self._flat_step] = np.concatenate(
            [e_n[:, 0], e_n[:, 1], -e_n[:, 0], -e_n[:, 1]])
        Xk = x.copy() if guess is None else guess.copy()
        seg = self._seg
        b0 = np.zeros((n, NV))
        b0[:, :2] = rhs
        p_lag = self.m * self.dt**2
        self._switches = np.zeros(n, int)
        vdt = V_SLIP * self.dt
        for it in range(1, self.max_iter + 1):
            ab = template.copy()
            b = b0.copy()
            act = state.active
            stick = act & (state.mode == STICK)
            creep = act & (state.mode == CREEP)
            # Coulomb law q = -mu p phi(dx), phi = dx / sqrt(dx^2 + (V_SLIP dt)^2), Newton-
            # linearised at the iterate (a clipped-linear phi has a kink at which Newton
            # cycled; this one is smooth)
            dx_k = Xk[:, 0] - x[:, 0]
            root = np.sqrt(dx_k**2 + vdt**2)
            phi = dx_k / root
            dphi = vdt**2 / root**3
            if it > NEWTON_FRICTION_ITERS:
                # Newton on this steep law can cycle from far away; the lagged form
                # q = -(mu p / root) dx (iteratively reweighted: a majorise-minimise
                # step for the smoothed |dx|) converges from anywhere, linearly
                phi, dphi = np.zeros_like(phi), 1.0 / root
            pk = np.maximum(p_lag, 0.0)
            anchor = Xk[:, 0] if it <= NEWTON_FRICTION_ITERS else x[:, 0]
            b[:, 3] = np.where(stick, x[:, 0], np.where(creep, mu * pk * dphi * anchor, 0.0))
            ek = np.diff(Xk, axis=0)                   # segment lengths, Newton-linearised
            ab.reshape(-1)[self._flat_iter] = np.concatenate([
                act, ~act,                             # y+ = 0, or p = 0
                np.where(stick, 1.0, np.where(creep, mu * pk * dphi, 0.0)),   # x+ = x, q law
                np.where(stick, 0.0, 1.0),
                np.where(creep, mu * phi, 0.0),
                -ek[:, 0] / h, -ek[:, 1] / h, ek[:, 0] / h, ek[:, 1] / h])
            b[seg, 4] = (np.sum(ek * ek, axis=1) + h * h) / (2 * h)
            # LAPACK directly: scipy's solve_banded wrapper costs as much as the solve here
            _, _, sol, info = _gbsv(BW, BW, ab, b.ravel(), overwrite_ab=1, overwrite_b=1)
            if info != 0:
                raise np.linalg.LinAlgError(f"singular saddle-point matrix (gbsv info {info})")
            sol = sol.reshape(n, NV)
            Xk = sol[:, :2].copy()
            p, q = sol[:, 2], sol[:, 3]
            # friction consistency: |q| against its Coulomb value at the new slip
            dxn = np.abs(Xk[:, 0] - x[:, 0])
            q_want = mu * np.maximum(p, 0) * dxn / np.sqrt(dxn**2 + vdt**2)
            fr_err = float(np.max(np.abs(np.abs(q) - q_want)[creep], initial=0.0)) / (
                float(np.max(self.m)) * self.dt**2)
            p_lag = p.copy()
            err = float(np.max(np.abs(np.linalg.norm(np.diff(Xk, axis=0), axis=1) - h)) / h)
            changed = self._update_contacts(state, Xk, p)
            self.trace = (err, fr_err, changed)
            if err < self.tol and not changed and fr_err <= FRICTION_TOL * mu:
                return StepOutcome(Xk, np.column_stack([q, p]), it, err, True)
        return StepOutcome(Xk, np.column_stack([q, p]), self.max_iter, err, False)

    def _update_contacts(self, st: ContactState, X: np.ndarray, p: np.ndarray) -> bool:
        """One fixed-point update of the active set; True if it changed."""
        # a node on the edge of contact can alternate (released with p < 0, then found
        # below the table): after two switches in a step it stays in contact, which at
        # worst leaves a negligible pull rather than a penetration
        free = ~st.held & (self._switches < 2)
        release = free & st.active & (p < -1e-12 * self.dt**2 * self.h)
        touch = free & ~st.active & (X[:, 1] < -1e-12 * self.h)
        self._switches += release | touch
        st.active[release] = False
        st.mode[release] = FREE
        st.active[touch] = True
        st.mode[touch] = CREEP if self.mu > 0 else FREE
        return bool(release.any() or touch.any())
