"""The spectral Newton solver against an independent solve_bvp reference.

Two discretisations (Chebyshev collocation at n = 64 against 4th-order Lobatto collocation
with mesh refinement) and two ways to locate the extrema (a derivative along the family
from the bordered Jacobian against variational equations in beta) must agree to 1e-8
relative on every threshold and on single folds. solve_bvp runs at tol = 1e-7, which
measures ~1e-9 from the converged answer (1e-6 would be ~1e-8: too close to the bar).
"""
import numpy as np
import pytest

from foldvision.theory import slip, solve_fold, thresholds
from foldvision.theory._bvp_reference import (beta_monotonicity, bvp_fold, bvp_thresholds,
                                              slip_angle)

RTOL = 1e-8
BVP_TOL = 1e-7
QUANTITIES = ("delta", "b", "H", "area", "end_angle")
NAMES = ("flip", "flat_end", "area_maximum", "gap_limit", "slip_mu_0.28", "slip_mu_0.1")


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def spectral():
    out = {name: getattr(thresholds, name)() for name in NAMES[:4]}
    out["slip_mu_0.28"], out["slip_mu_0.1"] = slip(0.28), slip(0.1)
    return out


@pytest.fixture(scope="module")
def reference():
    """From scratch: the crude guess, continuation in beta, one solve per threshold."""
    return bvp_thresholds(BVP_TOL, mus=(0.28, 0.1))


def test_reference_succeeds(reference):
    assert set(reference) == set(NAMES)
    for name, th in reference.items():
        assert th["success"], f"{name}: {th['message']}"


@pytest.mark.parametrize("quantity", QUANTITIES)
@pytest.mark.parametrize("name", NAMES)
def test_thresholds_agree(spectral, reference, name, quantity):
    ours, theirs = getattr(spectral[name], quantity), reference[name][quantity]
    assert spectral[name].success, spectral[name].message
    assert rel(theirs, ours) < RTOL, f"{name}.{quantity}: spectral {ours!r}, solve_bvp {theirs!r}"


def test_mu_flip_agrees(spectral, reference):
    """mu_flip = |cot(theta_1 / 2)| at the flip (paper: 0.39)."""
    assert rel(reference["flip"]["friction_ratio"], spectral["flip"].friction_ratio) < RTOL
    assert round(reference["flip"]["friction_ratio"], 2) == 0.39


def test_thresholds_satisfy_their_conditions(reference):
    fl, plus = reference["flip"]["solution"], reference["flat_end"]["solution"]
    assert abs(fl.n_y_end) < 1e-6 and plus.end_angle == pytest.approx(np.pi, abs=1e-9)
    for mu in (0.28, 0.1):
        assert reference[f"slip_mu_{mu:g}"]["end_angle"] == pytest.approx(slip_angle(mu), abs=1e-9)


def test_spectral_warm_start_reaches_the_same_solutions(reference):
    warm = bvp_thresholds(BVP_TOL, start="spectral", mus=(0.28, 0.1))
    for name in NAMES:
        assert warm[name]["success"], warm[name]["message"]
        for q in QUANTITIES:
            assert rel(warm[name][q], reference[name][q]) < RTOL, (name, q)


def test_extrema_are_extrema(reference):
    """The variational closing conditions pick true maxima: nearby members are lower."""
    for name, key in (("area_maximum", "area"), ("gap_limit", "delta")):
        top = reference[name]["solution"]
        for db in (-0.02, 0.02):
            near = bvp_fold(b=top.b + db, tol=BVP_TOL, guess=top)
            assert near.success, near.message
            assert getattr(near, key) < getattr(top, key), (name, db)


def test_beta_is_monotone_between_flip_and_gap_limit():
    check = beta_monotonicity()
    assert check["monotone"], check["dtheta1_dbeta"]


@pytest.mark.parametrize("kw", [dict(delta=1.4), dict(delta=2.0), dict(delta=2.4),
                                dict(delta=3.0), dict(b=4.0)])
def test_single_folds_agree(kw):
    ours, theirs = solve_fold(**kw), bvp_fold(tol=BVP_TOL, **kw)
    assert ours.success and theirs.success, (ours.message, theirs.message)
    assert theirs.regime == ours.regime
    for q in QUANTITIES:
        assert rel(getattr(theirs, q), getattr(ours, q)) < RTOL, q
    assert theirs.dead_length == pytest.approx(ours.dead_length, rel=RTOL, abs=1e-12)


def test_impossible_requests_are_reported_not_answered():
    far = bvp_fold(b=6.0, tol=BVP_TOL)      # past the family's turning point in b (5.456)
    assert not far.success and np.isnan(far.delta) and "not bracketed" in far.message
    with pytest.raises(ValueError):
        bvp_fold(delta=-1.0)
    with pytest.raises(ValueError):
        bvp_fold(delta=1.0, b=3.0)


def test_high_friction_only_flips(reference):
    out = bvp_thresholds(1e-4, mus=(0.5,))
    assert out["slip_mu_0.5"]["b"] == out["flip"]["b"]
    assert "flips" in out["slip_mu_0.5"]["message"]
