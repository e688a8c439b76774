"""The touch-down fit with kappa tied to lambda by the free part's statics
(band_onset.statics_kappa, fit_band_onset's ``statics_tie``) is the fixed point of fits at
l_eg re-derived from the last one's lambda, in one fit; its start's scale
(band_onset.statics_scale) is where the statics put lambda at a given kappa."""
import numpy as np
import pytest

from foldvision.band_model import _edge_curve
from foldvision.band_onset import fit_band_onset, statics_kappa, statics_scale
from foldvision.band_tip import _touchdown_scale
from foldvision.resting_end import FreeStatics, l_eg_from_statics

L_EG, KAPPA, NU, H, U0, C = 150.0, 1.11, 0.0, 15.0, 300.0, 20.0
LAM = L_EG * np.cbrt(KAPPA)
LAM_L = 0.5 * L_EG
B = L_EG**3 * (LAM_L**-2 + LAM**-2)          # the statics return L_EG at the true LAM


def _touchdown_edge(lam, kappa, nu, h, u0, c, seed=0, noise=0.1):
    # an exact touch-down edge (the family's offset curve) at integer columns up to 1.1 rad
    ue, ve, slope = _edge_curve(lam, kappa, nu, h, "touchdown")
    u = np.arange(u0 - 40.0, u0 + float(np.interp(1.1, np.arctan(slope), ue)))
    v = c + np.where(u > u0, np.interp(u - u0, ue, ve), 0.0)
    return u, v + np.random.default_rng(seed).normal(0.0, noise, u.size)


@pytest.mark.parametrize("lam", [40.0, LAM, 400.0])
def test_the_statics_kappa_is_the_balances_l_eg_and_its_scale_inverts_it(lam):
    kappa = statics_kappa(lam, LAM_L, B)
    assert kappa == pytest.approx((lam / l_eg_from_statics(LAM_L, lam, B)) ** 3, rel=1e-12)
    assert statics_scale(kappa, LAM_L, B) == pytest.approx(lam, rel=1e-10)
    assert statics_scale(0.0, LAM_L, B) == pytest.approx(0.0, abs=1e-9)
    assert _touchdown_scale(None, FreeStatics(LAM_L, B), kappa) == pytest.approx(lam, rel=1e-10)
    assert _touchdown_scale(L_EG, None, KAPPA) == pytest.approx(LAM, rel=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_the_statics_tied_fit_is_the_fixed_point_of_the_l_eg_iterations(seed):
    u, v = _touchdown_edge(LAM, KAPPA, NU, H, U0, C, seed=seed)

    def fit(u0, lam, **tie):
        return fit_band_onset(u, v, +1, half_thickness=H, u0_guess=u0, lam_guess=lam, edge_sigma=0.1,
                              kind="touchdown", fit_tilt=False, **tie)

    tied = fit(U0 + 5.0, 1.1 * LAM, statics_tie=(LAM_L, B))
    assert tied.success
    assert tied.kappa == pytest.approx(statics_kappa(tied.lam, LAM_L, B), rel=1e-12)
    # l_eg re-derived from the last fit's lambda until it stops moving
    on = fit(U0 + 5.0, 1.1 * LAM, l_eg_px=l_eg_from_statics(LAM_L, 1.1 * LAM, B))
    for _ in range(12):
        on = fit(on.u0, on.lam, l_eg_px=l_eg_from_statics(LAM_L, on.lam, B))
    assert abs(on.u0 - tied.u0) < 0.05 * tied.u0_err
    assert on.lam == pytest.approx(tied.lam, rel=1e-3)
    assert abs(tied.u0 - U0) < 3.0 * tied.u0_err
    # l_eg's share: the linear response of a fit tied at the fixed point's l_eg
    assert np.isfinite(tied.u0_gain_l_eg) and tied.l_eg_px == pytest.approx(L_EG, rel=0.02)


def test_the_statics_tie_keeps_lambda_on_the_touchdown_table():
    u, v = _touchdown_edge(LAM, KAPPA, NU, H, U0, C)
    # a free length whose statics reach the table's top kappa (2.5) below the true lambda:
    # lambda is held there (status 3), not run past the table's last row
    b_short = (LAM**3 / LAM_L**2 + LAM) / 3.0
    on = fit_band_onset(u, v, +1, half_thickness=H, u0_guess=U0, lam_guess=0.8 * LAM, edge_sigma=0.1,
                        kind="touchdown", fit_tilt=False, statics_tie=(LAM_L, b_short))
    assert on.lam <= statics_scale(2.5, LAM_L, b_short) * (1 + 1e-9)
    assert on.kappa <= 2.5 + 1e-6
