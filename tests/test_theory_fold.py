"""The soft fold against the paper, against its own equations, and at its edges."""
import math

import numpy as np
import pytest

from foldvision import theory as T
from foldvision.theory import thresholds as TH
from foldvision.theory._chebyshev import cheb_grid, interpolate

# --- the paper's printed values, to their printed digits ---------------------------------

PRINTED = [
    (lambda: T.flip().delta, 1.21), (lambda: T.flip().b, 3.57), (lambda: T.flip().H, 0.93),
    (lambda: T.flat_end().delta, 2.48), (lambda: T.flat_end().b, 4.68),
    (lambda: T.area_maximum().delta, 2.02), (lambda: T.area_maximum().area, 1.51),
    (lambda: T.mu_flip_only(), 0.39), (lambda: T.slip_gap(0.28), 1.61),
    (lambda: T.scaling_prefactor(), 2.14),
]


@pytest.mark.parametrize("compute, printed", PRINTED)
def test_paper_values_to_printed_digits(compute, printed):
    assert round(compute(), 2) == printed


def test_fold_length_range_matches_paper():
    lo, hi = T.fold_length_range()
    assert round(lo, 1) == 4.8 and round(hi, 1) == 7.2


# --- each threshold satisfies its own defining condition ---------------------------------

def test_flip_has_vanishing_end_force_and_finite_friction_limit():
    f = T.flip()
    assert f.success
    assert abs(f.solution.n_y_end) < 1e-10 and abs(f.solution.n_x) < 1e-10
    # both forces vanish, yet the friction ratio has a limit: approach it from the fold side
    near = T.solve_fold(delta=f.delta + 1e-4)
    direct = abs(near.n_x) / near.n_y_end
    assert direct == pytest.approx(f.friction_ratio, abs=2e-4)
    # division loses digits as the flip nears (force round-off ~1e-12 over n_y(1)); the
    # first-integral form cot(theta_1 / 2) does not, and agrees within that conditioning
    conditioning = 1e-12 / near.n_y_end
    assert near.friction_ratio == pytest.approx(direct, rel=100 * conditioning)


def test_flat_end_arrives_flat_with_no_horizontal_force():
    f = T.flat_end()
    assert f.end_angle == pytest.approx(math.pi, abs=1e-12)
    assert abs(f.solution.n_x) < 1e-10  # n_y(1) sin(pi) = n_x (1 - cos(pi))
    assert f.solution.n_y_end > 0


def test_area_maximum_is_a_maximum():
    star = T.area_maximum()
    for d in (star.delta - 0.02, star.delta + 0.02):
        assert T.solve_fold(delta=d).area < star.area
    assert T.flip().delta < star.delta < T.flat_end().delta


def test_gap_limit_is_the_largest_gap_and_past_flat_end():
    lim = T.gap_limit()
    assert lim.delta > T.flat_end().delta
    assert lim.solution.regime == "penetrating"
    for dth in (-0.02, 0.02):
        assert T.solve_fold(end_angle=lim.end_angle + dth).delta < lim.delta


@pytest.mark.parametrize("mu", [0.0, 0.1, 0.28, 0.38])
def test_slip_threshold_has_friction_ratio_mu(mu):
    s = T.slip(mu)
    assert s.success
    assert s.friction_ratio == pytest.approx(mu, abs=1e-10)
    if mu > 0:  # away from the flip, the ratio can be formed directly as well
        assert abs(s.solution.n_x) / s.solution.n_y_end == pytest.approx(mu, rel=1e-8)
    assert T.flip().delta < s.delta <= T.flat_end().delta + 1e-12


def test_slip_threshold_is_monotone_and_flip_above_mu_flip():
    mus = np.linspace(0.0, 0.38, 8)
    gaps = T.slip_gap(mus)
    assert np.all(np.diff(gaps) < 0)  # more friction holds the fold to smaller gaps
    above = T.slip(0.5)
    assert above.delta == T.flip().delta and "flips" in above.message


