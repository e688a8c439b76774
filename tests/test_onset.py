"""The local heavy elastica near a free contact (foldvision.onset), held against the theory.

The fold solutions of foldvision.theory are exact (Chebyshev collocation, residual ~1e-10);
near the lift-off they must *be* members of the local family, with the parameters their
own forces give. Nothing here fits the global solution to anything.
"""
import numpy as np
import pytest

from foldvision.contacts import fit_onset
from foldvision.onset import (END_REACTION_FRACTION, NU_SIGMA, fit_elastica_onset,
                              kappa_from_statics, level_shifts, onset_height)
from foldvision.theory import solve_fold

L = 185.0          # l_eg in px, as in the bench's scenes
GAPS = (1.25, 1.6, 2.0, 2.4)   # delta_- = 1.21 ... delta_+ = 2.48 (paper)


def _rise(sol, theta_max=1.15, n=20000):
    """The exact shape from the lift-off up to theta_max, in px (x along, y up)."""
    sm = sol.sample(n)
    stop = int(np.argmax(sm["theta"] > theta_max))
    return sm["x"][:stop] * L, sm["y"][:stop] * L


def _local_params(sol):
    """(lambda px, kappa, nu) of the local family, from the solution's own forces."""
    p = -sol.n_y[0]                     # -N_0 / B, per l_eg^2
    lam = 1.0 / np.sqrt(p)
    return lam * L, lam**3, sol.n_x * lam**2


@pytest.mark.parametrize("gap", GAPS)
def test_fold_shapes_are_the_local_family_near_the_lift_off(gap):
    sol = solve_fold(delta=gap)
    x, y = _rise(sol)
    lam, kappa, nu = _local_params(sol)
    model = onset_height(x, lam, kappa, nu)
    # the same curve up to a 66 degree tangent, 120-140 px from the contact, to the table's
    # interpolation error (bilinear in kappa and nu between grid nodes: <= 1e-5 lambda,
    # 1e-3 px); a truncated series in x is off by pixels here (test below)
    assert np.max(np.abs(model - y)) < 1.5e-3


def test_gravity_fixes_the_quartic_coefficient():
    # v = a3 x^3 + a4 x^4 + ...: a4 = -1 / (24 l_eg^3) whatever the gap (the brief's a4),
    # read off the exact shape by a polynomial fit very close to the contact
    for gap in (1.3, 2.2):
        sol = solve_fold(delta=gap)
        sm = sol.sample(40000)
        stop = int(np.argmax(sm["x"] > 0.1))            # the rise only, not the way back
        x, y = sm["x"][1:stop], sm["y"][1:stop]
        # y / x^3 = a3 + a4 x + a5 x^2 + ...: no x^0..x^2 terms (tangent, zero curvature)
        c = np.polyfit(x, y / x**3, 4)[::-1]             # c[k]: coefficient of x^(k+3)
        assert c[0] == pytest.approx(-sol.n_y[0] / 6.0, rel=1e-6)   # a3 = -N_0 / 6B
        assert c[1] == pytest.approx(-1.0 / 24.0, rel=1e-3)          # a4 = -w g / 24B
        assert c[2] == pytest.approx(sol.n_x * -sol.n_y[0] / 120.0, abs=2e-3)  # a5 = -N_x N_0 / 120B^2


def test_axial_force_and_end_reaction_stay_inside_the_priors():
    # the priors of the fit must hold over the theory's family: |nu| within NU_SIGMA and the
    # end's share of the loop's weight within the statics prior's 1.5 sigma band
    f0, sf = END_REACTION_FRACTION
    for gap in np.linspace(1.22, 2.47, 6):
        sol = solve_fold(delta=gap)
        lam, kappa, nu = _local_params(sol)
        assert abs(nu) < NU_SIGMA
        f = sol.n_y_end / sol.b                 # n_y' = 1 per l_eg: the loop weighs b
        assert f0 - 1.5 * sf < f < f0 + 1.5 * sf
        mean, sd = kappa_from_statics(lam, sol.b * L)
        assert abs(kappa - mean) < 1.5 * sd


def _columns(sol, vmin=1.5):
    x, y = _rise(sol)
    u = np.arange(-30.0, x.max(), 1.0)
    v = np.interp(u, x, y, left=0.0)
    keep = v >= vmin
    return u[keep], v[keep]


@pytest.mark.parametrize("gap", (1.25, 2.4))
def test_fit_finds_the_contact_of_exact_shapes(gap):
    sol = solve_fold(delta=gap)
    u, v = _columns(sol)
    u0_true = 7.3                        # the contact placed off the grid
    lam, kappa, _ = _local_params(sol)
    # l_eg given: gravity's term is known and the contact is exact; l_eg unknown: kappa
    # leans on the statics prior (an end reaction of 12 +- 10% of the loop's weight, where
    # the family spans 0-20%), which may pull the contact by a few tenths of a pixel
    for l_eg, tol in ((L, 0.05), (None, 0.3)):
        r = fit_elastica_onset(u + u0_true, v, 1, u0_guess=u0_true + 4.0, lam_guess=0.5 * L,
                               l_eg_px=l_eg, free_length=sol.b * L, weights=np.full(u.size, 1e3))
        assert r.success, r.message
        assert r.u0 == pytest.approx(u0_true, abs=tol)
        assert r.lam == pytest.approx(lam, rel=0.02)
    # mirrored: the sheet rising towards -u
    r = fit_elastica_onset(-(u + u0_true), v, -1, u0_guess=-u0_true, lam_guess=0.5 * L,
                           l_eg_px=L, weights=np.full(u.size, 1e3))
    assert r.success and r.u0 == pytest.approx(-u0_true, abs=0.05)


