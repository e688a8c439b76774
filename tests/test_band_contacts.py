"""Thick bands (9-40 px on l_eg = 185 px): both contacts from the band's upper edge
(foldvision.band_onset, foldvision.band_tip), against the renderer's exact truth."""
import numpy as np
import pytest

from foldvision.band_model import _edge_curve
from foldvision.band_onset import band_liftoff, fit_band_onset
from foldvision.band_tip import band_tip
from foldvision.io import to_gray_float
from foldvision.measure import measure_fold_frame
from foldvision.segment import find_table
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging
from foldvision.bench.vision import rms_to_truth

MPP, L_EG = 0.2, 37.1          # l_eg = 185.5 px, the bench's scale
L_PX = L_EG / MPP


def _render(t_px, polarity, tilt, gap, *, fibres=0, psf=1.0, noise=3.0, seed=7):
    im = Imaging(size=(640, 1000), mm_per_px=MPP, thickness_px=t_px, polarity=polarity, tilt_deg=tilt,
                 noise_pct=noise, psf_sigma_px=psf, background=0.55 if polarity == "bright" else 0.78,
                 contrast=0.4, fibres=fibres, dust=2)
    img, row, cl = render_fold_frame(fold_for_gap(gap, t_px * MPP / L_EG), L_EG, im,
                                     thickness_mm=t_px * MPP, rng=seed)
    return to_gray_float(img), row, np.stack([cl["x_px"], cl["y_px"]], 1)


@pytest.mark.parametrize("t_px, polarity, tilt, gap, fibres", [
    (12.0, "bright", 2.0, 1.5, 0),
    (20.0, "dark", -3.0, 1.5, 3),      # fibres lying on the band
    (30.0, "bright", -3.0, 2.0, 0),
    (40.0, "bright", 1.0, 1.7, 0),     # the bench's range frame, once no_liftoff
    (40.0, "dark", 2.0, 2.0, 0),
    (40.0, "bright", -3.0, 2.0, 0),    # the trace starts past 90 deg: walk up from the layer
])
def test_thick_band_contacts_b_and_delta_within_the_issue_figures(t_px, polarity, tilt, gap, fibres):
    g, row, truth = _render(t_px, polarity, tilt, gap, fibres=fibres)
    r = measure_fold_frame(g, want={"b", "delta", "area"})
    assert r.ok, r.message
    assert "band's upper edge" in r.contact_method and "end face" in r.contact_method
    # the issue's figures: b and delta within 1% of l_eg, centreline within 0.5 px (thick)
    assert abs(r.b_px * MPP - row["b_mm"]) / L_EG < 0.01
    assert abs(r.delta_px * MPP - row["delta_mm"]) / L_EG < 0.01
    assert abs(r.area_px2 * MPP**2 - row["area_mm2"]) / row["area_mm2"] < 0.01
    assert rms_to_truth(truth, r.centerline) < 0.5
    # each contact within three of its own sigmas (plus the truth's 0.1 px rendering) and
    # the sigmas below a pixel: an honest, useful uncertainty
    lift = np.hypot(r.liftoff_xy[0] - row["liftoff_x_px"], r.liftoff_xy[1] - row["liftoff_y_px"])
    tip = np.hypot(r.tip_xy[0] - row["tip_x_px"], r.tip_xy[1] - row["tip_y_px"])
    assert lift < 3 * r.liftoff_err + 0.1 and r.liftoff_err < 1.0
    assert tip < 3 * r.delta_err + 0.1 and r.delta_err < 1.0
    # the centreline runs from contact to contact
    assert np.hypot(*(r.centerline[0] - r.liftoff_xy)) < 0.5
    assert np.hypot(*(r.centerline[-1] - np.array(r.tip_xy))) < 1.5


def test_mirrored_frame_gives_the_same_fold():
    g, row, _ = _render(30.0, "dark", 2.0, 1.7)
    a = measure_fold_frame(g, want={"b", "delta"})
    b = measure_fold_frame(np.ascontiguousarray(g[:, ::-1]), want={"b", "delta"})
    assert a.ok and b.ok, (a.message, b.message)
    assert b.extras["direction"] == -a.extras["direction"]
    assert abs(a.b_px - b.b_px) < 0.004 * L_PX
    assert abs(a.delta_px - b.delta_px) < 0.004 * L_PX


