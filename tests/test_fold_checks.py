"""A fold's numbers must agree with each other (foldvision.fold_checks), and a frame whose
substrate fit cannot find the layer gets a status, never an exception (foldvision.segment)."""
import dataclasses
import math

import numpy as np
import pytest

from foldvision.fold_checks import INCONSISTENT, check_fold_geometry, checked
from foldvision.kernels import FoldFrameResult, Table
from foldvision.measure import measure_fold_frame
from foldvision.segment import find_table
from foldvision.synth.fold_scenes import fold_for_gap

from test_band_contacts import L_EG, MPP, _render


@pytest.mark.parametrize("gap", [1.2, 1.5, 2.0, 2.3, 2.6])
def test_the_theorys_exact_folds_pass(gap):
    # the heavy elastica's own folds (b ~ 4 l_eg, H ~ 0.95 l_eg), the end resting on the
    # layer one thickness up, at l_eg = 185 px and with no error allowed but the slack
    t = 0.05
    s = fold_for_gap(gap, t)
    r = check_fold_geometry(H=s.H * 185, b=s.b * 185, delta=s.delta * 185, t_end=t * 185,
                            dead_length=s.dead_length * 185, slack_px=0.0)
    assert r.success and r.status == "ok" and r.violations == ()


def test_b_shorter_than_the_rise_and_fall_fails_exactly_past_its_tolerance():
    # tolerance = 3 * hypot(b_err, 2 H_err) + 1 px = 3 * 5 + 1 = 16 px below 2 H - t = 198 px
    kw = dict(H=100.0, delta=50.0, t_end=2.0, H_err=2.0, b_err=3.0)
    assert check_fold_geometry(b=198.0 - 16.0 + 0.01, **kw).success
    r = check_fold_geometry(b=198.0 - 16.0 - 0.01, **kw)
    assert not r.success and r.status == INCONSISTENT
    assert len(r.violations) == 1 and "2 H - t_end = 198.00 px" in r.message and "181.99" in r.message


def test_b_shorter_than_the_span_to_the_touchdown_fails():
    # a flat loop (H small) whose b is shorter than delta: only the chord test catches it
    kw = dict(H=10.0, delta=300.0, t_end=2.0, b_err=0.3, delta_err=0.4)   # tolerance 2.5 px
    r = check_fold_geometry(b=290.0, **kw)
    assert not r.success and "delta - dead = 300.00 px" in r.message
    # the same b with a resting end of 20 px: b spans only delta - dead = 280 px
    assert check_fold_geometry(b=290.0, dead_length=20.0, **kw).success
    # a missing dead length counts as none
    assert not check_fold_geometry(b=290.0, dead_length=math.nan, **kw).success


@pytest.mark.parametrize("bad", [dict(b=-5.0), dict(delta=0.0), dict(H=math.nan), dict(b=math.inf)])
def test_non_positive_or_missing_numbers_fail_with_their_name(bad):
    kw = {"H": 100.0, "b": 400.0, "delta": 150.0, "t_end": 2.0, **bad}
    r = check_fold_geometry(**kw)
    name = next(iter(bad))
    assert not r.success and r.message.startswith("inconsistent fold geometry: " + name)


def test_bad_tolerance_options_are_refused():
    with pytest.raises(ValueError, match="n_sigma"):
        check_fold_geometry(H=1.0, b=5.0, delta=1.0, t_end=0.1, n_sigma=-1)


def _result(**kw):
    table = Table(row0=500.0, slope=0.0, thickness_px=2.0, blur_px=1.0, polarity=1, rms_px=0.05)
    base = dict(status="ok", message="ok", table=table, H_px=100.0, H_err=0.1, b_px=400.0, b_err=0.5,
                delta_px=150.0, delta_err=0.5, area_px2=3e4, dead_length_px=0.0, extras={"direction": 1})
    return FoldFrameResult(**{**base, **kw})


def test_checked_rejects_contradicting_numbers_and_keeps_them_in_view():
    r = checked(_result(b_px=120.0))
    assert not r.ok and r.status == INCONSISTENT and "b = 120.00 px" in r.message
    # no measured field survives; the numbers stay in the extras, the table and the
    # frame's other extras too
    assert math.isnan(r.b_px) and math.isnan(r.H_px) and math.isnan(r.delta_px) and math.isnan(r.area_px2)
    assert r.extras["rejected"]["b_px"] == 120.0 and r.extras["direction"] == 1
    assert r.table is not None and r.table.thickness_px == 2.0
    # a consistent or an already failed result passes unchanged
    good = _result()
    assert checked(good) is good
    failed = FoldFrameResult(status="no_tip", message="no end")
    assert checked(failed) is failed