def test_mu_from_slip_gap_round_trip_and_range():
    assert T.mu_from_slip_gap(T.slip_gap(0.28)) == pytest.approx(0.28, abs=1e-9)
    with pytest.raises(ValueError, match="delta_-"):
        T.mu_from_slip_gap(1.0)


# --- every returned solution satisfies the equations ------------------------------------

@pytest.mark.parametrize("delta", [0.3, 1.0, 1.21, 1.6, 2.0, 2.4])
def test_solution_satisfies_boundary_conditions_and_first_integral(delta):
    f = T.solve_fold(delta=delta)
    assert f.success, f.message
    assert f.x[0] == 0 and f.y[0] == 0 and f.theta[0] == pytest.approx(0, abs=1e-12)
    assert f.kappa[0] == pytest.approx(0, abs=1e-9) and f.kappa[-1] == pytest.approx(0, abs=1e-9)
    assert f.y[-1] == pytest.approx(0, abs=1e-12)
    assert -f.x[-1] == pytest.approx(delta, abs=1e-11)
    assert f.first_integral_error < 1e-10 and f.residual < 1e-8
    # inextensible: the arc length of the interpolated curve is b
    smp = f.sample(4001)
    length = np.sum(np.hypot(np.diff(smp["x"]), np.diff(smp["y"])))
    assert length == pytest.approx(f.b, rel=1e-6)
    # the first integral fixes the friction ratio from the end angle
    if abs(f.n_y_end) > 1e-3:
        assert f.n_x / f.n_y_end == pytest.approx(1 / math.tan(f.end_angle / 2), rel=1e-8)


def test_lift_off_is_a_cubic_onset():
    """Zero curvature at lift-off: y = -n_y(0) s^3 / 6 + O(s^4), the shape contacts are
    measured from (a height threshold misplaces them)."""
    f = T.solve_fold(delta=1.6)
    grid = cheb_grid(f.n_nodes - 1)
    s = np.array([1e-3, 2e-3, 4e-3]) * f.b
    y = interpolate(grid, f.y, s / f.b)
    predicted = -f.n_y[0] * s**3 / 6
    assert np.allclose(y / predicted, 1.0, atol=5e-3)


def test_resolution_converged():
    """The default resolution is converged well past the 8 digits the thresholds promise
    (n = 48 already gives 5e-10 on the worst quantity, H at the gap limit)."""
    a, b = TH.all_thresholds(), TH.all_thresholds(128)
    for name in a:
        for field in ("delta", "b", "H", "area"):
            assert getattr(a[name], field) == pytest.approx(getattr(b[name], field), rel=1e-10)


# --- regimes, refusals, bad input --------------------------------------------------------

def test_past_flat_end_the_loop_stays_the_flat_end_loop():
    f = T.solve_fold(delta=3.0)
    plus = T.flat_end()
    assert f.is_fold and f.regime == "flat_end"
    assert f.dead_length == pytest.approx(3.0 - plus.delta, abs=1e-12)
    assert f.b == pytest.approx(plus.b) and f.H == pytest.approx(plus.H)


@pytest.mark.parametrize("b", [0.3, 1.0, 2.5, 3.4])
def test_below_the_flip_the_end_would_pull_and_is_not_a_fold(b):
    f = T.solve_fold(b=b)
    assert f.success and not f.is_fold
    assert f.regime == "pulling" and f.n_y_end < 0 and "pull" in f.message


def test_free_lengths_past_flat_end_are_flagged_and_beyond_the_family_refused():
    f = T.solve_fold(b=5.0)
    assert f.success and f.regime == "penetrating" and not f.is_fold
    top = TH.free_length_maximum()
    assert 5.4 < top.b < 5.5
    for b in (top.b + 0.01, 8.0, 20.0):
        r = T.solve_fold(b=b)
        assert not r.success and r.status == 3 and math.isnan(r.delta)
        assert "peaks" in r.message


