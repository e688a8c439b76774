"""The unfolding simulation: energy, stability, constraints, contact, equilibrium, input.

Every run here is coarse (12 to 32 segments on the free part) so that the file takes
seconds; the converged figures are in theory/README.md with their commands.
"""
from functools import lru_cache

import numpy as np
import pytest

from foldvision.dynamics import simulate_unfolding
from foldvision.dynamics.rod import Rod, fold_for_gap, lumped_masses, sheet_from_fold
from foldvision.theory import flip, solve_fold


def arc_rod(n=16, length=3.0, curvature=1.0, height=5.0):
    """A uniformly bent free sheet well above the table (nothing touches it)."""
    h = length / n
    mid = (np.arange(n) + 0.5) * h
    theta = curvature * (mid - length / 2)
    chords = h * np.column_stack([np.cos(theta), np.sin(theta)])
    x = np.vstack([[0.0, 0.0], np.cumsum(chords, axis=0)])
    x[:, 1] += height
    return Rod(x0=x, h=h, mass=lumped_masses(n + 1, h), n_lower=0)


def explicit_limit(rod):
    """Stormer-Verlet's bound for the bending: omega_max = 4 / h^2 (B = rho h w = 1)."""
    return rod.h**2 / 2


# --- energy without contact ---------------------------------------------------------------

def test_free_sheet_conserves_energy_with_bounded_second_order_error():
    rod = arc_rod()
    devs = []
    for dt in (explicit_limit(rod), explicit_limit(rod) / 2):
        r = simulate_unfolding(rod=rod, dt=dt, t_max=6.0, gravity=False)
        assert r.status == 1                      # nothing to strike: it runs to t_max
        dev = np.abs(r.energy - r.energy[0]) / r.energy[0]
        # bounded, not drifting: the last third strays no further than the middle third
        third = dev.size // 3
        assert dev[-third:].max() < 1.5 * dev[third:2 * third].max()
        assert r.max_constraint_error < 1e-9
        devs.append(dev.max())
    assert devs[0] < 1e-3
    assert 3.0 < devs[0] / devs[1] < 5.0          # a second-order scheme


def test_falling_sheet_trades_potential_for_kinetic_energy():
    r = simulate_unfolding(rod=arc_rod(height=20.0), dt=0.01, t_max=3.0)
    assert np.max(np.abs(r.energy - r.energy[0])) / abs(r.energy[0]) < 1e-4
    # the tip falls as g t^2 / 2 plus the sheet's own flexing, which averages out
    drop = r.tip[0, 1] - r.tip[-1, 1]
    assert drop == pytest.approx(0.5 * 3.0**2, rel=0.1)


def test_explicit_scheme_blows_up_past_its_limit_and_the_implicit_one_does_not():
    rod = arc_rod()
    lim = explicit_limit(rod)
    below = simulate_unfolding(rod=rod, dt=0.8 * lim, t_max=4.0, gravity=False,
                               bending="explicit")
    assert below.status == 1
    assert np.max(np.abs(below.energy / below.energy[0] - 1)) < 5e-3
    above = simulate_unfolding(rod=rod, dt=1.3 * lim, t_max=4.0, gravity=False,
                               bending="explicit")
    assert not above.success and above.status in (2, 3)
    # the run stops at the first bad step: one energy per step taken, the last one the bad
    # one (energies are evaluated in blocks; what was stepped past it is discarded)
    assert above.energy.size == above.tip.shape[0] - 1 == above.t_half.size
    if above.status == 3:
        e0 = above.energy[0]
        assert not np.isfinite(above.energy[-1]) or abs(above.energy[-1] - e0) > 10 * (1 + abs(e0))
        assert np.all(np.abs(above.energy[:-1] - e0) <= 10 * (1 + abs(e0)))
    for factor in (1.3, 4.0):
        imp = simulate_unfolding(rod=rod, dt=factor * lim, t_max=4.0, gravity=False)
        assert imp.status == 1
        assert np.max(np.abs(imp.energy / imp.energy[0] - 1)) < 1e-2


# --- the unfolding itself ------------------------------------------------------------------

@lru_cache(maxsize=None)
def unfolding(n_free, dt):
    return simulate_unfolding(delta=1.0, n_free=n_free, dt=dt)


@pytest.fixture(scope="module")
def coarse_unfolding():
    return unfolding(16, 1e-2)