def test_a_layer_read_a_tenth_as_thick_is_reported_not_ok():
    # a 30 px dark band on a dark table: the substrate read the layer 3.3 px thick, and the
    # fold came back ok with b = -334% of l_eg (then inconsistent_geometry). The substrate
    # reads it now (the bare table beside the fold fixes the layer's bottom edge); a layer
    # read a tenth as thick, its top edge where it is, still never gives an ok fold
    g, row, _ = _render(30.0, "dark", 2.0, 1.5)
    table, msg = find_table(g)
    assert msg == "ok" and table.thickness_px == pytest.approx(30.0, rel=0.02)
    r = measure_fold_frame(g, want={"b", "delta"}, table=table)
    assert r.ok and abs(r.b_px * MPP - row["b_mm"]) / L_EG < 0.01
    thin = dataclasses.replace(table, thickness_px=table.thickness_px / 10,
                               row0=table.row0 - 0.45 * table.thickness_px)
    r = measure_fold_frame(g, want={"b", "delta"}, table=thin)
    assert not r.ok and math.isnan(r.b_px), (r.status, r.message)


def test_a_dark_band_no_start_found_is_measured():
    # a 20 px dark band, tilt -3 deg, gap 2.0: no start of the joint layer fit gave a band
    # standing out of the background (no_table; before that, a ValueError from min() on an
    # empty list); with the bare table in the fit the layer is read and the fold measured
    g, row, _ = _render(20.0, "dark", -3.0, 2.0)
    table, msg = find_table(g)
    assert msg == "ok" and table.thickness_px == pytest.approx(20.0, rel=0.02)
    r = measure_fold_frame(g, want={"b", "delta"})
    assert r.ok, r.message
    assert abs(r.b_px * MPP - row["b_mm"]) / L_EG < 0.01


def test_a_fold_mostly_modelled_not_seen_fails():
    # consistent numbers, but only 30 of b = 200 px were traced: the rest is extrapolation
    kw = dict(H=50.0, b=200.0, delta=40.0, t_end=2.0)
    assert check_fold_geometry(**kw).success                 # not checked without the trace
    assert check_fold_geometry(observed_px=150.0, **kw).success
    r = check_fold_geometry(observed_px=30.0, **kw)
    assert not r.success and "only 30.0 px of the b = 200.00 px" in r.message


# --- the sheet's signal must stop at the reported tip (foldvision.tip_check) -------------

from foldvision.tip_check import TIP_NOT_END, check_tip  # noqa: E402

_ROW0, _B, _S, _T = 150.0, 0.5, 0.9, 0.2


def _layer_image(t=2.0, end_x=250, rest_from=150, blur=1.0, noise=0.02, seed=0):
    """A horizontal layer (centre on row 150, thickness t) on a table, a resting end of the
    same sheet on it (one thickness up) from x = rest_from to end_x, blurred, with noise;
    drawn 8x finer then averaged (the renderer's flux-preserving area sampling)."""
    import cv2
    k = 8
    rows = (np.arange(200 * k) + 0.5) / k - 0.5           # pixel-centre coordinates
    cols = (np.arange(400 * k) + 0.5) / k - 0.5
    v = _ROW0 - rows[:, None]                              # height above the layer's centre
    img = np.where(v < -0.5 * t, _T, _B) * np.ones((1, cols.size))
    img = np.where(np.abs(v) <= 0.5 * t, _S, img)
    resting = (np.abs(v - t) <= 0.5 * t) & (cols[None, :] >= rest_from) & (cols[None, :] < end_x)
    img = np.where(resting, _S, img)
    img = img.reshape(200, k, 400, k).mean(axis=(1, 3))
    img = cv2.GaussianBlur(img, (0, 0), blur)
    return img + noise * (_S - _B) * np.random.default_rng(seed).standard_normal(img.shape)


def _loop_trace():
    # a loop's centreline high above the layer between x = 60 and 140 (bare layer below it)
    u = np.linspace(60.0, 140.0, 81)
    return u, 40.0 + 30.0 * np.sin(np.pi * (u - 60.0) / 80.0)


def _check(img, u_tip, t=2.0, trace=None, contrast=_S - _B):
    tu, tv = _loop_trace() if trace is None else trace
    return check_tip(img, row0=_ROW0, slope=0.0, contrast=contrast, thickness_px=t, blur_px=1.0,
                     u_tip=u_tip, tip_dir=+1, trace_u=tu, trace_v=tv, width=img.shape[1])


def test_a_real_end_passes_and_reads_the_sheets_thickness_before_it():
    # the summed contrast is the sheet's thickness (blur conserves intensity): 2 px of
    # resting sheet before the end, none past it
    r = _check(_layer_image(), 250.0)
    assert r.success and r.status == "ok"
    assert r.excess_before == pytest.approx(2.0, abs=0.15)
    assert abs(r.excess_after) < 0.15


@pytest.mark.parametrize("t", [1.0, 3.0])
def test_a_tip_short_of_the_end_is_not_the_end(t):
    # the resting stretch goes on 40 px past the reported tip: the frame is not a measurement
    r = _check(_layer_image(t=t), 210.0, t=t)
    assert not r.success and r.status == TIP_NOT_END
    assert r.excess_after == pytest.approx(t, abs=0.2) and r.excess_after > 4 * r.excess_se
    assert "goes on past the reported tip" in r.message


