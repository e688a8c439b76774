"""The band fits' shortcuts keep their answers: small_lm's sigma_tol stops within that
fraction of the standard errors of the full minimum, and a fit with kappa tied to l_eg
stays on the family's table whatever its start."""
import numpy as np
import pytest

from foldvision.band_model import _edge_curve
from foldvision.band_onset import SIGMA_TOL, fit_band_onset
from foldvision.fit.small_lm import small_lm
from foldvision.onset import _GRIDS

T = np.linspace(0, 4, 60)


def _decay(seed):
    y = 2.5 * np.exp(-1.3 * T) + 0.4 + np.random.default_rng(seed).normal(0, 0.01, T.size)
    f = lambda p: p[0] * np.exp(-p[1] * T) + p[2] - y
    j = lambda p: np.stack([np.exp(-p[1] * T), -p[0] * T * np.exp(-p[1] * T), np.ones_like(T)], 1)
    return f, j


def _sigma(res):
    J = res.jac
    return np.sqrt(np.diag(np.linalg.inv(J.T @ J)) * 2 * res.cost / (J.shape[0] - J.shape[1]))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("tol", [0.03, 0.1, 0.3])
def test_sigma_tol_stops_within_that_share_of_the_standard_errors(seed, tol):
    f, j = _decay(seed)
    full = small_lm(f, j, [1.0, 0.5, 0.0], ftol=1e-14, xtol=1e-14, gtol=1e-14)
    short = small_lm(f, j, [1.0, 0.5, 0.0], ftol=1e-14, xtol=1e-14, gtol=1e-14, sigma_tol=tol)
    assert full.success and short.success
    assert short.nfev <= full.nfev
    # the undamped step it declined is at most tol standard errors long (the Mahalanobis
    # length); its components, and so the distance to the minimum to first order, no longer
    d = short.x - full.x
    J = full.jac
    s2 = 2 * full.cost / (J.shape[0] - J.shape[1])
    assert float(d @ (J.T @ J) @ d) / s2 <= (1.2 * tol) ** 2
    assert np.all(np.abs(d) <= 1.2 * tol * _sigma(full))


def test_without_sigma_tol_the_solver_is_the_one_before():
    f, j = _decay(0)
    a = small_lm(f, j, [1.0, 0.5, 0.0])
    b = small_lm(f, j, [1.0, 0.5, 0.0], sigma_tol=None)
    assert np.array_equal(a.x, b.x) and a.nfev == b.nfev and a.status == b.status


def _touchdown_edge(lam, kappa, nu, h, u0, c, seed=0, noise=0.1):
    # an exact touch-down edge (the family's offset curve) read at integer columns up to
    # 1.1 rad, a flat run before it, with noise
    ue, ve, slope = _edge_curve(lam, kappa, nu, h, "touchdown")
    u = np.arange(u0 - 40.0, u0 + float(np.interp(1.1, np.arctan(slope), ue)))
    v = c + np.where(u > u0, np.interp(u - u0, ue, ve), 0.0)
    return u, v + np.random.default_rng(seed).normal(0.0, noise, u.size)


@pytest.mark.parametrize("lam_start", [1.0, 1.6, 2.3])
def test_a_tied_fit_stays_on_the_family_table_and_finds_the_contact(lam_start):
    # kappa = (lambda / l_eg)^3 = 1.2 (a touch-down's); a start at 2.3 l_eg is kappa 12,
    # past the table's last row
    l_eg, kappa, nu, h, u0, c = 150.0, 1.2, 0.0, 15.0, 300.0, 20.0
    lam = l_eg * np.cbrt(kappa)
    u, v = _touchdown_edge(lam, kappa, nu, h, u0, c)
    on = fit_band_onset(u, v, +1, half_thickness=h, u0_guess=u0 + 10.0, lam_guess=lam_start * l_eg,
                        l_eg_px=l_eg, edge_sigma=0.1, kind="touchdown", fit_tilt=False)
    assert on.kappa <= _GRIDS["touchdown"][-1] + 1e-9
    assert on.success, on.message
    assert abs(on.u0 - u0) < 3.0 * on.u0_err
    assert on.lam == pytest.approx(lam, rel=0.05)


def test_sigma_tol_moves_a_band_contact_by_a_small_share_of_its_sigma():
    l_eg, kappa, nu, h, u0, c = 150.0, 1.1, 0.0, 15.0, 300.0, 20.0
    lam = l_eg * np.cbrt(kappa)
    for seed in range(4):
        u, v = _touchdown_edge(lam, kappa, nu, h, u0, c, seed=seed)
        kw = dict(half_thickness=h, u0_guess=u0 + 10.0, lam_guess=lam, l_eg_px=l_eg, edge_sigma=0.1,
                  kind="touchdown", fit_tilt=False)
        short = fit_band_onset(u, v, +1, sigma_tol=SIGMA_TOL, **kw)
        full = fit_band_onset(u, v, +1, **kw)              # (the default: to ftol)
        assert short.success and full.success
        # u0_err also carries the half-thickness's share: the fit's own sigma is smaller,
        # and the bound is 1.2 SIGMA_TOL of it with room for the model's piecewise nodes
        assert abs(short.u0 - full.u0) <= 1.2 * SIGMA_TOL * full.u0_err


def test_the_linear_response_to_the_edge_heights_is_a_refits_shift():
    # a tilt of the edge heights (a layer slope a sigma off) moves the contact by what a
    # full refit (to ftol: fit_band_onset's default) moves it, to first order in the tilt
    l_eg, kappa, nu, h, u0, c = 150.0, 1.1, 0.0, 15.0, 300.0, 20.0
    lam = l_eg * np.cbrt(kappa)
    u, v = _touchdown_edge(lam, kappa, nu, h, u0, c, seed=1)
    kw = dict(half_thickness=h, lam_guess=lam, l_eg_px=l_eg, edge_sigma=0.1, kind="touchdown", fit_tilt=False)
    base = fit_band_onset(u, v, +1, u0_guess=u0 + 10.0, **kw)
    assert base.success and base.u0_gain_v is not None and base.u0_gain_v.shape == u.shape
    for tilt in (-4e-4, 4e-4):
        dv = -tilt * (u - u[-1])
        refit = fit_band_onset(u, v + dv, +1, u0_guess=base.u0, **kw)
        predicted = float(base.u0_gain_v @ dv)
        assert abs(predicted) > 0.3 * base.u0_err               # a shift worth resolving
        assert refit.u0 - base.u0 == pytest.approx(predicted, rel=0.1)