def test_unfolding_flips_over_and_strikes_the_table_beyond_the_lift_off(coarse_unfolding):
    r = coarse_unfolding
    assert r.success and r.status == 0, r.message
    assert r.impact_x > 0.8 * flip().b            # the tip lands on the far side
    assert r.tip[:, 1].max() > 1.5                # it swept over the top
    # the paper: the speed peaks shortly before the impact
    assert 0 < r.impact_time - r.peak_time < 0.2 * r.impact_time
    assert r.tip_speed[0] < 0.05 * r.peak_speed   # released from rest


def test_unfolding_keeps_length_and_stays_above_the_table(coarse_unfolding):
    r = coarse_unfolding
    assert r.max_constraint_error < 1e-9
    assert r.min_height > -1e-10


def test_contact_and_friction_only_take_energy_away(coarse_unfolding):
    e = coarse_unfolding.energy
    assert e.max() <= e[0] * (1 + 1e-6)
    assert e[-1] < e[0]


def test_peak_speed_converges_in_time_step_and_segments():
    def C(n, dt):
        return unfolding(n, dt).peak_speed
    assert abs(C(16, 1e-2) - C(16, 5e-3)) < 0.005 * C(16, 5e-3)
    # each doubling of the segments changes C less than the one before it
    assert abs(C(16, 1e-2) - C(32, 1e-2)) < 0.5 * abs(C(12, 1e-2) - C(24, 1e-2))


# --- equilibrium: the fold held at its end is the theory's ---------------------------------

@pytest.mark.parametrize("delta", [1.6, None])
def test_fold_held_at_its_end_stays_put_with_the_theorys_end_force(delta):
    delta = flip().delta if delta is None else delta
    theory = solve_fold(delta=delta)
    errors, moved = [], []
    for n in (16, 32):
        r = simulate_unfolding(delta=delta, n_free=n, dt=4e-3, t_max=2.0, hold_tip=True,
                               record_every=0.5)
        assert r.success, r.message
        # the discrete fold differs from the theory's by O(h^2), so it sways by that much
        moved.append(max(np.max(np.abs(x - r.frames[0.0])) for x in r.frames.values()))
        force = r.tip_reaction.mean(axis=0)
        errors.append(np.hypot(force[0] - theory.n_x, force[1] - theory.n_y_end))
    assert moved[1] < 0.025 and moved[1] < moved[0] / 3
    assert errors[1] < 0.015
    assert errors[1] < errors[0] / 2.5           # second order in h


def test_stable_fold_released_stays_a_fold():
    r = simulate_unfolding(delta=1.6, n_free=16, dt=1e-2, t_max=2.0)
    assert r.status == 1 and not r.success
    assert np.all(r.tip[:, 1] == 0.0)             # the end never leaves the lower layer
    assert np.max(np.abs(r.tip[:, 0] - r.tip[0, 0])) < 0.02   # O(h^2) settling only


# --- the initial shape ----------------------------------------------------------------------

def test_initial_sheet_is_the_theorys_fold_with_exact_segments():
    fold = fold_for_gap(1.2)
    rod = sheet_from_fold(fold, n_free=32)
    seg = np.linalg.norm(np.diff(rod.x0, axis=0), axis=1)
    assert np.ptp(seg) < 1e-14 and seg[0] == pytest.approx(fold.b / 32)
    assert rod.x0[-1, 1] == 0.0 and rod.x0[-1, 0] == pytest.approx(-fold.delta, abs=2e-3)
    assert np.all(rod.x0[: rod.n_lower + 1, 1] == 0.0)
    assert rod.x0[:, 1].max() == pytest.approx(fold.H, abs=2e-3)


# --- bad input ------------------------------------------------------------------------------

@pytest.mark.parametrize("kw, name", [
    ({"dt": 0.0}, "dt"), ({"dt": -1e-3}, "dt"), ({"delta": float("nan")}, "delta"),
    ({"mu": -0.1}, "mu"), ({"mu": float("inf")}, "mu"), ({"drag": -1.0}, "drag"),
    ({"t_max": 0.0}, "t_max"), ({"n_free": 2}, "n_free"),
    ({"lower_length": 0.5}, "lower_length"), ({"bending": "rk4"}, "bending"),
])
def test_bad_input_is_refused_by_name(kw, name):
    with pytest.raises(ValueError, match=name):
        simulate_unfolding(**kw)


def test_gap_with_no_fold_is_refused():
    with pytest.raises(ValueError, match="delta"):
        simulate_unfolding(delta=50.0)
