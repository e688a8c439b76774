"""Contacts on rendered fold frames with exact truth: lift-off, tip, b and delta.

The frames come from the theory's shapes (foldvision.synth), so the truth is exact; the
kernel never sees it. Tolerances are the issue's: b and delta within 1% of l_eg.
"""
from dataclasses import replace

import numpy as np
import pytest
from scipy.special import ndtr

from foldvision.contacts import layer_heights, layer_thickness, with_thickness
from foldvision.tip_step import fit_tip_step, locate_tip
from foldvision.kernels import Table
from foldvision.io import to_gray_float
from foldvision.measure import measure_fold_frame
from foldvision.segment import find_table
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

L_EG_MM, MPP = 37.1, 0.2
L_PX = L_EG_MM / MPP          # 185.5 px


def _frame(gap, *, t_px=1.0, tilt=-2.0, polarity="dark", noise=2.0, seed=7):
    im = Imaging(size=(400, 720), mm_per_px=MPP, thickness_px=t_px, tilt_deg=tilt,
                 polarity=polarity, noise_pct=noise,
                 background=0.55 if polarity == "bright" else 0.78)
    sol = fold_for_gap(gap, t_px * MPP / L_EG_MM)
    img, row, _ = render_fold_frame(sol, L_EG_MM, im, thickness_mm=t_px * MPP, rng=seed)
    return to_gray_float(img), row


def _along(table, x, y):
    return float(table.along(np.array([x, y])))


GAPS = (1.6, 1.8, 2.2)


@pytest.fixture(scope="module")
def frames():
    return {gap: _frame(gap) for gap in GAPS}


def test_b_and_delta_within_one_percent_of_l_eg(frames):
    b_err, d_err = [], []
    for gap in GAPS:
        g, row = frames[gap]
        r = measure_fold_frame(g, want={"b", "delta"})
        assert r.ok, r.message
        b_err.append(abs(r.b_px - row["b_mm"] / MPP) / L_PX)
        d_err.append(abs(r.delta_px - row["delta_mm"] / MPP) / L_PX)
        # each contact where the truth is, within its own claimed uncertainty (3 sigma)
        lift = np.hypot(r.liftoff_xy[0] - row["liftoff_x_px"], r.liftoff_xy[1] - row["liftoff_y_px"])
        tip = np.hypot(r.tip_xy[0] - row["tip_x_px"], r.tip_xy[1] - row["tip_y_px"])
        assert lift < 3 * r.liftoff_err and tip < 3 * r.touchdown_err
        assert "local heavy elastica" in r.contact_method
        # claimed uncertainties carry the measured systematic terms: not vanishing
        assert 0.2 < r.b_err < 0.01 * L_PX
    # The 1% of l_eg. Measured here: b 0.17-0.20%, delta 0.08-0.21% (with the
    # layer's level re-read next to the lift-off, before: b to 1.34%, delta to 1.18%)
    assert max(b_err) < 0.01 and max(d_err) < 0.01


def test_mirrored_frame_gives_the_same_fold(frames):
    g, row = frames[1.6]
    a = measure_fold_frame(g, want={"b", "delta"})
    m = measure_fold_frame(np.ascontiguousarray(g[:, ::-1]), want={"b", "delta"})
    assert a.ok and m.ok
    # the same pixels, mirrored: only the substrate fit and the path order see a difference,
    # so the two agree within their combined claimed uncertainty (2 sigma)
    assert abs(m.b_px - a.b_px) < 2 * np.hypot(a.b_err, m.b_err)
    assert abs(m.delta_px - a.delta_px) < 2 * np.hypot(a.delta_err, m.delta_err)
    assert abs(m.liftoff_xy[0] - (g.shape[1] - 1 - a.liftoff_xy[0])) < 2 * np.hypot(a.liftoff_err, m.liftoff_err)
    assert m.extras["direction"] == -a.extras["direction"]


def test_quintic_option_runs_and_is_named(frames):
    g, _ = frames[2.2]
    r = measure_fold_frame(g, want={"b"}, liftoff="quintic")
    assert r.ok and "quintic" in r.contact_method
    with pytest.raises(ValueError, match="liftoff"):
        measure_fold_frame(g, want={"b"}, liftoff="threshold")


