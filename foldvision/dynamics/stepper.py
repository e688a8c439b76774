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
  interleaved node by node (x, y, segment multiplier), which keeps the saddle-point matrix
  within 6 diagonals below and 7 above the main one. Cost O(N) per iteration, 2 iterations
  per step in nearly every step.
* The contact impulses are not unknowns: an active node's y-momentum row is replaced by
  y+ = 0 and its normal impulse p is that row's residual afterwards; a held node's x row
  likewise; the Coulomb law q = -mu p phi substitutes both residuals into the x row. This
  is the same system as carrying (x, y, p, q, lam) per node (the first version did, at a
  half bandwidth of 10), with 3 unknowns a node instead of 5: the solve is ~4 times cheaper.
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

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg.blas import dgbmv as _gbmv, dsbmv as _sbmv
from scipy.linalg.lapack import dgbsv as _gbsv

from .rod import bending_bands

NV = 3                # unknowns per node: x, y, lam (the segment from this node to the next)
KL, KU = 6, 7         # lower / upper bandwidth of the reduced saddle-point matrix
ROWS = 2 * KL + KU + 1   # LAPACK gbsv band storage, KL spare rows on top for the LU's fill-in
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
        self.gravity = np.column_stack([np.zeros(n), -mass])
        self._ncol = ncol = NV * n
        j, seg = np.arange(n), np.arange(n - 1)

        def at(rows, cols):
            """Flat indices into the band storage; entries outside the matrix go to the
            spare top rows (LAPACK overwrites them with the fill-in, so they are scratch)."""
            rows, cols = np.broadcast_arrays(np.asarray(rows), np.asarray(cols))
            ok = (cols >= 0) & (cols < ncol) & (rows >= 0) & (rows < ncol)
            return np.where(ok, cols * ROWS + KL + KU + rows - cols, 0)

        self._at = at
        d = np.arange(-2, 3)
        xr = NV * j                           # the x rows
        # a node's momentum row, by coordinate: its 5 bending neighbours and its 2 segments
        self._mom = {k: np.column_stack([at(NV * j[:, None] + k, NV * (j[:, None] + d) + k),
                                         at(NV * j + k, NV * j + 2)[:, None],
                                         at(NV * j + k, NV * j - 1)[:, None]])
                     for k in (0, 1)}
        self._diag = {k: at(NV * j + k, NV * j + k) for k in (0, 1)}
        # friction rewrites the x row with p's expression: the y neighbours and the segments
        self._x_ycols = np.column_stack([at(xr[:, None], NV * (j[:, None] + d) + 1),
                                         at(xr, NV * j + 2)[:, None], at(xr, NV * j - 1)[:, None]])
        # the entries that follow the segments, in the order of e.ravel() for e (n - 1, 2):
        # constraint forces -G(x)^T lam on the two nodes, the linearised length rows
        k2, s2 = np.tile([0, 1], n - 1), np.repeat(seg, 2)
        self._lam_pos = at(NV * s2 + k2, NV * s2 + 2)
        self._lam_neg = at(NV * (s2 + 1) + k2, NV * s2 + 2)
        self._len_neg = at(NV * s2 + 2, NV * s2 + k2)
        self._len_pos = at(NV * s2 + 2, NV * (s2 + 1) + k2)
        # K, and the two maps of rhs_regular, on the interleaved (x, y) vector of length 2n,
        # in BLAS's symmetric band storage (upper, 4 bands: coordinate k couples to k only)
        a = self.alpha
        self._K2 = self._sym_band2(self._Kb)
        self._rhs_now = self._sym_band2(2.0 * self._mass_band() - dt**2 * (1 - 2 * a) * self._Kb)
        self._rhs_prev = self._sym_band2(-self._mass_band() - dt**2 * a * self._Kb)
        self._p_lag0 = mass * dt**2
        self._scale = float(np.max(mass)) * dt**2
        self._rows_cache = (None, None)
        self._template = {c: self._constant_part(c) for c in (1.0, 2.0)}
        # A = c (M + a dt^2 K) row by row (n, 5), columns j - 2 .. j + 2, for p's expression
        full = np.zeros((n, 5))
        for dd in range(-2, 3):
            band = self._Kb[abs(dd)]
            lo, hi = max(0, -dd), n - max(0, dd)
            full[lo:hi, dd + 2] = band[np.minimum(np.arange(lo, hi), np.arange(lo, hi) + dd)]
        self._Arow = {c: c * (self.alpha * dt**2 * full + np.column_stack(
            [np.zeros(n), np.zeros(n), mass, np.zeros(n), np.zeros(n)])) for c in (1.0, 2.0)}
        
    def _mass_band(self) -> np.ndarray:
        band = np.zeros((3, self.n))
        band[0] = self.m
        return band

    @staticmethod
    def _sym_band2(bands: np.ndarray) -> np.ndarray:
        """Symmetric bands (3, n) of one coordinate as BLAS upper storage (5, 2n) of both."""
        n = bands.shape[1]
        out = np.zeros((5, 2 * n))
        for d in range(3):
            for k in (0, 1):
                out[4 - 2 * d, 2 * d + k::2] = bands[d, : n - d]
        return out

    def _constant_part(self, c: float) -> np.ndarray:
        """Banded c (M + a dt^2 K) on both coordinates, the length rows' compliance, the last row."""
        n, ncol = self.n, self._ncol
        ab = np.zeros((ncol, ROWS))         # the transpose: LAPACK's column-major storage
        flat = ab.reshape(-1)
        for d in range(3):
            band = c * self.alpha * self.dt**2 * self._Kb[d, : n - d]
            if d == 0:
                band = band + c * self.m
            i = np.arange(n - d)
            for k in (0, 1):
                flat[self._at(NV * i + k, NV * (i + d) + k)] = band
                flat[self._at(NV * (i + d) + k, NV * i + k)] = band
        seg = np.arange(n - 1)
        flat[self._at(NV * seg + 2, NV * seg + 2)] = -EPS
        flat[self._at(ncol - 1, ncol - 1)] = 1.0        # no segment after the last node
        return ab

    def K_apply(self, x: np.ndarray) -> np.ndarray:
        """K x for both coordinates of x (n, 2): BLAS's symmetric banded product, per column."""
        return _sbmv(4, 1.0, self._K2, np.ascontiguousarray(x).reshape(-1)).reshape(-1, 2)

    def rhs_regular(self, x: np.ndarray, x_prev: np.ndarray, force: np.ndarray) -> np.ndarray:
        """M (2 x - x-) + dt^2 (force - K ((1 - 2a) x + a x-)), as two banded products."""
        out = _sbmv(4, 1.0, self._rhs_now, x.reshape(-1))
        out = _sbmv(4, 1.0, self._rhs_prev, x_prev.reshape(-1), beta=1.0, y=out, overwrite_y=1)
        out = out.reshape(-1, 2)
        out += self.dt**2 * force
        return out

    def rhs_first(self, x: np.ndarray, v: np.ndarray, force: np.ndarray) -> np.ndarray:
        """First step from (x, v): the ghost x- = x+ - 2 dt v makes it second order."""
        a, dt = self.alpha, self.dt
        return (2 * self.m[:, None] * (x + dt * v)
                + dt**2 * (force - self.K_apply((1 - 2 * a) * x - 2 * a * dt * v)))

    def step(self, x: np.ndarray, rhs: np.ndarray, state: ContactState, *, first: bool = False,
             guess: np.ndarray | None = None) -> StepOutcome:
        """Solve for x+ (``state`` is updated in place to the converged contact set).

        Each iteration is one banded solve of the saddle-point system linearised at the
        current iterate: the length rows are Newton-linearised, the friction law too (lagged
        after NEWTON_FRICTION_ITERS). The contact impulses are eliminated from the system
        (see the module docstring) and recovered from the momentum rows' residuals. A flat
        run of contact nodes over-determines its multipliers; the compliance EPS on the
        length rows (a stretch of EPS x impulse, orders below the tolerance) picks the
        least-squares ones and changes nothing else.

        Written for few numpy calls per iteration (each costs microseconds, as much as the
        arithmetic at these sizes): what depends only on the active set is rebuilt only when
        it changes.
        """
        n, h, mu, dt, ncol = self.n, self.h, self.mu, self.dt, self._ncol
        c = 2.0 if first else 1.0
        e_n = (x[1:] - x[:-1]) / h                 # constraint directions at x (SHAKE)
        step_ab = self._template[c].copy()         # the momentum rows, unmodified
        flat0 = step_ab.reshape(-1)
        en = e_n.reshape(-1)
        flat0[self._lam_pos] = en
        flat0[self._lam_neg] = -en
        b0 = np.zeros((n, NV))
        b0[:, :2] = rhs
        b0_flat = b0.reshape(-1)
        Xk = x.copy() if guess is None else guess.copy()
        ek = Xk[1:] - Xk[:-1]
        ek2 = ek[:, 0] ** 2 + ek[:, 1] ** 2
        p_lag = self._p_lag0
        self._switches = np.zeros(n, int)
        vdt = V_SLIP * dt
        scale = self._scale
        two_h = 2.0 * h
        dirty = True
        for it in range(1, self.max_iter + 1):
            if dirty:                              # the active set changed (or first pass)
                act = state.active.copy()
                stick = act & (state.mode == STICK)
                creep = act & (state.mode == CREEP)
                act_f, reacts_f = act.astype(float), (stick | creep).astype(float)
                cr = np.flatnonzero(creep) if mu > 0 else np.zeros(0, int)
                b_c = b0.copy()
                if stick.any():
                    b_c[stick, 0] = x[stick, 0]
                b_c[act, 1] = 0.0
                ab_c = self._contact_rows(step_ab, act, stick)
                if cr.size:
                    en_y = np.zeros((n, 2))   # p's segment coefficients: lam_j, lam_{j-1}
                    en_y[:-1, 0], en_y[1:, 1] = e_n[:, 1], -e_n[:, 1]
                    p_coef = np.column_stack([self._Arow[c][cr], en_y[cr]])
                dirty = False
            ab = ab_c.copy()                       # LAPACK factorises it in place
            flat = ab.reshape(-1)
            b = b_c
            if cr.size:
                # Coulomb law q = -mu p phi(dx), phi = dx / sqrt(dx^2 + (V_SLIP dt)^2),
                # Newton-linearised at the iterate (a clipped-linear phi has a kink at which
                # Newton cycled; this one is smooth). q is the x row's residual and p the
                # y row's, so the law rewrites the x row: residual_x + mu p phi = 0
                dx_k = Xk[cr, 0] - x[cr, 0]
                root = np.sqrt(dx_k**2 + vdt**2)
                if it <= NEWTON_FRICTION_ITERS:
                    phi, dphi, anchor = dx_k / root, vdt**2 / root**3, Xk[cr, 0]
                else:
                    # Newton on this steep law can cycle from far away; the lagged form
                    # q = -(mu p / root) dx (iteratively reweighted: a majorise-minimise
                    # step for the smoothed |dx|) converges from anywhere, linearly
                    phi, dphi, anchor = 0.0 * root, 1.0 / root, x[cr, 0]
                fx = mu * np.maximum(p_lag[cr], 0.0) * dphi
                fp = mu * phi
                # (the y columns of an x row are empty, its segment columns are not: add)
                flat[self._x_ycols[cr]] += fp[:, None] * p_coef
                flat[self._diag[0][cr]] += fx
                b = b_c.copy()
                b[cr, 0] += fx * anchor + fp * rhs[cr, 1]
            ekr = ek.reshape(-1) / h                # length rows, linearised at the iterate
            flat[self._len_pos] = ekr
            flat[self._len_neg] = -ekr
            b[:-1, 2] = (ek2 + h * h) / two_h
            # LAPACK directly: scipy's solve_banded wrapper costs as much as the solve here
            _, _, sol, info = _gbsv(KL, KU, ab.T, b.reshape(-1), overwrite_ab=1, overwrite_b=0)
            if info != 0:
                raise np.linalg.LinAlgError(f"singular saddle-point matrix (gbsv info {info})")
            # the impulses: the momentum rows' residuals (q on the x row, p on the y row);
            # step_ab's spare rows are zero, so BLAS reads it as a band of KL + KU above
            res = (_gbmv(ncol, ncol, KL, KL + KU, 1.0, step_ab.T, sol) - b0_flat).reshape(n, NV)
            sol = sol.reshape(n, NV)
            Xk = sol[:, :2].copy()
            p = res[:, 1] * act_f
            q = res[:, 0] * reacts_f
            if cr.size:
                # friction consistency: |q| against its Coulomb value at the new slip
                dxn = np.abs(Xk[cr, 0] - x[cr, 0])
                q_want = mu * np.maximum(p[cr], 0) * dxn / np.sqrt(dxn**2 + vdt**2)
                fr_err = float(np.max(np.abs(np.abs(q[cr]) - q_want))) / scale
            else:
                fr_err = 0.0
            p_lag = p
            ek = Xk[1:] - Xk[:-1]
            ek2 = ek[:, 0] ** 2 + ek[:, 1] ** 2
            # max | |e| - h |: sqrt is monotone, so it sits at the shortest or the longest
            err = max(math.sqrt(ek2.max()) - h, h - math.sqrt(ek2.min())) / h
            changed = self._update_contacts(state, Xk, p)
            dirty = changed
            self.trace = (err, fr_err, changed)
            if err < self.tol and not changed and fr_err <= FRICTION_TOL * mu:
                return StepOutcome(Xk, np.column_stack([q, p]), it, err, True)
        return StepOutcome(Xk, np.column_stack([q, p]), self.max_iter, err, False)

    def _contact_rows(self, step_ab: np.ndarray, act: np.ndarray, stick: np.ndarray) -> np.ndarray:
        """step_ab with the rows of the contact nodes replaced (the active set rarely changes
        from step to step: its entries are kept)."""
        key = (act.tobytes(), stick.tobytes())
        if self._rows_cache[0] != key:
            # an active node's y row becomes y+ = 0 (its p is then the row's residual);
            # a held node's x row becomes x+ = x (its q is then the row's residual)
            zero = np.concatenate([self._mom[1][act].ravel(), self._mom[0][stick].ravel()])
            one = np.concatenate([self._diag[1][act], self._diag[0][stick]])
            self._rows_cache = (key, (zero, one))
        zero, one = self._rows_cache[1]
        ab = step_ab.copy()
        flat = ab.reshape(-1)
        flat[zero] = 0.0
        flat[one] = 1.0
        return ab

    def _update_contacts(self, st: ContactState, X: np.ndarray, p: np.ndarray) -> bool:
        """One fixed-point update of the active set; True if it changed."""
        # a node on the edge of contact can alternate (released with p < 0, then found
        # below the table): after two switches in a step it stays in contact, which at
        # worst leaves a negligible pull rather than a penetration
        p_min, y_min = -1e-12 * self.dt**2 * self.h, -1e-12 * self.h
        if p.min() >= p_min and X[:, 1].min() >= y_min:     # the common case, in 2 calls
            return False
        release = st.active & (p < p_min)
        touch = ~st.active & (X[:, 1] < y_min)
        free = ~st.held & (self._switches < 2)
        release &= free
        touch &= free
        self._switches += release | touch
        st.active[release] = False
        st.mode[release] = FREE
        st.active[touch] = True
        st.mode[touch] = CREEP if self.mu > 0 else FREE
        return bool(release.any() or touch.any())
