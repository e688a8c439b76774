"""find_table's first guesses (the coarse edge vote, pass 1's line, the loop read above
them) and what a wrong one used to cost, against the renderer's truth: draws of the
random study (``bench vision --study 200 --seed 0``) that came out ``no_table`` or with
the line pixels off, and a synthetic tilted edge."""
import cv2
import numpy as np
import pytest

from foldvision.bench.vision_study import render_case
from foldvision.segment import _coarse_line, find_table
from foldvision.sheet_above import sheet_above_table


def _study_draw(**kw):
    """A study frame from its drawn parameters (the study's case row, seed 0)."""
    frame = render_case({"fibres": 0, "dust": 0, **kw})
    assert frame is not None
    return frame["gray"], frame["true_table"]


#: study draws 118 and 152 (thin bright sheets) and 157 (a 35 px dark band): no_table on
#: 26ce36a, whose coarse vote read 0 deg tilt (true 1.86, -0.66, 1.88)
NO_TABLE_BEFORE = {
    118: dict(thickness_px=2.731030128080251, l_eg_px=208.33305752204913, gap=2.2489626973649526,
              polarity='bright', tilt_deg=1.8577233407522344, noise_pct=3.8579719420119396,
              psf_px=0.8986061287171057, fibres=2, dust=0, contrast=0.4953800332444765,
              seed=1111200523),
    152: dict(thickness_px=0.8905193075582498, l_eg_px=80.80229071720075, gap=1.8430967109125298,
              polarity='bright', tilt_deg=-0.6557355855601088, noise_pct=2.664016982237909,
              psf_px=1.1807979123700107, fibres=3, dust=0, contrast=0.3455088139512027,
              seed=172578216),
    157: dict(thickness_px=35.06154937109326, l_eg_px=130.3650311673764, gap=2.301777703270834,
              polarity='dark', tilt_deg=1.877254468463578, noise_pct=4.616383741249911,
              psf_px=1.265026842614787, fibres=2, dust=0, contrast=0.2644052270253711,
              seed=832590063),
}
#: study draw 193: a 1.08 px dark sheet on a dark table at 0.035% noise (line 3.0 px off,
#: thickness read 5.9 px on 26ce36a: the loop was not found above pass 1's line)
DARK_ON_DARK = dict(thickness_px=1.0807731305338377, l_eg_px=190.62705018174518,
                    gap=1.5422482520674887, polarity='dark', tilt_deg=-1.260816217562375,
                    noise_pct=0.03543956101209722, psf_px=1.4126756407433325, fibres=1, dust=3,
                    contrast=0.2783859522206768, seed=1805726915)
#: study draw 83: a 36 px dark band whose loop leaves the layer's side open (line 1.0 px
#: off on 26ce36a, and 19 px off with the vote's tilt right but the 14 px window of before)
THICK_SIDE_OPEN = dict(thickness_px=36.0455914005232, l_eg_px=142.02572822743255,
                       gap=1.371129260434966, polarity='dark', tilt_deg=1.5798239423907665,
                       noise_pct=3.583024603577382, psf_px=0.8722410241950189, fibres=1, dust=2,
                       contrast=0.37277543535507346, seed=453946164)


def _line_off(table, truth, col):
    return table.row0 + table.slope * col - (truth.row0 + truth.slope * col)


@pytest.mark.parametrize("tilt", [0.66, 1.26, 2.5, -3.9])
def test_the_coarse_vote_reads_a_small_tilt_not_zero(tilt):
    # a plain tilted step (background over table), blurred, 1% noise: the vote's samples
    # sit on the half-resolution grid, 2 px apart; binned at 0.5 px without spreading,
    # 0 deg collected every sample of a staircase in one bin and won up to 4 deg
    h, w = 1024, 1280
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float32)
    edge = 800.0 + np.tan(np.radians(tilt)) * (cols - 0.5 * (w - 1))
    img = np.where(rows < edge, 0.78, 0.42).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    img += np.random.default_rng(1).normal(0, 0.0036, img.shape).astype(np.float32)
    ang, row_mid, _ = _coarse_line(img, 8.0)
    assert abs(ang - tilt) < 0.15
    assert abs(row_mid - 800.0) < 1.5


@pytest.mark.parametrize("case", sorted(NO_TABLE_BEFORE))
def test_a_frame_with_a_table_gets_one(case):
    g, truth = _study_draw(**NO_TABLE_BEFORE[case])
    table, msg = find_table(g)
    assert msg == "ok", msg
    x = 0.5 * (table.layer_columns[0] + table.layer_columns[1])
    assert abs(_line_off(table, truth, x)) < 0.3
    assert 0.2 * truth.thickness_px < table.thickness_px < 1.5 * truth.thickness_px + 0.3


def test_the_loop_is_read_though_the_line_given_is_pixels_low():
    # 2.8 px below the layer's centre (where pass 1 put it): the layer's own dark strip and
    # the table's edge used to set the mask's threshold above the loop's faint signal
    g, truth = _study_draw(**DARK_ON_DARK)
    w = g.shape[1]
    line = truth.row0 + truth.slope * np.arange(w)
    on_truth = sheet_above_table(g, line - 3)
    low = sheet_above_table(g, line + 2.8 - 3)
    signal = truth.thickness_px * abs(truth.levels[1] - truth.levels[0])
    for sheet in (on_truth, low):
        assert sheet.polarity == -1
        assert sheet.layer_side == -1          # the renderer's layer runs from the left edge
        assert abs(sheet.mass_per_px / signal - 1) < 0.2
    table, msg = find_table(g)
    assert msg == "ok"
    x = 0.5 * (table.layer_columns[0] + table.layer_columns[1])
    assert abs(_line_off(table, truth, x)) < 0.3
    assert table.layer_columns[1] < truth.layer_columns[1]     # not past the lift-off


def test_a_thick_band_whose_loop_leaves_the_side_open_is_fitted_in_a_window_that_holds_it():
    g, truth = _study_draw(**THICK_SIDE_OPEN)
    table, msg = find_table(g)
    assert msg == "ok"
    x = 0.5 * (table.layer_columns[0] + table.layer_columns[1])
    assert abs(_line_off(table, truth, x)) < 0.3
    assert abs(table.thickness_px / truth.thickness_px - 1) < 0.05


@pytest.mark.parametrize("tilt", [2, -3])
def test_table_fit_reads_the_bands_bench_40px_dark_band(tilt):
    # bench.bands' dark 40 px frames at gap 1.5: on 26ce36a tilt 2 was read 25.7 px (then
    # caught by the contacts as table_mismatch; test_contacts keeps that check on the
    # misread table) and tilt -3 37.5 px, 0.27 px off; with the vote's tilt right but pass
    # 1's window of +-60 px round the band's top edge holding 20 px of table, 1.4 px, 20 px off
    from foldvision.bench.bands import render_case as render_band
    g, row, _ = render_band(40, "dark", tilt, 1.5, 7)
    table, msg = find_table(g)
    assert msg == "ok"
    assert abs(table.thickness_px - 40.0) < 1.0
    x = 0.5 * (table.layer_columns[0] + table.layer_columns[1])
    true_row = row["table_row_at_col0_px"] + row["table_slope"] * x
    assert abs(table.row0 + table.slope * x - true_row) < 0.3

