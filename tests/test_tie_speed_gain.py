"""A tied touch-down fit's linear response to l_eg is a refit's shift, and the statics tie
(resting_end.tied_touchdown) states l_eg's share of the contact's error from it: no refit."""
import numpy as np
import pytest

from foldvision.band_model import _edge_curve
from foldvision.band_onset import fit_band_onset
from foldvision.resting_end import (L_EG_STATICS_SIGMA, STATICS_ITERATIONS, FreeStatics, l_eg_from_statics,
                                    tied_touchdown)


def _touchdown_edge(lam, kappa, nu, h, u0, c, seed=0, noise=0.1):
    # an exact touch-down edge (the family's offset curve) read at integer columns up to
    # 1.1 rad, a flat run before it, with noise
    ue, ve, slope = _edge_curve(lam, kappa, nu, h, "touchdown")
    u = np.arange(u0 - 40.0, u0 + float(np.interp(1.1, np.arctan(slope), ue)))
    v = c + np.where(u > u0, np.interp(u - u0, ue, ve), 0.0)
    return u, v + np.random.default_rng(seed).normal(0.0, noise, u.size)


# kappa mid-cell of the touch-down table (rows 0.02 apart): the family is bilinear in kappa
# within a cell, so its response to kappa is the cell's slope and jumps at the rows; a
# refit at l_eg +- 2% moves kappa by 6% (~3 cells) and reads the secant over them
L_EG, KAPPA, NU, H, U0, C = 150.0, 1.11, 0.0, 15.0, 300.0, 20.0
LAM = L_EG * np.cbrt(KAPPA)


def _fit(u, v):
    def fit(l_eg, u0, lam):
        return fit_band_onset(u, v, +1, half_thickness=H, u0_guess=u0, lam_guess=lam, l_eg_px=l_eg,
                              edge_sigma=0.1, kind="touchdown", fit_tilt=False)
    return fit


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("kappa", [KAPPA, 0.81])
def test_the_linear_response_to_l_eg_is_a_refits_shift(seed, kappa):
    lam = L_EG * np.cbrt(kappa)
    u, v = _touchdown_edge(lam, kappa, NU, H, U0, C, seed=seed)
    fit = _fit(u, v)
    base = fit(L_EG, U0 + 5.0, lam)
    assert base.success and np.isfinite(base.u0_gain_l_eg)
    for rel in (-L_EG_STATICS_SIGMA, L_EG_STATICS_SIGMA):
        refit = fit(L_EG * (1 + rel), base.u0, base.lam)
        predicted = base.u0_gain_l_eg * L_EG * rel
        assert abs(predicted) > 0.3 * base.u0_err              # a shift worth resolving
        assert refit.u0 - base.u0 == pytest.approx(predicted, rel=0.15, abs=0.1 * base.u0_err)


def test_a_kappa_free_fit_has_no_response_to_l_eg():
    u, v = _touchdown_edge(LAM, KAPPA, NU, H, U0, C)
    free = fit_band_onset(u, v, +1, half_thickness=H, u0_guess=U0 + 5.0, lam_guess=LAM, edge_sigma=0.1,
                          kind="touchdown", fit_tilt=False)
    assert np.isnan(free.u0_gain_l_eg)


def test_the_tie_fits_only_its_statics_iterations_and_states_l_egs_share_from_the_response():
    u, v = _touchdown_edge(LAM, KAPPA, NU, H, U0, C, seed=2)
    fit = _fit(u, v)
    calls = []

    def counted(l_eg, u0, lam):
        calls.append(l_eg)
        return fit(l_eg, u0, lam)

    # a lift-off scale and free length whose statics return the true l_eg at the true
    # touch-down lambda; a first (kappa-free) estimate of that lambda 10% off
    lam_l = 0.5 * L_EG
    b = L_EG ** 3 * (lam_l ** -2 + LAM ** -2)
    assert l_eg_from_statics(lam_l, LAM, b) == pytest.approx(L_EG)
    first = fit(None, U0 + 5.0, LAM)
    first = type(first)(**{**first.__dict__, "lam": 1.1 * LAM})
    on, l_eg, sys = tied_touchdown(counted, statics=FreeStatics(lam_l, b), first=first)
    assert len(calls) == STATICS_ITERATIONS                       # no refit for l_eg's share
    assert l_eg == pytest.approx(L_EG, rel=L_EG_STATICS_SIGMA)
    refit = fit(l_eg * (1 + L_EG_STATICS_SIGMA), on.u0, on.lam)
    assert sys == pytest.approx(abs(refit.u0 - on.u0), rel=0.15, abs=0.1 * on.u0_err)
    assert abs(on.u0 - U0) < 3.0 * np.hypot(on.u0_err, sys)