def test_the_x5_series_is_pixels_off_where_the_local_elastica_is_not():
    # why onset.py integrates the family: the flat-base quintic in the along-table
    # coordinate, on the same exact heights, misplaces the contact by pixels
    sol = solve_fold(delta=1.6)
    x, y = _rise(sol, theta_max=0.9)
    u = np.arange(-30.0, x.max(), 1.0)
    v = np.interp(u, x, y, left=0.0)
    quintic = fit_onset(u, v, 1)
    assert abs(quintic.u0) > 1.0
    exact = np.full(u.size, 1e3)         # weights: heights good to 1e-3 px
    r = fit_elastica_onset(u, v, 1, u0_guess=3.0, lam_guess=0.5 * L, l_eg_px=L, weights=exact)
    assert abs(r.u0) < 0.05


def test_claimed_uncertainty_matches_the_scatter_under_noise():
    sol = solve_fold(delta=2.0)
    u, v = _columns(sol, vmin=3.0)
    rng = np.random.default_rng(3)
    w = np.full(u.size, 1 / 0.15)
    fits = [fit_elastica_onset(u, v + 0.15 * rng.standard_normal(v.size), 1, u0_guess=2.0,
                               lam_guess=0.5 * L, free_length=sol.b * L, weights=w) for _ in range(24)]
    u0 = np.array([f.u0 for f in fits])
    claimed = np.median([f.u0_err for f in fits])
    assert abs(u0.mean()) < 3 * u0.std() / np.sqrt(u0.size) + 0.1     # unbiased
    assert 0.5 < claimed / u0.std() < 2.0                               # honest error bar
    assert all(f.offset_gain > 0 for f in fits)


def test_a_level_error_moves_the_contact_linearly_as_the_gain_says():
    # the lift-off's level error is propagated through offset_gain below
    # liftoff.REFIT_LEVEL_SIGMA_PX and by refits above it: on exact rises (heights read
    # from 1.5 and from 4 px up) the refitted shift is the gain's to 1% at 0.1 px of level,
    # 3% out to 1 px and 15% out to 3 px (a shape parameter then at its bound), symmetric,
    # the contact moving back as the level drops
    sol = solve_fold(delta=1.55)
    for vmin in (1.5, 4.0):
        u, v = _columns(sol, vmin=vmin)
        w = np.full(u.size, 1 / 0.15)
        opts = dict(u0_guess=3.0, lam_guess=0.5 * L, free_length=sol.b * L, weights=w)
        on = fit_elastica_onset(u, v, 1, **opts)
        assert on.success
        for sigma, tol in ((0.1, 0.01), (1.0, 0.03), (3.0, 0.15)):
            lo, hi = level_shifts(u, v, 1, on, sigma, **opts)
            assert lo < 0 < hi
            assert abs(hi) == pytest.approx(on.offset_gain * sigma, rel=tol)
            assert abs(lo) == pytest.approx(on.offset_gain * sigma, rel=tol)
        # a refit from the fit itself at the same level stays where it is
        again = fit_elastica_onset(u, v, 1, start=on, **opts)
        assert again.u0 == pytest.approx(on.u0, abs=1e-6)
    assert np.all(np.isnan(level_shifts(u, v, 1, on, float("inf"), **opts)))


def test_too_few_points_is_a_status():
    r = fit_elastica_onset(np.arange(4.0), np.zeros(4), 1, u0_guess=0.0, lam_guess=50.0)
    assert not r.success and r.status == 2 and np.isnan(r.u0)
    assert "too few" in r.message


def test_the_jacobians_columns_are_the_models_derivatives():
    # the fit's columns come from the tables' node displacements in one pass; they must be
    # the derivatives of onset_height itself (central differences, between grid nodes)
    from foldvision.onset import _height_slope_partials

    x = np.linspace(-5.0, 130.0, 400)                    # up to theta ~ 1.1, the fit window
    lam, kappa, nu = 97.0, 0.1537, -0.0213               # off the (kappa, nu) grid's nodes
    v, slope, dk, dn = _height_slope_partials(x, lam, kappa, nu)
    assert np.allclose(v, onset_height(x, lam, kappa, nu), rtol=0, atol=1e-9)   # the same model
    h = 1e-5
    fd_x = (onset_height(x + h, lam, kappa, nu) - onset_height(x - h, lam, kappa, nu)) / (2 * h)
    fd_k = (onset_height(x, lam, kappa + h, nu) - onset_height(x, lam, kappa - h, nu)) / (2 * h)
    fd_n = (onset_height(x, lam, kappa, nu + h) - onset_height(x, lam, kappa, nu - h)) / (2 * h)
    assert np.allclose(slope, fd_x, atol=1e-6)
    # the columns move the nodes rigidly (dY - slope dX), not the Hermite basis with them:
    # the derivatives to 0.1%, which steers the solver, not where it ends
    assert np.allclose(dk, fd_k, atol=1e-3 * np.abs(fd_k).max())
    assert np.allclose(dn, fd_n, atol=1e-3 * np.abs(fd_n).max())
    assert np.all(v[x <= 0] == 0) and np.all(dk[x <= 0] == 0)   # flat before the contact
