"""The benchmark's comparison at equal accuracy, and the stepper's eliminated impulses."""
import numpy as np
import pandas as pd
import pytest

from foldvision.bench.dynamics import pareto_front, ratios, time_at_error
from foldvision.dynamics import simulate_unfolding
from foldvision.dynamics.unfold import _energy_block, energies_of
from foldvision.dynamics.rod import Rod, bending_energy, lumped_masses
from foldvision.dynamics.stepper import CREEP, ContactState, Stepper


def test_front_keeps_only_runs_nothing_beats_in_time_and_error():
    t, e = pareto_front([1.0, 2.0, 3.0, 4.0, 0.5], [0.1, 0.2, 0.01, 0.05, 0.3])
    assert t.tolist() == [0.5, 1.0, 3.0] and e.tolist() == [0.3, 0.1, 0.01]


def test_time_at_error_is_log_log_interpolation_on_the_front():
    t, e = np.array([1.0, 3.0]), np.array([0.1, 0.01])
    # half-way in log(error) is half-way in log(time)
    assert time_at_error(t, e, np.sqrt(0.1 * 0.01)) == pytest.approx(np.sqrt(3.0))
    assert time_at_error(t, e, 0.01) == pytest.approx(3.0)
    assert time_at_error(t, e, 0.5) == 1.0           # the cheapest run is already as good
    assert np.isnan(time_at_error(t, e, 1e-3))       # beyond every run: no claim


def test_ratios_compare_at_equal_error_and_skip_runs_without_a_peak():
    table = pd.DataFrame([
        {"solver": "foldvision", "n_free": 32, "dt": 1e-2, "radius": 0, "status": 0,
         "error": 0.1, "cpu_s": 1.0},
        {"solver": "foldvision", "n_free": 64, "dt": 1e-2, "radius": 0, "status": 0,
         "error": 0.01, "cpu_s": 3.0},
        {"solver": "pyelastica", "n_free": 32, "dt": 1e-5, "radius": 0.02, "status": 0,
         "error": np.sqrt(1e-3), "cpu_s": 30.0},
        {"solver": "pyelastica", "n_free": 16, "dt": 1e-5, "radius": 0.02, "status": 1,
         "error": 0.0, "cpu_s": 10.0},
    ])
    r = ratios(table)
    assert len(r) == 1                               # the run that never landed has no v*
    assert r.ratio[0] == pytest.approx(30.0 / np.sqrt(3.0))
    assert r.ratio_cheapest[0] == pytest.approx(10.0)   # the 64-segment run, 3 s


def test_sheet_resting_on_the_table_carries_its_weight_node_by_node():
    # the contact impulses are no longer unknowns of the solve but its residuals: at rest
    # on the table each node's normal impulse is its weight m g dt^2, and nothing moves
    n, h, dt = 12, 0.1, 5e-3
    x = np.column_stack([h * np.arange(n + 1), np.zeros(n + 1)])
    m = lumped_masses(n + 1, h)
    st = Stepper(m, h, dt, mu=0.3)
    state = ContactState(active=np.ones(n + 1, bool), mode=np.full(n + 1, CREEP),
                         held=np.zeros(n + 1, bool))
    out = st.step(x, st.rhs_regular(x, x, st.gravity), state, guess=x)
    assert out.converged and state.active.all()
    assert np.max(np.abs(out.x - x)) < 1e-12
    assert out.impulse[:, 1] == pytest.approx(m * dt**2, rel=1e-9)
    assert np.max(np.abs(out.impulse[:, 0])) < 1e-9 * np.max(m) * dt**2   # no pull: no friction
    r = simulate_unfolding(rod=Rod(x0=x, h=h, mass=m, n_lower=n), dt=dt, t_max=0.1, mu=0.3)
    assert r.status == 1 and np.all(np.abs(r.tip - x[-1]) < 1e-12) and r.min_height == 0.0


def test_block_energies_are_the_kinetic_bending_and_gravity_energies_step_by_step():
    rng = np.random.default_rng(7)
    n, h, dt = 9, 0.2, 1e-2
    xs = rng.normal(size=(4, n, 2))
    m = lumped_masses(n, h)
    es = energies_of(xs, dt, m, h)
    for k in range(3):
        v = (xs[k + 1] - xs[k]) / dt
        xm = 0.5 * (xs[k + 1] + xs[k])
        want = 0.5 * m @ np.sum(v * v, axis=1) + bending_energy(xm, h) + m @ xm[:, 1]
        assert es[k] == pytest.approx(want, rel=1e-12)


def test_energy_block_names_the_first_step_past_the_bound():
    n, h, dt = 5, 0.2, 1e-2
    m = lumped_masses(n, h)
    still = np.column_stack([h * np.arange(n), np.ones(n)])
    states = [still] * 4 + [still + [0.0, 100.0], still + [0.0, 1e4]]   # a jump, then worse
    energies = []
    bad, min_y, block = _energy_block(states, energies, 1.0, dt, m, h)
    assert bad == 3 and len(energies) == 5           # the step into the jumped state
    assert min_y == 1.0 and len(block) == 1 and block[0] is states[-1]
    bad, _, _ = _energy_block([still, still], [], 1.0, dt, m, h)
    assert bad is None
