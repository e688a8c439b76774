"""A thick dark sheet at low contrast is a stair (background, sheet, table greys in that
order) whose smaller step is the sheet's off the background: the coarse edge vote sits on
the layer's bottom edge, and find_table's window must still hold the band's top edge.
Exact truth from the renderer (foldvision.bench.stress renders the study's cases)."""
import numpy as np
import pytest

from foldvision.bench.stress import render_stressed
from foldvision.bench.vision import WANT
from foldvision.measure import measure_fold_frame
from foldvision.segment import find_table


def _case(thickness, l_eg, gap, tilt, contrast, seed):
    return {"thickness_px": thickness, "l_eg_px": l_eg, "gap": gap, "polarity": "dark",
            "tilt_deg": tilt, "noise_pct": 2.0, "psf_px": 1.0, "fibres": 0, "dust": 0,
            "contrast": contrast, "seed": seed}


# own renders (not the study's draws); the 1st and 3rd gave no_table before the wide-window retry
@pytest.mark.parametrize("thickness,l_eg,gap,tilt,contrast,seed", [
    (38.3, 141.85, 1.88, 1.87, 0.14, 3), (31.78, 139.9, 1.88, 3.23, 0.14, 8),
    (36.4, 114.96, 1.6, 0.94, 0.16, 15)])
def test_thick_low_contrast_stair_gives_the_layer_line(thickness, l_eg, gap, tilt, contrast, seed):
    f, _ = render_stressed(_case(thickness, l_eg, gap, tilt, contrast, seed), "none",
                           np.random.default_rng(0))
    assert f is not None
    t = f["truth"]
    # a stair: the sheet's grey between the background's and the table's, its step off
    # the background the smaller one
    table, msg = find_table(f["gray"])
    assert table is not None, msg
    cols = np.array([0.0, f["gray"].shape[1] - 1.0])
    true_rows = t.table_row_at_col0_px + t.table_slope * cols
    assert np.max(np.abs(table.row0 + table.slope * cols - true_rows)) < 0.3
    assert abs(table.thickness_px - thickness) < 0.05 * thickness
    r = measure_fold_frame(f["gray"], want=WANT, table=table)
    assert r.ok, r.status
    l_px = t.l_eg_mm / f["mpp"]
    assert abs(r.H_px - t.H_mm / f["mpp"]) < 0.003 * l_px
    assert abs(r.delta_px - t.delta_mm / f["mpp"]) < 0.01 * l_px
