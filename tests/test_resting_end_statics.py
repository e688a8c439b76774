"""A resting end's touch-down with gravity's share from the free part's statics
(foldvision.resting_end.l_eg_from_statics / tied_touchdown, foldvision.band_tip): held
against the theory's exact forces and shapes, an exact offset edge, and rendered bands
whose touch-down the renderer knows."""
import numpy as np
import pytest

from foldvision.band_model import _edge_curve
from foldvision.band_tip import _touchdown
from foldvision.io import to_gray_float
from foldvision.measure import measure_fold_frame
from foldvision.resting_end import FreeStatics, l_eg_from_statics
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

MPP = 0.2


@pytest.mark.parametrize("gap, end_height", [(2.6, 0.0), (2.6, 0.05), (2.75, 0.1)])
def test_the_two_contacts_carry_the_free_part_and_give_l_eg(gap, end_height):
    # each contact's local scale is lambda = (B / R)^(1/2) with R its point reaction, and the
    # two reactions carry the free part's weight: l_eg^3 = b / (lambda_L^-2 + lambda_T^-2).
    # From the solution's own internal forces at each end (units of l_eg, B / l_eg^2)
    sol = fold_for_gap(gap, end_height)
    assert sol.regime == "flat_end" and sol.dead_length > 0.05
    lam_l = 1.0 / np.sqrt(abs(sol.n_y[0]))
    lam_t = 1.0 / np.sqrt(sol.n_y_end)
    assert l_eg_from_statics(lam_l, lam_t, sol.b) == pytest.approx(1.0, abs=1e-3)
    # and it scales: the same loop drawn at l_eg = 150 px
    assert l_eg_from_statics(150 * lam_l, 150 * lam_t, 150 * sol.b) == pytest.approx(150.0, rel=1e-3)
    # the touch-down carries less than one l_eg of weight, the lift-off the rest
    assert lam_t > 1.0 > lam_l


def _exact_edge(dead_px, *, h=12.0, l_eg=160.0, u_tip=300.0, noise=0.05, seed=0):
    """The upper edge of a band resting flat over ``dead_px`` before its end at ``u_tip``
    (tip_dir -1: the loop rises towards +u from the touch-down), the touch-down family's
    offset curve with kappa = 1.10 at the given l_eg, read at integer columns with noise."""
    kappa = 1.10
    lam = l_eg * np.cbrt(kappa)
    u0 = u_tip + dead_px
    ue, ve, _ = _edge_curve(lam, kappa, 0.0, h, "touchdown")
    u = np.arange(u_tip + 4.0, u0 + 140.0)[::-1]          # from the loop down to the corner
    v = 40.0 + np.where(u > u0, np.interp(u - u0, ue, ve), 0.0)
    return u, v + np.random.default_rng(seed).normal(0.0, noise, u.size), u0, lam


@pytest.mark.parametrize("dead_px", [30.0, 12.0])
def test_touchdown_on_an_exact_edge_with_l_eg_from_statics(dead_px):
    l_eg = 160.0
    u, v, u0, lam_t = _exact_edge(dead_px, l_eg=l_eg)
    # the lift-off's scale that makes the statics give this l_eg with b = 4.6 l_eg
    b = 4.6 * l_eg
    lam_l = 1.0 / np.sqrt(b / l_eg**3 - lam_t**-2)
    got = _touchdown(u, v, -1, 12.0, 300.0, 180.0, None, FreeStatics(lam_l, b), 0.1)
    assert got is not None
    touch_u, err, _ = got
    assert abs(touch_u - u0) < 1.0
    assert abs(touch_u - u0) < 2.0 * err
    assert err < 3.0


def test_layer_slope_taken_out_of_an_exact_edge():
    # a line 2e-3 off the layer under the end tilts the whole edge; the cubic onset turns it
    # into pixels of touch-down unless the slope read past the end is taken out
    l_eg, g = 160.0, 2e-3
    u, v, u0, lam_t = _exact_edge(20.0, l_eg=l_eg, noise=0.02)
    v = v + g * (u - 300.0)
    b = 4.6 * l_eg
    st = FreeStatics(1.0 / np.sqrt(b / l_eg**3 - lam_t**-2), b)
    right = _touchdown(u, v, -1, 12.0, 300.0, 180.0, None, st, 0.1, lambda: (g, 1e-4))
    blind = _touchdown(u, v, -1, 12.0, 300.0, 180.0, None, st, 0.1, lambda: (0.0, 0.0))
    assert abs(right[0] - u0) < 1.0
    assert abs(right[0] - u0) < 2.0 * right[1]
    assert abs(blind[0] - u0) > 2.0 * abs(right[0] - u0)


