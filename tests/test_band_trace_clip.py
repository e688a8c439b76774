"""A crop is traced again, grown, only where the traced loop itself comes within reach of
its edge, not where only the loop component's noise fuzz touches it (a thin sheet's weak
mask: study case 120 was traced twice for 50 px of fuzz past the loop's side)."""
import numpy as np
import pytest

import foldvision.centerline as C
from foldvision.bench import vision_study as vs
from foldvision.segment import find_table


@pytest.fixture(scope="module")
def thin_frame():
    rng = np.random.default_rng(1)
    k = 0
    while True:
        case = vs.draw_case(rng)
        f = vs.render_case(case)
        if f is None:
            continue
        if k == 1:                      # a 1.7 px sheet (tests/test_thin_trace_crop.py)
            break
        k += 1
    table, msg = find_table(f["gray"])
    assert table is not None, msg
    return f["gray"], table


def _spied(monkeypatch):
    calls = []
    real = C._trace

    def spy(gray, tab, roi, *a, **kw):
        out = real(gray, tab, roi, *a, **kw)
        calls.append((roi, out[1], out[2]))
        return out

    monkeypatch.setattr(C, "_trace", spy)
    return calls


def test_fuzz_at_the_crops_edge_does_not_trace_it_again(thin_frame, monkeypatch):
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
        lab, k, (bx, by, bw, bh) = out
        return lab, k, (bx, by, sig.shape[1] - bx, bh)

    monkeypatch.setattr(C, "_loop_component", fuzzed)
    calls = _spied(monkeypatch)
    trace, msg = C.trace_loop(g, table)
    assert trace is not None, msg
    assert len(calls) == 1 and calls[0][2] == frozenset()   # traced once, in the first crop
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