@pytest.mark.parametrize("shift_px, thickness_factor", [(1.0, 1.0), (0.0, 3.0), (-1.0, 1.0)])
def test_lift_off_is_found_when_the_table_line_does_not_fit_the_layer(frames, shift_px, thickness_factor):
    # the substrate's line can be a pixel off at the lift-off (a short stretch of visible
    # layer, extrapolated) or carry a thickness several times off: the local check sees the
    # layer's level away from the line, and the stretch is re-read on its own
    g, row = frames[2.2]
    table, _ = find_table(g)
    r0 = measure_fold_frame(g, want={"b"}, table=table)
    bad = replace(table, row0=table.row0 + shift_px, thickness_px=thickness_factor * table.thickness_px)
    r1 = measure_fold_frame(g, want={"b"}, table=bad)
    assert r0.ok and r1.ok, r1.message
    assert r0.extras["layer_level"]["source"] == "joint line"
    assert r1.extras["layer_level"]["source"] == "local re-read"
    # a re-read level is less certain than the checked joint line, and says so
    assert r1.extras["layer_level"]["sigma_px"] > r0.extras["layer_level"]["sigma_px"]
    u_true = _along(table, row["liftoff_x_px"], row["liftoff_y_px"])
    assert abs(_along(table, *r0.liftoff_xy) - u_true) < 2 * r0.liftoff_err
    assert abs(_along(table, *r1.liftoff_xy) - u_true) < 1.5


def test_the_lift_off_error_carries_the_level_error(frames):
    # liftoff_err = hypot(fit's own, offset_gain x level sigma): the level's share is there
    g, _ = frames[1.8]
    r = measure_fold_frame(g, want={"b"})
    assert r.ok
    gain = r.extras["onset"]  # lambda etc.; the gain is the fit's response to the level
    level = r.extras["layer_level"]
    assert 0 < level["sigma_px"] < 0.2 and level["source"] == "joint line"
    assert abs(level["check_offset_px"]) < 0.35
    assert r.liftoff_err >= 5 * level["sigma_px"]      # the onset's gain is ~6-7 px per px
    assert gain["rms_px"] < 0.3


def test_layer_level_whatever_the_substrate_thickness(frames):
    # The substrate fit's thickness of a thin sheet can be 2-4x off; a re-read of the
    # layer's level must not follow it (without the thickness scan: 1.22, 0.48, -0.29 for a
    # true 1.00). The scan itself is loose for a sheet this thin (its thickness is not
    # resolved under the blur), which is why the kernel measures from the joint line and
    # only re-reads where the line does not fit (foldvision.layer_level).
    g, row = frames[1.6]
    table, _ = find_table(g)
    true = replace(table, row0=row["table_row_at_col0_px"], slope=row["table_slope"])
    cols = np.arange(40.0, 120.0)                   # the flat layer, left of the tip
    level = 1.0 / np.hypot(1, true.slope)           # the line moved 1 px down: layer reads +1
    reads = []
    for factor in (1.0, 2.4, 4.0):
        off = replace(true, row0=row["table_row_at_col0_px"] + 1.0,
                      thickness_px=factor * row["thickness_px"])
        t_est = layer_thickness(g, off, cols[::3])
        assert 0.5 * row["thickness_px"] < t_est < 2.5 * row["thickness_px"]
        c, rms = layer_heights(g, replace(off, thickness_px=t_est), cols)
        assert np.all(rms < 0.1)
        reads.append(np.median(c))
    assert np.all(np.abs(np.array(reads) - level) < 0.4)
    assert np.ptp(reads) < 0.1


@pytest.mark.parametrize("direction", (1, -1))
def test_tip_step_finds_the_middle_of_a_blurred_end(direction):
    rng = np.random.default_rng(direction + 5)
    u = np.arange(100.0, 160.0)
    end, w = 131.37, 1.1
    a = -0.1 + 1.0 * ndtr(direction * (end - u) / w) + 0.03 * rng.standard_normal(u.size)
    r = fit_tip_step(u, a, direction, 128.0, half_window=20.0)
    assert r.success
    assert r.u_end == pytest.approx(end, abs=0.15)
    assert r.width == pytest.approx(w, rel=0.5) and r.floor == pytest.approx(-0.1, abs=0.05)
    assert 0 < r.u_err < 0.3


