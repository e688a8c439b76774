"""The lift-off's prior on the axial force (foldvision.onset.nu_fold_mean), held against the
theory's exact folds: the force has one sign over the whole fold family, the prior sits in
the middle of its range, and so the contact of exact rises comes out without a lean.
Nothing here fits the global solution to anything: the family only says where the local
fit's prior belongs.
"""
import numpy as np
import pytest

from foldvision.onset import NU_FRICTION_MEAN, NU_SIGMA, fit_elastica_onset, nu_fold_mean
from foldvision.theory import solve_fold

L = 185.0                                   # l_eg in px, as in tests/test_onset.py
FAMILY = np.linspace(1.22, 2.47, 8)         # delta_- = 1.21 ... delta_+ = 2.48 (paper)


def _nu(sol):
    """nu = N_x lambda^2 / B of the local family, from the solution's own forces."""
    return sol.n_x / -sol.n_y[0]


def test_the_axial_force_of_a_fold_has_one_sign_and_the_prior_sits_mid_range():
    nus = np.array([_nu(solve_fold(delta=g)) for g in FAMILY])
    # the end arrives turned over (theta_1 in (pi, 3 pi / 2)): reaction and friction push
    # N_x one way only, and it vanishes at delta_- (no reaction) and delta_+ (flat arrival)
    assert np.all(nus <= 1e-4)
    assert abs(nus[0]) < 0.2 * abs(nus.min()) and abs(nus[-1]) < 0.2 * abs(nus.min())
    # the prior's centre halves the family's range: every member within one |centre| of it
    assert np.all(np.abs(nus - NU_FRICTION_MEAN) <= abs(NU_FRICTION_MEAN) + 2e-3)
    # and the prior's width still covers the whole family (no member pulled beyond 1 sigma)
    assert np.all(np.abs(nus - NU_FRICTION_MEAN) < NU_SIGMA)


def test_the_end_height_adds_its_own_share():
    # an end resting 2 h above the layer's centreline compresses the loop further
    # (foldvision.band_prior): the centre moves by -h / (b (1 - f)), and only that
    b = 4.5 * L
    assert nu_fold_mean(0.0, b) == NU_FRICTION_MEAN
    assert nu_fold_mean(5.0, b) < nu_fold_mean(1.0, b) < NU_FRICTION_MEAN
    assert nu_fold_mean(5.0, float("inf")) == NU_FRICTION_MEAN
    for h in (1.0, 5.0):
        e = 2 * h / L
        sols = [solve_fold(delta=g, end_height=e) for g in (1.5, 2.0)]
        bare = [solve_fold(delta=g) for g in (1.5, 2.0)]
        for s, s0 in zip(sols, bare):
            shift = _nu(s) - _nu(s0)
            assert shift < 0
            assert shift == pytest.approx(nu_fold_mean(h, s.b * L) - NU_FRICTION_MEAN, rel=0.5)


def _kernel_points(sol, u0):
    """Exact heights as the kernel sees a rise: every px from 2 px up to a 1.15 rad tangent
    (onset's window in liftoff.ELASTICA_THETA), each weighted as a trace point."""
    sm = sol.sample(20000)
    stop = int(np.argmax(sm["theta"] > 1.15))
    x, y = sm["x"][:stop] * L, sm["y"][:stop] * L
    u = np.arange(-30.0, x.max(), 1.0)
    v = np.interp(u, x, y, left=0.0)
    keep = v >= 2.0
    return u[keep] + u0, v[keep], np.full(int(keep.sum()), 1 / 0.15)


def test_exact_rises_come_out_without_a_lean():
    # l_eg unknown (the study's case): kappa leans on the loop's statics, nu on its prior.
    # Centred on 0 the prior pulled nu up and every contact past gap ~1.6 early (by up to
    # 0.12 px, -0.04 px on average over the family); centred mid-range the lean is gone,
    # what is left is the members' own spread about the centres
    u0_true = 7.3
    errs = {}
    for centre in ("zero", "fold"):
        e = []
        for g in FAMILY:
            sol = solve_fold(delta=g)
            u, v, w = _kernel_points(sol, u0_true)
            nu_mean = 0.0 if centre == "zero" else nu_fold_mean(0.0, sol.b * L)
            r = fit_elastica_onset(u, v, 1, u0_guess=u0_true + 4.0, lam_guess=0.5 * L,
                                   free_length=sol.b * L, weights=w, nu_mean=nu_mean)
            assert r.success, r.message
            e.append(r.u0 - u0_true)
        errs[centre] = np.array(e)
    assert abs(errs["fold"].mean()) < 0.02
    assert abs(errs["fold"].mean()) < 0.5 * abs(errs["zero"].mean())
    assert np.all(np.abs(errs["fold"]) < 0.25)
