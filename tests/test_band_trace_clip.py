"""A crop is traced again, grown, only where the traced loop itself comes within reach of
its edge, not where only the loop component's noise fuzz touches it (a thin sheet's weak
mask: study case 120 was traced twice for 50 px of fuzz past the loop's side)."""
import numpy as np
import pytest

import foldvision.centerline as C
from foldvision.segment import find_table


@pytest.fixture(scope="module")
def thin_frame(study_draw):
    f = study_draw(1, 1)                # a 1.7 px sheet (tests/test_thin_trace_crop.py)
    table, msg = find_table(f["gray"])
    assert table is not None, msg
    return f["gray"], table


def test_fuzz_at_the_crops_edge_does_not_trace_it_again(thin_frame, monkeypatch, trace_calls):
    g, table = thin_frame
    plain, msg = C.trace_loop(g, table)
    assert plain is not None, msg
    real = C._loop_component

    def fuzzed(sig, noise, height, tab, **kw):
        # the crop's component as if a fuzz of noise pixels ran from it to the crop's
        # right edge: its box reaches the edge, its pixels (the skeleton's) are the same
        out = real(sig, noise, height, tab, **kw)
        if kw.get("with_floor") or isinstance(out, str):
            return out                              # (the shrunk frame's: left alone)
        lab, k, (bx, by, bw, bh), *rest = out
        return (lab, k, (bx, by, sig.shape[1] - bx, bh), *rest)

    monkeypatch.setattr(C, "_loop_component", fuzzed)
    n_before = len(trace_calls)
    trace, msg = C.trace_loop(g, table)
    assert trace is not None, msg
    assert len(trace_calls) - n_before == 1 and trace_calls[-1][2] == frozenset()   # traced once, in the first crop
    assert np.array_equal(trace.xy, plain.xy)


def test_a_crop_that_cuts_the_loop_is_grown(thin_frame, monkeypatch):
    g, table = thin_frame
    plain, msg = C.trace_loop(g, table)
    assert plain is not None, msg
    h, w = g.shape
    # a crop ending halfway along the loop: the loop itself runs into its right edge
    right = int(np.median(plain.xy[:, 0]))
    roi = (slice(0, h), slice(0, right))
    trace, msg, clipped = C._trace(g, table, roi, None, 3, 1.0)
    assert trace is None and msg.startswith("clipped") and clipped == frozenset({"right"})


def test_clear_of_names_only_the_sides_asked_about():
    xy = np.array([[5.0, 50.0], [95.0, 50.0]])
    assert not C._clear_of(xy, {"left"}, (100, 100), 10.0)
    assert not C._clear_of(xy, {"right"}, (100, 100), 10.0)
    assert C._clear_of(xy, {"top", "bottom"}, (100, 100), 10.0)
    assert C._clear_of(xy, {"left", "right"}, (100, 100), 4.0)


def test_a_first_growth_is_bounded_and_stays_in_the_frame():
    roi = (slice(100, 300), slice(30, 700))
    shape = (1024, 1280)
    assert C._grown(roi, frozenset({"left", "top"}), shape, by=50) == (slice(50, 300), slice(0, 700))
    assert C._grown(roi, frozenset({"right", "bottom"}), shape, by=50) == (slice(100, 350), slice(30, 750))
    assert C._grown(roi, frozenset(), shape, by=50) == roi


def test_the_first_growth_clears_twice_a_points_reach(thin_frame):
    # a loop that ran up to the old edge lies at least its reading's reach from the new one
    _, table = thin_frame
    t, sg = table.thickness_px, table.blur_px
    reach = C._background_kernel(table) - 1 + 0.5 * t + 4.0 * sg + 4.0 + 1.0
    assert C._reading_reach(table) >= reach
    assert C._first_growth(table) >= 2 * reach


def test_only_the_loops_strong_pixels_near_a_side_grow_the_crop_at_once():
    sig = np.zeros((50, 80), np.float32)
    lab = np.zeros((50, 80), np.int32)
    lab[20, 2:70] = 1                       # the component: a line to the left edge
    sig[20, 2:70] = 0.2                     # weak (fuzz-like) everywhere...
    assert not C._strong_near(sig, lab, 1, 0.5, {"left"}, 10.0)
    sig[20, 40:70] = 1.0                    # ...strong only away from the left edge
    assert not C._strong_near(sig, lab, 1, 0.5, {"left"}, 10.0)
    assert C._strong_near(sig, lab, 1, 0.5, {"right"}, 15.0)
    lab[30, 0:5], sig[30, 0:5] = 2, 1.0     # another component's strong pixels do not count
    assert not C._strong_near(sig, lab, 1, 0.5, {"left"}, 10.0)
    sig[20, 5] = 1.0
    assert C._strong_near(sig, lab, 1, 0.5, {"left"}, 10.0)
