"""Contacts on rendered fold frames with exact truth: lift-off, tip, b and delta.

The frames come from the theory's shapes (foldvision.synth), so the truth is exact; the
kernel never sees it. Tolerances are the issue's: b and delta within 1% of l_eg.
"""
from dataclasses import replace

import numpy as np
import pytest
from scipy.special import ndtr

from foldvision.contacts import fit_tip_step, layer_heights, layer_thickness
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


@pytest.fixture(scope="module")
def frames():
    return {gap: _frame(gap) for gap in (1.6, 2.2)}


@pytest.mark.parametrize("gap", (1.6, 2.2))
def test_b_and_delta_within_one_percent_of_l_eg(frames, gap):
    g, row = frames[gap]
    r = measure_fold_frame(g, want={"b", "delta"})
    assert r.ok, r.message
    assert abs(r.b_px - row["b_mm"] / MPP) < 0.01 * L_PX
    assert abs(r.delta_px - row["delta_mm"] / MPP) < 0.01 * L_PX
    # each contact where the truth is, within its own claimed uncertainty (3 sigma)
    lift_err = np.hypot(r.liftoff_xy[0] - row["liftoff_x_px"], r.liftoff_xy[1] - row["liftoff_y_px"])
    tip_err = np.hypot(r.tip_xy[0] - row["tip_x_px"], r.tip_xy[1] - row["tip_y_px"])
    assert lift_err < 3 * r.liftoff_err and tip_err < 3 * r.touchdown_err
    assert lift_err < 1.5 and tip_err < 1.5
    assert "local heavy elastica" in r.contact_method
    # claimed uncertainties are not vanishing (they carry the measured systematic terms)
    assert 0.2 < r.b_err < 0.01 * L_PX


def test_mirrored_frame_gives_the_same_fold(frames):
    g, row = frames[1.6]
    a = measure_fold_frame(g, want={"b", "delta"})
    m = measure_fold_frame(np.ascontiguousarray(g[:, ::-1]), want={"b", "delta"})
    assert a.ok and m.ok
    assert m.b_px == pytest.approx(a.b_px, abs=1.0)
    assert m.delta_px == pytest.approx(a.delta_px, abs=1.0)
    assert m.liftoff_xy[0] == pytest.approx(g.shape[1] - 1 - a.liftoff_xy[0], abs=1.0)


def test_quintic_option_runs_and_is_named(frames):
    g, _ = frames[2.2]
    r = measure_fold_frame(g, want={"b"}, liftoff="quintic")
    assert r.ok and "quintic" in r.contact_method
    with pytest.raises(ValueError, match="liftoff"):
        measure_fold_frame(g, want={"b"}, liftoff="threshold")


def test_lift_off_is_found_when_the_table_line_is_a_pixel_off(frames):
    # the substrate fit can be a pixel off at the lift-off (a short stretch of visible layer,
    # extrapolated); the lift-off reads the layer's own line and must not move with it
    g, row = frames[2.2]
    table, _ = find_table(g)
    r0 = measure_fold_frame(g, want={"b"}, table=table)
    r1 = measure_fold_frame(g, want={"b"}, table=replace(table, row0=table.row0 + 1.0,
                                                         thickness_px=3.0 * table.thickness_px))
    assert r0.ok and r1.ok, r1.message
    u_true = _along(table, row["liftoff_x_px"], row["liftoff_y_px"])
    assert abs(_along(table, *r1.liftoff_xy) - u_true) < 1.5


def test_layer_level_and_thickness_from_the_flat_layer(frames):
    g, row = frames[1.6]
    table, _ = find_table(g)
    truth_row0 = row["table_row_at_col0_px"]
    true = replace(table, row0=truth_row0, slope=row["table_slope"])
    cols = np.arange(40.0, 120.0)                   # the flat layer, left of the tip
    off = replace(true, row0=truth_row0 + 1.0, thickness_px=4.0 * row["thickness_px"])
    t_est = layer_thickness(g, off, cols[::3])
    assert t_est == pytest.approx(row["thickness_px"], rel=0.35)
    c, rms = layer_heights(g, replace(off, thickness_px=t_est), cols)
    # the line moved down by 1 px: the layer reads 1 px above it (heights are positive up)
    assert np.median(c) == pytest.approx(1.0 / np.hypot(1, true.slope), abs=0.15)
    assert np.all(rms < 0.1)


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
    # a sagging plateau before the end (the band sharing columns with the layer) pulls the
    # symmetric step short; the end's own fall, with the blur's width, does not
    sag = a - 0.5 * np.clip(1 - direction * (end - u) / 6.0, 0, 1) * (direction * (end - u) > 0)
    sym = fit_tip_step(u, sag, direction, 128.0, half_window=20.0)
    one = fit_tip_step(u, sag, direction, sym.u_end, half_window=20.0, width=w, before=2 * w + 1)
    assert abs(one.u_end - end) < 0.3 < abs(sym.u_end - end)


def test_tip_step_without_a_step_is_a_status():
    u = np.arange(50.0)
    r = fit_tip_step(u, np.zeros(50) + 0.01 * np.cos(u), 1, 25.0, half_window=20.0)
    assert not r.success and np.isnan(r.u_end) or r.u_err > 1.0
    r = fit_tip_step(u[:5], np.ones(5), 1, 2.0, half_window=20.0)
    assert not r.success and "too few" in r.message
