"""The layer's side of a sheet as thick as a fair part of its loop's height (a 40 px sheet on
a 640 x 512 frame): the loop's heights are of its lower face, the sheet's own thickness
taken off both ends (:func:`foldvision.sheet_above._layer_side`)."""
import numpy as np
import pytest

from foldvision.io import to_gray_float
from foldvision.segment import find_table
from foldvision.sheet_above import _layer_side, sheet_above_table
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

MPP = 0.05


def test_a_thick_loops_lower_face_tells_the_side():
    # the free end lies on the layer (its top a thickness t up), the bulb's top at H + t /
    # 2: with t = 20 and H = 45 the tops read 22 and 45 (under 2:1), the lower faces 2 and 25
    t = 20
    comp = np.zeros((80, 200), np.uint8)
    for c in range(200):
        top = int(22 + 23 * (c / 199) ** 2)
        comp[79 - top:79, c] = 1
    base = np.full(200, 79.0)
    assert _layer_side(comp, 0, base) == 0
    assert _layer_side(comp, 0, base, t) == -1
    assert _layer_side(comp[:, ::-1].copy(), 0, base, t) == +1
    # a thick sheet standing straight up stays undecided
    flat = np.zeros((80, 200), np.uint8)
    flat[10:79, :] = 1
    assert _layer_side(flat, 0, base, t) == 0


@pytest.mark.parametrize("flip", [False, True])
def test_a_40px_sheet_on_a_small_frame_has_its_side_and_its_line(flip):
    t, l_px = 40.0, 125.0
    im = Imaging(size=(512, 640), mm_per_px=MPP, thickness_px=t, polarity="dark", tilt_deg=-2.0,
                 noise_pct=3.0, psf_sigma_px=1.2, fibres=0, dust=0, contrast=0.35,
                 background=0.78)
    img, row, _ = render_fold_frame(fold_for_gap(1.6, t / l_px), l_px * MPP, im,
                                    thickness_mm=t * MPP, rng=7)
    g = to_gray_float(img)
    w = g.shape[1]
    x = np.arange(w)
    centre = row["table_row_at_col0_px"] + row["table_slope"] * x
    truth = -1 if row["tip_x_px"] < row["liftoff_x_px"] else 1
    if flip:
        g, centre, truth = g[:, ::-1].copy(), centre[::-1], -truth
    sheet = sheet_above_table(g, centre - t / 2 - 3)
    assert sheet.layer_side == truth
    table, msg = find_table(g)
    assert table is not None, msg
    line = table.row0 + table.slope * x
    assert np.abs(line - centre).max() < 0.5
    assert table.thickness_px == pytest.approx(t, abs=1.0)