@pytest.mark.parametrize("kwargs, match", [
    ({}, "exactly one"), ({"delta": 1.0, "b": 3.0}, "exactly one"),
    ({"delta": -1.0}, "positive"), ({"b": float("nan")}, "positive"),
])
def test_bad_requests_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        T.solve_fold(**kwargs)


def test_unconverged_solve_is_reported_not_returned_as_a_fold():
    from foldvision.theory.fold import DEFAULT_N, _summarise, initial_guess, solve_condition
    from foldvision.theory import _collocation as col

    grid = cheb_grid(DEFAULT_N)
    bad = initial_guess(grid, beta=1.0, theta1=0.1)
    out = solve_condition(grid, bad, col.end_angle_condition, 4.0)
    sol = _summarise(grid, out.u, False, "no convergence (forced)")
    assert not sol.success and not sol.is_fold and sol.status == 1


# --- the branch through its limit point --------------------------------------------------

def test_continuation_passes_the_gap_limit_point():
    br = T.fold_branch(b_min=3.0, past_limit=0.3)
    assert br.success, br.message
    d, th = br.table["delta"], br.table["end_angle"]
    i = int(np.argmax(d))
    assert 0 < i < len(d) - 1
    assert d[-1] < d[i] - 0.25                       # went well past the limit
    assert d[i] == pytest.approx(T.gap_limit().delta, abs=1e-3)
    assert d[i] <= T.gap_limit().delta + 1e-9
    assert np.all(np.diff(th) < 0)                   # end angle monotone along the family
    assert np.all(np.diff(br.table["arclength"]) > 0)
    for sol in br.solutions[:: max(1, len(br) // 6)]:
        ref = T.solve_fold(end_angle=sol.end_angle)
        assert sol.delta == pytest.approx(ref.delta, rel=1e-9)
        assert sol.first_integral_error < 1e-10


# --- material, scalings, counts -----------------------------------------------------------

def test_elastogravity_length_pet_and_width_cancels():
    l = T.elastogravity_length(4.76e9, 40e-6, 1390, 0.3)
    assert round(l * 100, 2) == 3.71          # paper: 40 um shim, l_eg = 3.71 cm
    B = T.bending_stiffness(4.76e9, 40e-6, 0.06, 0.3)
    assert (B / (1390 * 9.81 * 0.06 * 40e-6)) ** (1 / 3) == pytest.approx(l, rel=1e-12)
    assert T.elastogravity_length(4.76e9, 80e-6, 1390, 0.3) == pytest.approx(l * 2 ** (2 / 3))


@pytest.mark.parametrize("args, match", [
    ((4.76e9, -40e-6, 1390, 0.3), "thickness"), ((4.76e9, 40e-6, 1390, 0.6), "poisson"),
    ((4.76e9, 40e-6, 1390, -1.0), "poisson"), ((0.0, 40e-6, 1390, 0.3), "youngs"),
    ((4.76e9, 40e-6, "heavy", 0.3), "density"),
])
def test_material_rejects_non_physical_input(args, match):
    with pytest.raises(ValueError, match=match):
        T.elastogravity_length(*args)


def test_speed_scaling_from_computed_flip():
    assert T.scaling_prefactor() == pytest.approx(math.sqrt(1 + T.flip().b), rel=1e-14)
    v1, v4 = T.unfolding_speed(0.01), T.unfolding_speed(0.04)
    assert v4 / v1 == pytest.approx(2.0)
    assert T.unfolding_speed(0.022, prefactor=2.92) == pytest.approx(2.92 * math.sqrt(9.81 * 0.022))


def test_strip_fold_counts_bracket_the_paper_observations():
    l_thick = T.elastogravity_length(4.76e9, 125e-6, 1390, 0.3)
    l_thin = T.elastogravity_length(4.76e9, 25e-6, 1390, 0.3)
    assert T.strip_fold_bounds(0.60 / l_thick).admits(1)   # thickest: 1 fold
    assert T.strip_fold_bounds(0.60 / l_thin).admits(3)    # thinnest: 3 folds
    b = T.strip_fold_bounds(20.0)
    assert b.lower == pytest.approx(20.0 / T.fold_length_range()[1])


def test_disc_fold_counts_bracket_the_paper_observations():
    assert T.disc_fold_bounds(7.5 / 1.99).admits(1)          # membrane: a stable half-fold
    crepe = T.disc_fold_bounds(13 / 0.86)                   # crepe: several folds
    assert crepe.n_max >= 2 and crepe.n_min >= 2
    assert T.disc_fold_bounds(0.5).n_max == 0
    counts = [T.disc_fold_bounds(r).n_max for r in (5, 10, 20, 40, 80)]
    assert counts == sorted(counts) and counts[-1] - counts[0] == 4  # doubling R: one more


# --- the committed tables are what the code computes -------------------------------------

def test_committed_tables_match_the_code():
    import csv
    import io
    import json
    from pathlib import Path

    from foldvision.theory.tables import render_branch_csv, render_thresholds_json

    root = Path(__file__).resolve().parents[1] / "theory"
    committed = json.loads((root / "thresholds.json").read_text())["values"]
    fresh = json.loads(render_thresholds_json())["values"]
    assert committed.keys() == fresh.keys()
    for k in committed:
        assert committed[k] == pytest.approx(fresh[k], rel=1e-9, abs=1e-11), k
    old = list(csv.DictReader(io.StringIO((root / "fold_branch.csv").read_text())))
    new = list(csv.DictReader(io.StringIO(render_branch_csv())))
    assert len(old) == len(new)
    for a, b in zip(old, new):
        assert a["label"] == b["label"] and a["regime"] == b["regime"]
        for k in ("end_angle_deg", "b", "delta", "H", "area", "n_x", "n_y_end"):
            assert float(a[k]) == pytest.approx(float(b[k]), rel=1e-9, abs=1e-10), (k, a)


# --- finite thickness: the end rests on the lower layer's top surface --------------------

@pytest.mark.parametrize("e", [0.005, 0.03])
def test_raised_end_obeys_its_first_integral(e):
    """With the end at height e (in l_eg), the first integral at s = 1 reads
    n_y(1) sin(theta_1) - n_x (1 - cos(theta_1)) = e (forces in B / l_eg^2)."""
    f = T.solve_fold(delta=1.7, end_height=e)
    assert f.success and f.is_fold
    assert f.y[-1] == pytest.approx(e, abs=1e-12) and -f.x[-1] == pytest.approx(1.7, abs=1e-11)
    lhs = f.n_y_end * math.sin(f.end_angle) - f.n_x * (1 - math.cos(f.end_angle))
    assert lhs == pytest.approx(e, rel=1e-7)
    assert f.friction_ratio == pytest.approx(abs(f.n_x) / f.n_y_end)


def test_raised_end_tends_to_the_thin_fold():
    thin, thick = T.solve_fold(delta=1.7), T.solve_fold(delta=1.7, end_height=1e-7)
    assert thick.b == pytest.approx(thin.b, abs=1e-6) and thick.H == pytest.approx(thin.H, abs=1e-6)
    with pytest.raises(ValueError, match="end_height"):
        T.solve_fold(delta=1.7, end_height=-0.1)


def test_slip_with_a_raised_end():
    thin = T.slip(0.28)
    thick = T.slip(0.28, end_height=0.01)
    assert thick.success and thick.friction_ratio == pytest.approx(0.28, abs=1e-9)
    assert thick.solution.y[-1] == pytest.approx(0.01, abs=1e-12)
    # thickness adds a push that needs friction: the end slips earlier (at a larger gap)
    assert thick.delta > thin.delta
    assert T.slip(0.28, end_height=1e-7).delta == pytest.approx(thin.delta, abs=1e-5)