def test_band_liftoff_alone_recovers_the_contact_and_the_layer_line(loop_path):
    g, row, _ = _render(40.0, "bright", 1.0, 1.7)
    table = find_table(g)[0]
    xy, direction, H = loop_path(g, table)
    on, lift_table = band_liftoff(g, table, xy, direction, H)
    assert on.success, on.message
    true_lift = np.array([row["liftoff_x_px"], row["liftoff_y_px"]])
    assert abs(on.u0 - lift_table.along(true_lift)) < 3 * on.u0_err + 0.1
    # the moved line passes through the layer's centreline at the contact
    assert abs(lift_table.height(true_lift)) < 0.25
    # the half-thickness read from the free band, not assumed
    assert on.half_thickness == pytest.approx(20.0, abs=0.3)
    # the local elastica's scale: lambda ~ l_eg / 1.9 for a fold (only roughly: a local fit)
    assert 0.35 * L_PX < on.lam < 0.75 * L_PX


def test_band_tip_alone_finds_the_end_face_square_to_the_sheet(loop_path):
    g, row, _ = _render(20.0, "bright", -2.0, 1.6)
    table = find_table(g)[0]
    xy, direction, _ = loop_path(g, table)
    bt = band_tip(g, table, xy, -direction)
    assert bt.success, bt.message
    assert abs(bt.u_tip - table.along(np.array([row["tip_x_px"], row["tip_y_px"]]))) < 3 * bt.u_err + 0.1
    assert bt.face_skew_deg < 5.0                    # the renderer cuts ends square
    assert bt.end_angle_deg == pytest.approx(row["end_angle_deg"], abs=2.0)
    # the centreline it adds descends towards the end, inside the band
    assert np.all(np.diff(bt.centre_v) < 0.3)


def test_offset_curve_fit_recovers_exact_parameters():
    # an exact upper edge drawn from the family (the centreline offset by h along its
    # normal, with the contact at u0 = 300 and the layer's top at c = 20): the fit must
    # land on it, and a flat run alone must not be able to place a contact
    lam, kappa, nu, h, u0, c = 95.0, 0.14, 0.01, 20.0, 300.0, 20.0
    ue, ve, slope = _edge_curve(lam, kappa, nu, h)
    keep = np.arctan(slope) < 1.1
    u = np.concatenate([u0 - np.arange(120.0, 0.0, -1.0), u0 + ue[keep][::2]])
    v = np.concatenate([np.full(120, c), c + ve[keep][::2]])
    on = fit_band_onset(u, v, +1, half_thickness=h, u0_guess=u0 + 6.0, lam_guess=80.0, l_eg_px=lam / np.cbrt(kappa),
                        edge_sigma=0.05)
    assert on.success, on.message
    assert on.u0 == pytest.approx(u0, abs=0.02)
    assert on.lam == pytest.approx(lam, rel=2e-3) and on.edge_level == pytest.approx(c, abs=0.01)
    flat = fit_band_onset(u[:120], v[:120], +1, half_thickness=h, u0_guess=u0, lam_guess=80.0, l_eg_px=185.0)
    assert not flat.success


def test_thin_sheets_are_refused_with_a_reason(loop_path):
    g, row, _ = _render(2.2, "dark", 1.0, 1.7, psf=0.8)
    table = find_table(g)[0]
    xy, direction, H = loop_path(g, table)
    on, same = band_liftoff(g, table, xy, direction, H)
    assert not on.success and on.status == 2 and "too thin" in on.message
    assert same is table
    bt = band_tip(g, table, xy, -direction)
    assert not bt.success and "too thin" in bt.message


def test_a_trace_starting_past_the_bulge_is_bridged_along_the_upper_edge():
    # 40 px at a wide gap: the trace starts at the bulge (theta ~ 90 deg, 120 px up), beyond
    # the local model's window; the centreline in between comes from the edge followed up
    # (without it the model ran single-valued in u under the bulge: centreline RMS 2.1 px)
    g, row, truth = _render(40.0, "dark", 1.0, 2.3)
    r = measure_fold_frame(g, want={"b", "delta"})
    assert r.ok, r.message
    assert rms_to_truth(truth, r.centerline) < 0.5
    assert abs(r.b_px * MPP - row["b_mm"]) / L_EG < 0.01
    assert abs(r.delta_px * MPP - row["delta_mm"]) / L_EG < 0.01


@pytest.fixture(scope="module")
def flat_end_12px():
    g, row, truth = _render(12.0, "bright", 1.0, 2.6)
    return row, measure_fold_frame(g, want={"b", "delta"})


def test_a_flat_end_resting_on_the_layer_is_not_counted_in_b(flat_end_12px):
    # past delta_+ the end lies flat on the layer (dead length 0.13 l_eg here): b runs to
    # the touchdown, not to the tip (before band_tip's touch-down, 12 px at gap 2.6: b 29%
    # of l_eg long); b's error within two of its stated sigmas
    row, r = flat_end_12px
    assert r.ok, r.message
    assert row["dead_length_mm"] > 0.1 * L_EG
    assert r.dead_length_px * MPP == pytest.approx(row["dead_length_mm"], abs=0.01 * L_EG)
    assert abs(r.b_px * MPP - row["b_mm"]) < 2 * r.b_err * MPP
    assert abs(r.delta_px * MPP - row["delta_mm"]) / L_EG < 0.01


