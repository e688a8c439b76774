"""The layer's side from the loop's shape, the bare table beside the fold as the layer's
bottom edge, and sheets of the table's grey or lighter than it (which pass 1 finds no band
in): find_table against the renderer's truth."""
import numpy as np
import pytest
from scipy.special import ndtr

from foldvision.io import to_gray_float
from foldvision.layer_fits import stands_out
from foldvision.segment import find_table
from foldvision.sheet_above import _layer_side, sheet_above_table
from foldvision.substrate import LayerFit, fit_layer_line
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

MPP, L_EG = 0.25, 37.1


def _fold(t_px, contrast, *, polarity="dark", tilt=1.0, noise=2.0, psf=1.0, delta=1.8):
    im = Imaging(size=(720, 1100), mm_per_px=MPP, thickness_px=t_px, polarity=polarity,
                 tilt_deg=tilt, noise_pct=noise, psf_sigma_px=psf, fibres=1, dust=2,
                 contrast=contrast, background=0.55 if polarity == "bright" else 0.78)
    img, row, _ = render_fold_frame(fold_for_gap(delta, t_px * MPP / L_EG), L_EG, im,
                                    thickness_mm=t_px * MPP, rng=3)
    return to_gray_float(img), row


def _line_error(table, row, col):
    return table.row0 + table.slope * col - (row["table_row_at_col0_px"] + row["table_slope"] * col)


def test_the_bulb_is_the_tall_end_of_the_loop():
    # a loop of heights over 200 columns: low where the free end comes down (left), tall at
    # the bulb (right): the layer runs to the left; mirrored, to the right
    comp = np.zeros((60, 200), np.uint8)
    for c in range(200):
        top = int(5 + 50 * (c / 199) ** 2)
        comp[59 - top:59, c] = 1
    base = np.full(200, 59.0)
    assert _layer_side(comp, 0, base) == -1
    assert _layer_side(comp[:, ::-1].copy(), 0, base) == +1
    # a sheet standing straight up (as at the start of an unfolding clip): both ends as tall
    flat = np.zeros((60, 200), np.uint8)
    flat[10:59, :] = 1
    assert _layer_side(flat, 0, base) == 0


@pytest.mark.parametrize("flip", [False, True])
def test_the_layer_side_of_a_rendered_fold(flip):
    g, row = _fold(2.0, 0.4)
    if flip:
        g = g[:, ::-1].copy()
    x = np.arange(g.shape[1])
    line = row["table_row_at_col0_px"] + row["table_slope"] * x
    sheet = sheet_above_table(g, (line[::-1] if flip else line) - 3)
    # the renderer's layer runs from the lift-off towards the tip (to the tip's side)
    truth = -1 if row["tip_x_px"] < row["liftoff_x_px"] else 1
    assert sheet.layer_side == (-truth if flip else truth)
    x0, x1 = sheet.loop_span
    lift = (g.shape[1] - 1 - row["liftoff_x_px"]) if flip else row["liftoff_x_px"]
    assert x0 < lift < x1


def test_bare_columns_are_a_step_at_the_layers_bottom_edge():
    # sheet grey = table grey: the layer's columns show only its top edge (at c - t/2), the
    # bare table only the table's edge (c + t/2); together they fix the line and t
    rng = np.random.default_rng(4)
    a, b, t, s = 100.3, 0.01, 2.2, 1.1
    cols = np.arange(64) * 16.0 + 8.0
    x_mid = 0.5 * (cols[0] + cols[-1])
    bare = cols > 700
    centre = a + b * (cols - x_mid)
    rows = np.round(centre)[:, None] + np.arange(-15, 16)[None, :]
    top = np.where(bare[:, None], rows - (centre[:, None] + t / 2), rows - (centre[:, None] - t / 2))
    Y = 0.8 + (0.45 - 0.8) * ndtr(top / s) + rng.normal(0, 0.005, top.shape)
    fit = fit_layer_line(Y, rows, cols, x_mid=x_mid, a0=100.8, b0=0.0, t0=1.5, s0=0.8, bare=bare)
    assert fit.success
    assert fit.a == pytest.approx(a, abs=0.02) and fit.thickness == pytest.approx(t, abs=0.04)
    assert fit.b == pytest.approx(b, abs=5e-5)
    # the bare columns report no band: S = B there
    assert np.allclose(fit.levels[bare, 1], fit.levels[bare, 0])


@pytest.mark.parametrize("t_px, contrast", [
    (2.6, 0.36),     # the sheet's grey is the table's (0.42): main found no band, no_table
    (6.0, 0.28),     # lighter than the table (0.50 on 0.42): a stair, no band; main: no_table
])
def test_a_dark_sheet_of_the_tables_grey_or_lighter(t_px, contrast):
    g, row = _fold(t_px, contrast)
    table, msg = find_table(g)
    assert table is not None, msg
    for col in (row["liftoff_x_px"], row["tip_x_px"]):
        assert abs(_line_error(table, row, col)) < 0.15
    assert table.thickness_px == pytest.approx(t_px, rel=0.15)
    # the layer's columns are on the layer's side of the lift-off, not the bare table's
    assert table.layer_columns[1] < row["liftoff_x_px"]


def test_a_band_without_the_loops_signal_is_no_layer():
    fit = LayerFit(True, "converged", 100.0, 0.0, 2.0, 1.0,
                   levels=np.tile([0.78, 0.76, 0.42], (10, 1)), rms=np.zeros(10),
                   used=np.ones(10, bool))
    layer = np.ones(10, bool)
    Y = np.linspace(0.4, 0.8, 100)
    # a dark loop carrying 0.72 grey px per px of length: a 2 px band at 0.02 below the
    # background carries 0.04 -> not the sheet; at 0.36 below, 0.72 -> the sheet
    assert not stands_out(fit, layer, Y, -1, 0.72)
    sheet = LayerFit(True, "converged", 100.0, 0.0, 2.0, 1.0,
                     levels=np.tile([0.78, 0.42, 0.42], (10, 1)), rms=np.zeros(10),
                     used=np.ones(10, bool))
    assert stands_out(sheet, layer, Y, -1, 0.72)
