"""The free unfolding: a fold just past the flip threshold, released, until the tip lands.

:func:`simulate_unfolding` builds the sheet from the theory's fold at gap ``delta``
(``delta < delta_-``: the end would need the lower layer to pull it down, so once released it
lifts), steps it (:mod:`.stepper`) and returns an :class:`UnfoldingResult` with the tip
trajectory, its speed, and the time and value of the peak. Everything is in units of l_eg
and sqrt(l_eg / g), so ``peak_speed`` is the prefactor C of v* = C sqrt(g l_eg).

Air drag (``drag``, off by default) is a normal pressure drag -c |v_n| v_n per unit length,
with c = rho_air C_d l_eg / (2 rho h) in these units. It lowers C (measured, 64 segments:
3.385 at c = 0, 3.336 at 0.013, 3.055 at 0.1, 2.277 at 0.5). The paper's 1.1 mm elastomer
(l_eg = 2.2 cm) has c ~ 0.013, a 1.5% effect; a 40 um PET shim has c ~ 0.8, where drag
dominates the motion and a simulation without it predicts nothing.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .rod import Rod, fold_for_gap, sheet_from_fold
from .stepper import CREEP, FREE, STICK, ContactState, Stepper


@dataclass(frozen=True)
class UnfoldingResult:
    """Outcome of one simulated unfolding (units l_eg, sqrt(l_eg/g)); like scipy's results.

    ``t`` are the full steps (positions), ``t_half`` the half steps (velocities). status:
    0 the tip struck the table; 1 t_max reached first; 2 a step failed to converge;
    3 the energy grew (the explicit scheme past its stability limit).
    """

    success: bool
    status: int
    message: str
    t: np.ndarray
    tip: np.ndarray              # (n_steps + 1, 2) tip position
    t_half: np.ndarray
    tip_velocity: np.ndarray     # (n_steps, 2) at the half steps
    tip_speed: np.ndarray
    energy: np.ndarray           # total energy at the half steps
    peak_speed: float            # v* / sqrt(g l_eg) = C
    peak_time: float
    impact_time: float
    impact_x: float
    max_constraint_error: float  # max | |e| - h | / h over the run
    min_height: float            # lowest node height over the run (>= 0 up to round-off)
    n_segments: int
    dt: float
    method: str
    mu: float
    delta: float
    cpu_time: float
    tip_reaction: np.ndarray = field(default=None, repr=False)  # (n_steps, 2) if hold_tip: support force on the tip
    frames: dict = field(default_factory=dict, repr=False)   # t -> node positions, if asked

    def speed_at(self, t) -> np.ndarray:
        return np.interp(t, self.t_half, self.tip_speed)


def _peak(t_half: np.ndarray, speed: np.ndarray) -> tuple[float, float]:
    """The maximum, refined by the parabola through it and its neighbours."""
    k = int(np.argmax(speed))
    if 0 < k < speed.size - 1:
        y0, y1, y2 = speed[k - 1: k + 2]
        den = y0 - 2 * y1 + y2
        if den < 0:
            off = 0.5 * (y0 - y2) / den
            dt = t_half[1] - t_half[0]
            return float(y1 - 0.25 * (y0 - y2) * off), float(t_half[k] + off * dt)
    return float(speed[k]), float(t_half[k])


#: steps whose energies are evaluated together (a few numpy calls per block, not per step)
ENERGY_BLOCK = 32


def energies_of(xs: np.ndarray, dt: float, mass: np.ndarray, h: float) -> np.ndarray:
    """|v|^2_M / 2 + U at every half step of the states xs (k + 1, n, 2): the scheme's own
    energy, with U the bending energy (rod.bending_energy) and gravity at the half step."""
    v = (xs[1:] - xs[:-1]) / dt
    xm = 0.5 * (xs[1:] + xs[:-1])
    d2 = xm[:, 2:] - 2.0 * xm[:, 1:-1] + xm[:, :-2]
    return (0.5 * np.sum(v * v, axis=2) @ mass + 0.5 * np.sum(d2 * d2, axis=(1, 2)) / h**3
            + xm[:, :, 1] @ mass)


def simulate_unfolding(*, delta: float = 1.20, n_free: int = 64, dt: float = 2e-3,
                       mu: float = 0.3, lower_length: float = 2.0, drag: float = 0.0,
                       bending: str = "implicit", t_max: float = 12.0,
                       hold_tip: bool = False, gravity: bool = True,
                       record_every: float | None = None, past_impact: float = 0.0,
                       rod: Rod | None = None) -> UnfoldingResult:
    """Release the fold at gap ``delta`` (l_eg) and step until the tip strikes the table.

    Parameters (keyword-only): ``n_free`` segments on the free part; ``dt`` time step;
    ``mu`` Coulomb friction (table and lower layer); ``lower_length`` the
    flat length behind the lift-off point; ``drag`` the air-drag coefficient (see module);
    ``bending`` 'implicit' (midpoint, the default) or 'explicit' (Stormer-Verlet) for the
    stability study; ``hold_tip`` pins the end where the fold puts it (equilibrium checks:
    then the run lasts ``t_max``); ``gravity=False`` and a given ``rod`` are for the energy
    tests; ``record_every`` keeps the whole sheet every so often, and ``past_impact`` goes
    on stepping that long after the impact (synthetic videos show the landing).
    """
    if not (np.isfinite(past_impact) and past_impact >= 0):
        raise ValueError(f"past_impact must be >= 0, got {past_impact!r}")
    for name, val in (("delta", delta), ("dt", dt), ("t_max", t_max), ("lower_length", lower_length)):
        if not (np.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be a positive finite number, got {val!r}")
    if not (np.isfinite(mu) and mu >= 0):
        raise ValueError(f"mu must be a finite friction coefficient >= 0, got {mu!r}")
    if not (np.isfinite(drag) and drag >= 0):
        raise ValueError(f"drag must be >= 0, got {drag!r}")
    c0 = time.process_time()
    if rod is None:
        rod = sheet_from_fold(fold_for_gap(delta), n_free=int(n_free), lower_length=lower_length)
    m, h, n = rod.mass, rod.h, rod.x0.shape[0]
    st = Stepper(m, h, dt, mu=mu, bending=bending)
    if not gravity:
        st.gravity = np.zeros_like(st.gravity)
    on_table = rod.x0[:, 1] <= 1e-12
    held = np.zeros(n, bool)
    if hold_tip:
        held[-1] = True
        on_table[-1] = True
    state = ContactState(active=on_table.copy(),
                         mode=np.where(on_table, CREEP if mu > 0 else FREE, FREE).astype(int),
                         held=held)
    if hold_tip:
        state.mode[-1] = STICK
    n_max = int(np.ceil(t_max / dt))
    tips, energies, reactions = [rod.x0[-1].copy()], [], []
    x_prev, x = None, rod.x0.copy()
    status, message = 1, f"t_max = {t_max} reached before the tip struck the table"
    max_err, min_y = 0.0, float(np.min(rod.x0[:, 1]))
    left_table = False
    block = [rod.x0]          # states since the last energy evaluation (see ENERGY_BLOCK)
    bad_step = None           # first step whose energy grew past the bound
    frames = {}
    next_rec = 0.0
    impact_t, impact_x = float("nan"), float("nan")
    k_impact, k_stop = None, n_max
    for k in range(n_max):
        if k >= k_stop:
            break
        if record_every is not None and k * dt >= next_rec - 1e-12:
            frames[round(k * dt, 12)] = x.copy()
            next_rec += record_every
        force = st.gravity.copy()
        if drag > 0 and x_prev is not None:
            force += _drag_force(x, (x - x_prev) / dt, h, drag)
        if x_prev is None:
            rhs = st.rhs_first(x, np.zeros_like(x), force)
            out = st.step(x, rhs, state, first=True)
        else:
            rhs = st.rhs_regular(x, x_prev, force)
            out = st.step(x, rhs, state, guess=2 * x - x_prev)
        if not out.converged:
            status, message = 2, (f"step {k + 1} (t = {(k + 1) * dt:.4f}) did not converge in "
                                  f"{out.iterations} iterations (constraint error {out.constraint_error:.1e})")
            break
        x_prev, x = x, out.x
        if hold_tip:
            reactions.append(out.impulse[-1] / dt**2)
        max_err = max(max_err, out.constraint_error)
        tips.append(x[-1].copy())
        block.append(x)
        if len(block) > ENERGY_BLOCK:
            bad_step, min_y, block = _energy_block(block, energies, min_y, dt, m, h)
            if bad_step is not None:
                break
        if hold_tip or k_impact is not None:
            continue
        if x[-1, 1] > 0.05:
            left_table = True
        if left_table and state.active[-1]:
            y_before = tips[-2][1]
            vy = (x[-1, 1] - y_before) / dt
            frac = y_before / max(-vy * dt, 1e-300)
            impact_t = (k + min(max(frac, 0.0), 1.0)) * dt
            impact_x = float(x[-1, 0])
            status, message = 0, f"the tip struck the table at t = {impact_t:.4f}, x = {impact_x:.4f}"
            k_impact = k
            k_stop = k + 1 + int(np.ceil(past_impact / dt - 1e-9))
    if bad_step is None and len(block) > 1:
        bad_step, min_y, block = _energy_block(block, energies, min_y, dt, m, h)
    if bad_step is not None:
        # the run as it stood at the first step whose energy grew: what came after is void
        e0, e = energies[0], energies[bad_step]
        status, message = 3, (f"the energy grew from {e0:.3g} to {e:.3g} by t = "
                              f"{(bad_step + 1) * dt:.4f}: the step is unstable")
        del energies[bad_step + 1:], tips[bad_step + 2:], reactions[bad_step + 1:]
        if k_impact is not None and k_impact >= bad_step:
            k_impact, impact_t, impact_x = None, float("nan"), float("nan")
        frames = {tt: xx for tt, xx in frames.items() if tt <= bad_step * dt + 1e-12}
    tip = np.array(tips)
    t = dt * np.arange(tip.shape[0])
    if record_every is not None and bad_step is None:
        frames[round(float(t[-1]), 12)] = x.copy()      # the last state, always
    vel = np.diff(tip, axis=0) / dt
    t_half = t[:-1] + 0.5 * dt
    speed = np.hypot(vel[:, 0], vel[:, 1])
    usable = speed[:k_impact] if k_impact is not None else speed   # not the landing step
    if usable.size >= 3:
        v_pk, t_pk = _peak(t_half[: usable.size], usable)
    else:
        v_pk, t_pk = float("nan"), float("nan")
    success = status == 0 or (hold_tip and status == 1)
    if hold_tip and status == 1:
        message = f"held for t = {t_max}"
    return UnfoldingResult(
        success=success, status=status, message=message, t=t, tip=tip, t_half=t_half,
        tip_velocity=vel, tip_speed=speed, energy=np.array(energies), peak_speed=v_pk,
        peak_time=t_pk, impact_time=impact_t, impact_x=impact_x, max_constraint_error=max_err,
        min_height=min_y, n_segments=n - 1, dt=dt, method=f"midpoint-SHAKE/{bending}",
        mu=float(mu), delta=float(delta), cpu_time=time.process_time() - c0,
        tip_reaction=np.array(reactions) if hold_tip else None, frames=frames)


def _energy_block(block, energies, min_y, dt, mass, h):
    """Energies of the steps in ``block`` appended to ``energies``; the first step (index
    into energies) whose energy left the bound (None if none), the lowest height so far,
    and the new block (its last state)."""
    xs = np.array(block)
    es = energies_of(xs, dt, mass, h)
    start = len(energies)
    energies.extend(es.tolist())
    e0 = energies[0]
    bad = np.flatnonzero(~np.isfinite(es) | (np.abs(es - e0) > 10.0 * (1.0 + abs(e0))))
    min_y = min(min_y, float(xs[1:, :, 1].min()))
    return (start + int(bad[0]) if bad.size else None), min_y, [block[-1]]


def _drag_force(x: np.ndarray, v: np.ndarray, h: float, c: float) -> np.ndarray:
    """-c |v_n| v_n h per node, v_n the velocity normal to the sheet there."""
    tang = np.zeros_like(x)
    tang[1:-1] = x[2:] - x[:-2]
    tang[0], tang[-1] = x[1] - x[0], x[-1] - x[-2]
    tang /= np.linalg.norm(tang, axis=1)[:, None]
    normal = np.column_stack([-tang[:, 1], tang[:, 0]])
    vn = np.sum(v * normal, axis=1)
    w = np.full(x.shape[0], h)
    w[0] = w[-1] = 0.5 * h
    return -(c * w * np.abs(vn) * vn)[:, None] * normal