def test_an_over_read_thickness_does_not_hide_a_lost_end():
    # a 1 px sheet whose layer was read 2.6 px thick (the flat-ends bench's three cases):
    # the window grows, the summed contrast does not change
    r = _check(_layer_image(t=1.0), 210.0, t=2.6)
    assert r.status == TIP_NOT_END and r.excess_after == pytest.approx(1.0, abs=0.2)
    assert _check(_layer_image(t=1.0), 250.0, t=2.6).success


def test_a_tip_at_a_fraction_of_a_pixel_from_the_end_passes():
    for u in (249.0, 250.5):
        assert _check(_layer_image(), u).success


def test_a_loop_overhanging_the_end_is_not_taken_for_its_continuation():
    # a teardrop's loop passing low (6 px up) over the bare layer past a real end at x = 250:
    # read as the sheet going on unless its traced columns are left out (then too few are
    # left, and the check says it could not look)
    img = _layer_image()
    over = _layer_image(t=2.0, end_x=300, rest_from=252, noise=0.0) - _layer_image(t=2.0, end_x=0, noise=0.0)
    img = img + np.roll(over, -4, axis=0)                   # the sheet 4 px higher: 6 px up
    tu = np.concatenate([_loop_trace()[0], np.arange(252.0, 300.0)])
    tv = np.concatenate([_loop_trace()[1], np.full(48, 6.0)])
    r = _check(img, 250.0, trace=(tu, tv))
    assert r.success and "not checked" in r.message
    assert _check(img, 250.0).status == TIP_NOT_END         # the same columns, not left out


def test_no_contrast_is_not_checked_rather_than_guessed():
    r = _check(_layer_image(), 210.0, contrast=float("nan"))
    assert r.success and "not checked" in r.message


def test_checked_demotes_a_frame_whose_tip_is_not_the_end():
    table = Table(row0=_ROW0, slope=0.0, thickness_px=2.0, blur_px=1.0, polarity=1,
                  rms_px=0.1, levels=(_B, _S, _T))
    res = FoldFrameResult(status="ok", message="ok", table=table, H_px=100.0, H_err=0.5, b_px=300.0,
                          b_err=1.0, delta_px=80.0, delta_err=1.0)
    tip = _check(_layer_image(), 210.0)
    out = checked(res, tip=tip)
    assert out.status == TIP_NOT_END and out.message == tip.message
    assert math.isnan(out.b_px) and out.extras["rejected"]["delta_px"] == 80.0
    assert checked(res, tip=_check(_layer_image(), 250.0)) is res


def test_the_flat_ends_lost_resting_end_is_reported_not_measured():
    # the flat-ends bench's 1 px bright end at gap 2.6 l_eg: its layer read 2.6 px thick by the
    # table fit before session 4, the tip was found 67 px short of the end (delta 36% of l_eg
    # short) and reported ok. The table fit now reads it right, so misreadings are put in by
    # hand: whatever the thickness read, the frame is either not ok or right, and the
    # misreadings that lose the end (1.8 and 2.2 px here) are reported tip_not_end
    from dataclasses import replace

    from foldvision.bench import flat_ends as fe
    from foldvision.io import to_gray_float
    from foldvision.measure import measure_fold_frame
    from foldvision.segment import find_table
    from foldvision.synth.imaging import Imaging
    from foldvision.synth.fold_scenes import render_fold_frame

    im = Imaging(size=(640, 1000), mm_per_px=fe.MPP, thickness_px=1.0, polarity="bright",
                 tilt_deg=-2.0, noise_pct=3.0, psf_sigma_px=1.0, background=0.55, contrast=0.4,
                 dust=2)
    img, row, _ = render_fold_frame(fold_for_gap(2.6, fe.MPP / fe.L_EG), fe.L_EG, im,
                                    thickness_mm=fe.MPP, rng=11)
    g = to_gray_float(img)
    table, _ = find_table(g)
    assert abs(table.thickness_px - 1.0) < 0.5
    right = measure_fold_frame(g, want={"b", "delta"}, table=table)
    assert right.ok and abs(100 * (right.delta_px * fe.MPP - row["delta_mm"]) / fe.L_EG) < 1.0
    statuses = []
    for thickness in (1.5, 1.8, 2.2, 2.6, 3.0):
        r = measure_fold_frame(g, want={"b", "delta"}, table=replace(table, thickness_px=thickness))
        statuses.append(r.status)
        if r.ok:
            assert abs(100 * (r.delta_px * fe.MPP - row["delta_mm"]) / fe.L_EG) < 1.0, thickness
        else:
            assert r.status == TIP_NOT_END and "goes on past the reported tip" in r.message
    assert TIP_NOT_END in statuses
