"""The first crop around the loop holds the full-resolution loop: the shrunk frame's higher
cut loses the sheet where it runs low along the layer (a resting end), and the crop is
grown along the layer from the shrunk frame itself, not by tracing a clipped crop first."""
import numpy as np
import pytest

import foldvision.centerline as C
from foldvision.segment import find_table


@pytest.fixture(scope="module")
def resting_end_frame(study_draw):
    # a 1.7 px sheet whose left end rests low along the layer: the shrunk loop's box
    # stopped ~10 shrunk pixels short of where the full-resolution loop runs
    f = study_draw(1, 1)
    table, msg = find_table(f["gray"])
    assert table is not None, msg
    return f["gray"], table


def test_the_shrunk_box_alone_clips_a_resting_end(resting_end_frame, monkeypatch, trace_calls):
    # the premise: without following the loop down, the first crop cuts the loop
    g, table = resting_end_frame
    monkeypatch.setattr(C, "_reach_along_layer", lambda sig, lab, k, box, *a: box)
    trace, msg = C.trace_loop(g, table)
    assert trace is not None, msg
    assert len(trace_calls) == 2 and trace_calls[0][2]     # clipped, then traced again


def test_the_first_crop_holds_the_full_resolution_loop(resting_end_frame, trace_calls):
    g, table = resting_end_frame
    (rows, cols), _ = C.sheet_roi(g, table, factor=4)
    # the loop's component on the whole frame lies strictly inside the crop
    sig, noise = C.sheet_signal(g, table)
    lab, k, (bx, by, bw, bh) = C._loop_component(sig, noise, None, table)
    assert cols.start < bx and bx + bw < cols.stop
    assert rows.start < by and by + bh < rows.stop
    n_before = len(trace_calls)
    trace, msg = C.trace_loop(g, table)
    assert trace is not None, msg
    assert len(trace_calls) - n_before == 1 and not trace_calls[-1][2]   # one pass, not clipped
    whole, msg = C.trace_loop(g, table, roi_factor=1)
    assert whole is not None, msg
    # the same loop as the whole frame's trace
    assert abs(len(trace.xy) - len(whole.xy)) <= 0.02 * len(whole.xy)
    assert np.allclose(trace.xy[[0, -1]], whole.xy[[0, -1]], atol=2.0)


def test_the_box_grows_only_where_the_loop_runs_below_the_shrunk_cut():
    # a bare frame with one straight sheet standing off the layer: nothing runs low along
    # the layer, so the shrunk box stays as it is
    from foldvision.kernels import Table

    h, w = 256, 320
    sig = np.zeros((h, w), np.float32)
    stab = Table(row0=200.0, slope=0.0, thickness_px=0.25, blur_px=0.4, polarity=1, rms_px=0.0)
    full = Table(row0=801.5, slope=0.0, thickness_px=1.0, blur_px=1.0, polarity=1, rms_px=0.0)
    sig[100:190, 150] = 1.0                               # a vertical line, 10 px above the line
    lab = np.zeros((h, w), np.int32)
    lab[100:190, 150] = 1
    box = (150, 100, 1, 90)
    assert C._reach_along_layer(sig, lab, 1, box, 0.5, stab, full, 4) == box
    # the same line with a foot running along the layer just above the low cut, to the left
    low = 200 - 2                                         # 2 shrunk px above the line
    sig[low, 120:151] = 1.0
    sig[190:low + 1, 150] = 1.0
    x, y, bw, bh = C._reach_along_layer(sig, lab, 1, box, 0.5, stab, full, 4)
    assert (x, y, x + bw) == (120, 100, 151) and y + bh == low + 1
