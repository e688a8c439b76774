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
