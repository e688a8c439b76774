"""A resting band's touch-down without specks on its edge is the first tied fit (band_tip:
the second fit's data would be the first's): that fit already meets its stopping rule, so a
refit from its answer moves the contact by well under a sigma, and the touch-down lands on
the exact edge's contact within its stated error."""
import numpy as np

from foldvision.band_model import _edge_curve
from foldvision.band_onset import SIGMA_TOL, fit_band_onset
from foldvision.band_tip import _tied_touchdown

L_EG, H = 180.0, 10.0


def _resting_edge(seed, tip_dir=+1):
    # the touch-down member's upper edge (kappa = (lambda / l_eg)^3), rising from the
    # contact u0 towards -tip_dir up to 0.9 rad (where band_tip starts its walk down), flat
    # over the dead length to the tip at u_tip; read at integer columns with 0.1 px of
    # noise, no specks
    lam = L_EG * np.cbrt(1.1)
    kappa, nu, u0, u_tip, c = (lam / L_EG) ** 3, 0.0, 400.0, 440.0, 3.0 * H
    ue, ve, slope = _edge_curve(lam, kappa, nu, H, "touchdown")
    reach = float(np.interp(0.9, np.arctan(slope), ue))
    u = np.arange(np.ceil(u0 - reach), u_tip - 3.0)
    x = -tip_dir * (u - u0)
    v = c + np.where(x > 0, np.interp(x, ue, ve), 0.0)
    v = v + np.random.default_rng(seed).normal(0.0, 0.1, u.size)
    order = np.argsort(-tip_dir * u)[::-1]            # from the rise towards the end
    return u[order], v[order], u0, u_tip, lam


def test_refit_from_the_first_fit_moves_within_its_stopping_rule():
    for seed in range(4):
        u, v, u0, u_tip, lam = _resting_edge(seed)
        kw = dict(half_thickness=H, l_eg_px=L_EG, edge_sigma=0.1, kind="touchdown", fit_tilt=False,
                  sigma_tol=SIGMA_TOL)
        first = fit_band_onset(u, v, -1, u0_guess=u0 - 6.0, lam_guess=L_EG, **kw)   # (band_tip's start)
        again = fit_band_onset(u, v, -1, u0_guess=first.u0, lam_guess=first.lam, **kw)
        assert first.success and again.success
        # each stops within SIGMA_TOL of its errors of the minimum: apart by well under one
        assert abs(again.u0 - first.u0) < 0.5 * first.u0_err
        assert abs(first.u0 - u0) < 3.0 * first.u0_err


def test_tied_touchdown_on_a_clean_edge_lands_on_the_contact():
    for seed in range(4):
        u, v, u0, u_tip, lam = _resting_edge(seed)
        got = _tied_touchdown(u, v, +1, H, u_tip, L_EG, None, u0 - 6.0, L_EG, 0.1, 0.1)
        assert got is not None and got != "tip"
        tu, terr, tv = got
        assert abs(tu - u0) < 2.0 * terr
        assert abs(tv - 2.0 * H) < 0.5        # the resting centreline: h above the layer's top