@pytest.mark.parametrize("direction", (1, -1))
def test_a_one_column_dip_before_the_end_is_not_the_tip(direction):
    # past the end the upper band is gone from every column; a speck or a fibre crossing the
    # band is a dip of a column or two, which the half-plateau crossing took for the end
    # (the vision study's case 10: 32 px short, delta 14% of l_eg)
    rng = np.random.default_rng(4 - direction)
    u = np.arange(0.0, 80.0)
    true_end = 52.4 if direction > 0 else 27.6
    a = ndtr(direction * (true_end - u) / 0.8) + 0.05 * rng.standard_normal(u.size)
    dip = int(true_end - direction * 20)              # 20 px before the end, on the sheet
    a[dip] = -0.45
    u_tip, err = locate_tip(u, a, direction)
    assert abs(u_tip - true_end) < 1.0 and err < 1.0
    # a gap as long as TIP_GONE_COLUMNS is an end: the sheet stops there
    a[dip - 4: dip + 5] = 0.0
    u_tip, _ = locate_tip(u, a, direction)
    assert abs(u_tip - (dip - 4.5 if direction > 0 else dip + 4.5)) < 1.0


def test_tip_step_without_a_step_is_a_status():
    u = np.arange(50.0)
    r = fit_tip_step(u, np.zeros(50) + 0.01 * np.cos(u), 1, 25.0, half_window=20.0)
    assert not r.success and np.isnan(r.u_end) or r.u_err > 1.0
    r = fit_tip_step(u[:5], np.ones(5), 1, 2.0, half_window=20.0)
    assert not r.success and "too few" in r.message


def test_a_sub_blur_layer_keeps_its_integrated_contrast_when_its_thickness_is_reread():
    # below the blur a band's fit measures (S - B) t only: a 0.8 px sheet fitted as 0.05 px
    # at 16 times its contrast. Re-read as 0.8 px, its level must come back to the truth.
    B, contrast, T = 0.55, 0.32, 0.42
    unresolved = Table(row0=500.0, slope=0.0, thickness_px=0.05, blur_px=1.4, polarity=1, rms_px=0.1,
                       levels=(B, B + contrast * 0.8 / 0.05, T))
    t = with_thickness(unresolved, 0.8)
    assert t.thickness_px == 0.8
    assert t.levels[0] == B and t.levels[2] == T
    assert t.levels[1] - B == pytest.approx(contrast, rel=1e-12)
    # a band thicker than the blur had its level measured: only the thickness changes
    resolved = replace(unresolved, thickness_px=4.0, levels=(B, B + contrast, T))
    assert with_thickness(resolved, 4.4).levels == resolved.levels


def test_a_thick_band_s_centreline_stops_before_its_end_cap():
    # columns across a band's square end read a partial band below its centreline: kept,
    # they put the end 1.5-2 px off and b 2-6 px long on 8-20 px bands (bench --study)
    g, row = _frame(1.8, t_px=10.0)
    r = measure_fold_frame(g, want={"b", "delta"})
    assert r.ok, r.message
    assert abs(r.b_px - row["b_mm"] / MPP) < 0.01 * L_PX
    assert abs(r.delta_px - row["delta_mm"] / MPP) < 0.01 * L_PX
    end = np.array(r.centerline[-1])
    assert np.hypot(*(end - (row["tip_x_px"], row["tip_y_px"]))) < 1.0


def test_an_end_resting_flat_is_not_counted_twice_and_its_touchdown_error_says_how_loose():
    # past delta_+ the end lies on the layer for a dead length: b runs from the lift-off to
    # the touch-down only. The touch-down (flat-base quintic) is the kernel's loosest
    # contact: measured 25 px off here (b -13.6% of l_eg); its stated error must say so
    g, row = _frame(2.6, t_px=1.0)
    r = measure_fold_frame(g, want={"b", "delta"})
    assert r.ok, r.message
    dead_true = row["dead_length_mm"] / MPP
    assert dead_true > 15 and r.dead_length_px > 0.5 * dead_true
    # the delta (lift-off to the tip) does not depend on the touch-down
    assert abs(r.delta_px - row["delta_mm"] / MPP) < 0.01 * L_PX
    # counted once: b short of the truth by the touch-down's error, never ~2 dead lengths long
    b_true = row["b_mm"] / MPP
    assert r.b_px < b_true + 0.01 * L_PX
    assert abs(r.b_px - b_true) < 2 * r.b_err


