"""from_the_edge's seed fit where a resting end reaches into the outer half of the stretch
between the frame's edge and the loop (flat_ends' 2 px dark sheet at gap 2.75 l_eg, tilt
3 deg, noise seed 11: no_table on f09f504), against the renderer's exact truth."""
import cv2
import numpy as np
import pytest

from foldvision import layer_fits, segment
from foldvision.io import to_gray_float
from foldvision.segment import find_table
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

MPP, L_EG, T_PX = 0.2, 37.1, 2.0


@pytest.fixture(scope="module")
def resting_end_frame():
    cv2.setNumThreads(1)
    im = Imaging(size=(640, 1000), mm_per_px=MPP, thickness_px=T_PX, polarity="dark",
                 tilt_deg=3.0, noise_pct=3.0, psf_sigma_px=1.0, background=0.78, contrast=0.4,
                 dust=2)
    img, row, _ = render_fold_frame(fold_for_gap(2.75, T_PX * MPP / L_EG), L_EG, im,
                                    thickness_mm=T_PX * MPP, rng=11)
    return to_gray_float(img), row


def test_the_line_is_found_where_the_resting_end_lies_in_the_outer_half(resting_end_frame):
    gray, row = resting_end_frame
    table, msg = find_table(gray)
    assert msg == "ok" and table is not None, msg
    for col in (0.0, 999.0):      # the line at both ends of the frame, against the truth
        off = (table.row0 + table.slope * col) - (row["table_row_at_col0_px"] + row["table_slope"] * col)
        assert abs(off) < 0.1, (col, off)
    assert abs(table.thickness_px - T_PX) < 0.3
    assert table.polarity == -1


def test_the_outer_half_seed_holds_every_start_in_a_band_of_the_background(resting_end_frame,
                                                                             monkeypatch):
    # why the retry is needed: the seed's columns decide the fit, not its start. The outer
    # half of the stretch reaches past the tip onto the doubled layer, and from every start
    # the fit is a band of the background's grey; the outer quarter, clear of the resting
    # end, gives the sheet (its loop's signal) at the true line.
    gray, row = resting_end_frame
    seen = {}
    real = segment.from_the_edge

    def spy(*args, **kwargs):
        seen["args"] = args
        return real(*args, **kwargs)

    monkeypatch.setattr(segment, "from_the_edge", spy)
    find_table(gray)
    Y, rows, cols, cm, fit, sel, bare, sheet, w, polarity, t_starts, t_max = seen["args"]
    reach = sheet.loop_span[0]
    assert sheet.layer_side < 0
    # the truth: the tip lies inside the outer half of the stretch, not its outer quarter
    assert 0.25 * reach < row["tip_x_px"] < 0.5 * reach
    layer = sel & ~bare
    out = {}
    for frac in (0.5, 0.25):
        both = (layer & (cols <= frac * reach)) | bare
        out[frac] = layer_fits.fit_from_starts(Y[both], rows[both], cols[both], cm, fit, None,
                                               polarity, bare[both], t_more=t_starts,
                                               t_max=t_max)
    f_half, msg_half = out[0.5]
    assert f_half is None and msg_half.startswith("no_table"), msg_half
    f_q, msg_q = out[0.25]
    assert msg_q == "ok"
    centre_at = lambda c: f_q.a + f_q.b * (c - cm)
    truth_at = lambda c: row["table_row_at_col0_px"] + row["table_slope"] * c
    assert abs(centre_at(50.0) - truth_at(50.0)) < 0.15
    # its cross-section signal is the loop's (the same sheet)
    B, S, _ = np.median(f_q.levels[f_q.used & ~bare[both]], axis=0)
    assert f_q.thickness * polarity * (S - B) == pytest.approx(sheet.mass_per_px, rel=0.25)