# b sits near the 1% line on this frame: -1.013% of l_eg in session 5, -0.997% with the band
# fits stopping at 0.1 sigma (touch-down 1.34 px and lift-off 0.63 px late); it is a test of
# the target, so a change that pushes it over fails here
def test_a_flat_end_resting_on_the_layer_b_within_one_percent(flat_end_12px):
    row, r = flat_end_12px
    assert abs(r.b_px * MPP - row["b_mm"]) / L_EG < 0.01


def _noisy_edge(seed=0):
    # an exact upper edge read at integer columns (as the tracker reads it), up to 1.1 rad,
    # with 0.1 px of noise
    lam, kappa, nu, h, u0, c = 95.0, 0.14, 0.01, 20.0, 300.0, 20.0
    ue, ve, slope = _edge_curve(lam, kappa, nu, h)
    u = np.arange(180.0, u0 + float(np.interp(1.1, np.arctan(slope), ue)))
    v = c + np.where(u > u0, np.interp(u - u0, ue, ve), 0.0)
    return u, v + np.random.default_rng(seed).normal(0.0, 0.1, u.size), lam, kappa, u0


@pytest.mark.parametrize("kw", [{"l_eg_px": 183.0}, {"free_length": 600.0}, {"kind": "touchdown"}])
def test_closed_form_jacobian_matches_central_differences(kw, monkeypatch):
    # the fit's Jacobian (edge nodes moved with lambda, kappa, nu) against central
    # differences of its own residuals, at points off the tables' cell boundaries (the
    # bilinear family has kinks there, where a difference straddles two cells)
    import foldvision.band_onset as bo
    seen = {}

    def spy(fun, jac, x0, **k):
        seen.update(fun=fun, jac=jac)
        return small_lm_orig(fun, jac, x0, **k)

    small_lm_orig = bo.small_lm
    monkeypatch.setattr(bo, "small_lm", spy)
    u, v, lam, kappa, u0 = _noisy_edge()
    fit_band_onset(u, v, +1, half_thickness=20.0, u0_guess=u0 + 6.0, lam_guess=80.0, **kw)
    free_kappa = "l_eg_px" not in kw
    for p in ([u0 + 3.3, 91.0, 0.013, 20.2] + ([0.137] if free_kappa else []) + [0.0011],
              [u0 - 1.7, 101.0, -0.031, 19.9] + ([0.163] if free_kappa else []) + [-0.0007]):
        p = np.array(p)
        J = seen["jac"](p)
        num = np.empty_like(J)
        for i in range(p.size):
            d = 1e-6 * max(1.0, abs(p[i]))
            hi, lo = p.copy(), p.copy()
            hi[i] += d
            lo[i] -= d
            num[:, i] = (seen["fun"](hi) - seen["fun"](lo)) / (2 * d)
        # (rows whose column lies within a difference step of a node: the interpolant's
        # slope jumps there, and a central difference in u0 averages both sides)
        kappa = p[4] if free_kappa else (p[1] / kw["l_eg_px"]) ** 3
        ue = _edge_curve(p[1], kappa, p[2], 20.0, kw.get("kind", "liftoff"))[0]
        x = u - p[0]
        gap = np.abs(x[:, None] - ue[None, :]).min(axis=1)
        rows = np.append(gap > 1e-3, np.ones(J.shape[0] - u.size, bool))
        assert rows.sum() > 0.95 * rows.size
        scale = np.abs(num).max(axis=0)
        worst = np.abs(J - num)[rows].max(axis=0) / scale
        assert np.all(worst <= 1e-5), worst


def test_lm_and_trf_reach_the_same_minimum():
    # the small LM (default) and scipy's trust-region solver on the same residuals and
    # Jacobian: the same contact to well under its sigma, and the same uncertainty
    u, v, lam, kappa, u0 = _noisy_edge(seed=3)
    a = fit_band_onset(u, v, +1, half_thickness=20.0, u0_guess=u0 + 6.0, lam_guess=80.0, free_length=600.0)
    b = fit_band_onset(u, v, +1, half_thickness=20.0, u0_guess=u0 + 6.0, lam_guess=80.0, free_length=600.0,
                       solver="trf")
    assert a.success and b.success, (a.message, b.message)
    assert abs(a.u0 - b.u0) < 0.01 * a.u0_err
    assert a.u0_err == pytest.approx(b.u0_err, rel=1e-3)
    assert abs(a.u0 - u0) < 3 * a.u0_err
    with pytest.raises(ValueError, match="solver"):
        fit_band_onset(u, v, +1, half_thickness=20.0, u0_guess=u0, lam_guess=80.0, solver="newton")