def test_a_template_that_does_not_fit_the_layer_is_a_status():
    # a joint fit run on the bare table beside the fold leaves a line and levels that
    # describe no layer: the check next to the lift-off sees it (a residual of many times
    # the sheet's contrast), and the frame says so instead of measuring from that line
    g, row = _frame(1.8)
    table, _ = find_table(g)
    B, S, T = table.levels
    bad = (B, B + 0.01 * (S - B), T)          # the sheet read with the background's grey
    for shift in (2.0, -4.0):                 # and the line pixels off the layer
        r = measure_fold_frame(g, want={"b", "delta"}, table=replace(table, row0=table.row0 + shift, levels=bad))
        assert r.status == "table_mismatch" and not r.ok
        assert "does not fit the flat layer" in r.message
        assert np.isnan(r.b_px) and np.isnan(r.H_px)


def test_a_right_line_with_wrong_grey_levels_is_measured_on_levels_read_at_the_layer():
    # the levels are linear in the template: read on the flat stretch, they rescue a line
    # that lies on the layer (the study's 4 table_mismatch frames whose line was right)
    g, row = _frame(1.8)
    table, _ = find_table(g)
    B, S, T = table.levels
    r = measure_fold_frame(g, want={"b", "delta"}, table=replace(table, levels=(B, B + 0.01 * (S - B), T)))
    assert r.ok, r.message
    assert r.extras["layer_level"]["source"] == "joint line, levels re-read"
    assert abs(r.b_px - row["b_mm"] / MPP) < 0.01 * L_PX
    assert abs(r.delta_px - row["delta_mm"] / MPP) < 0.01 * L_PX


def test_a_band_whose_table_read_a_wrong_thickness_stays_a_mismatch():
    # only the sheet's grey is re-read: with all three levels free a 25.7 px template fitted
    # the flat layer of a 40 px band (bench.bands' dark tilt-2 frame), which then came out
    # ok with b 58% of l_eg off
    # find_table now reads that band 40.2 px (test_table_fit_reads_a_thick_band_whose_loop_
    # hides_the_side): the misread table of before (26ce36a) is given here as it came out
    from foldvision.bench.bands import render_case
    g, _, _ = render_case(40, "dark", 2, 1.5, 7)
    misread = Table(row0=486.731, slope=0.034783, thickness_px=25.669, blur_px=1.149, polarity=-1,
                    rms_px=1.874, levels=(0.7642, 0.3724, 0.0), layer_columns=(4.0, 996.0))
    r = measure_fold_frame(g, want={"b", "delta", "area"}, table=misread)
    assert r.status == "table_mismatch", r.message



def test_a_layer_thinner_than_its_blur_states_the_level_its_edges_cannot_tell(frames):
    # under the blur the layer's edges do not tell its thickness, and a template of a
    # misread one puts the level half the misread off, unseen by the check that uses it
    from foldvision.layer_level import UNRESOLVED_LEVEL_SIGMA, layer_reference, unresolved_level_sigma
    from foldvision.liftoff import layer_line as _layer_line
    thin = Table(row0=0.0, slope=0.0, thickness_px=0.6, blur_px=1.0, polarity=-1, rms_px=0.0)
    assert unresolved_level_sigma(thin) == pytest.approx(1.5 / (2 * np.sqrt(12)))
    assert unresolved_level_sigma(replace(thin, thickness_px=1.2)) == 0.0
    g, row = frames[1.8]
    table, _ = find_table(g)
    assert table.thickness_px > table.blur_px                  # resolved: no such term
    u_lift = _along(table, row["liftoff_x_px"], row["liftoff_y_px"])
    flat = u_lift + np.arange(-60.0, -10.0)                    # the flat layer before the lift-off
    resolved = layer_reference(g, table, flat, u_lift, local_line=_layer_line)
    # the same layer seen through a blur wider than it: the check agrees with the line as
    # closely, yet the thickness is no longer told by the edges, and the stated level says so
    blurred = replace(table, blur_px=1.3 * table.thickness_px)
    under = layer_reference(g, blurred, flat, u_lift, local_line=_layer_line)
    assert resolved.source == under.source == "joint line"
    assert abs(under.offset_px) < 0.05 and resolved.sigma_px < 0.2
    assert under.sigma_px >= UNRESOLVED_LEVEL_SIGMA * blurred.blur_px