def _render(t_px, gap, tilt, *, l_eg_px=150.0, psf=0.9, noise=3.0, seed=3):
    im = Imaging(size=(800, 1100), mm_per_px=MPP, thickness_px=t_px, polarity="bright", tilt_deg=tilt,
                 noise_pct=noise, psf_sigma_px=psf, background=0.55, contrast=0.4, fibres=0, dust=0)
    l_mm = l_eg_px * MPP
    img, row, _ = render_fold_frame(fold_for_gap(gap, t_px * MPP / l_mm), l_mm, im,
                                    thickness_mm=t_px * MPP, rng=np.random.default_rng(seed))
    return to_gray_float(img), row


def _touch_along(r, row):
    s = row["table_slope"]
    return ((r.touchdown_xy[0] - row["touchdown_x_px"]) + s * (r.touchdown_xy[1] - row["touchdown_y_px"])) \
        / np.hypot(1.0, s)


@pytest.mark.parametrize("t_px, gap, tilt", [(30.0, 2.65, 3.0), (16.0, 2.6, -4.5)])
def test_rendered_resting_band_touchdown_and_b(t_px, gap, tilt):
    # the vision study's misses of this kind: a 38 px band's touch-down 10 px off with 1.6 px
    # stated (lift-off family pinned at kappa 1), 13-16 px bands 2-5 px off through a tilt
    g, row = _render(t_px, gap, tilt)
    l_eg = row["l_eg_mm"] / MPP
    assert row["dead_length_mm"] / MPP > 10.0
    r = measure_fold_frame(g, want={"b", "delta"})
    assert r.ok, r.message
    assert "end face" in r.contact_method
    err = _touch_along(r, row)
    assert abs(err) < 2.0 * r.touchdown_err + 0.1          # an honest stated error ...
    assert r.touchdown_err < 2.0                            # ... and a useful one
    assert abs(r.b_px * MPP - row["b_mm"]) / row["l_eg_mm"] < 0.01
    assert r.dead_length_px == pytest.approx(row["dead_length_mm"] / MPP, abs=0.01 * l_eg)


def test_rendered_band_ending_at_an_angle_has_no_dead_length():
    # just short of delta_+ the end meets the layer at a small angle: nothing rests, and a
    # tilt fitted over the short flat had read a 4 px dead length (study case 32)
    g, row = _render(19.0, 2.43, 5.0)
    assert row["dead_length_mm"] == 0.0
    r = measure_fold_frame(g, want={"b", "delta"})
    assert r.ok, r.message
    assert abs(_touch_along(r, row)) < max(2.0 * r.touchdown_err, 1.0)
    assert abs(r.b_px * MPP - row["b_mm"]) / row["l_eg_mm"] < 0.01


def test_thin_end_whose_fitted_base_is_not_its_resting_stretch_says_so():
    # a 0.95 px sheet just past delta_+ (dead length 1.8 px; the vision study's seed 0 case
    # 167, its draw written out): the rising end reads as resting, the touch-down fit's base
    # lands 1.06 px above that stretch, and the contact 8.4 px off; stated 2.3 px before
    from foldvision.bench.vision_study import render_case
    case = {"thickness_px": 0.946356663322559, "l_eg_px": 119.99446548944867, "gap": 2.497329810573187,
            "polarity": "dark", "tilt_deg": 2.6462013057301714, "noise_pct": 1.6402042337128857,
            "psf_px": 1.4335354233655815, "fibres": 3, "dust": 2, "contrast": 0.36642415877666534,
            "seed": 1847596589}
    f = render_case(case)
    row = f["truth"]
    r = measure_fold_frame(f["gray"], want={"b", "delta"})
    assert r.ok, r.message
    err = _touch_along(r, row)
    assert abs(err) < 2.0 * r.touchdown_err
    # b's stated error carries it (b within 2 of its sigmas)
    assert abs(r.b_px * MPP - row["b_mm"]) < 2.0 * r.b_err * MPP
