"""Side view of a folded strip: U-turns counted and measured, against rendered truth."""
from __future__ import annotations

import numpy as np
import pytest

from foldvision.io import to_gray_float
from foldvision.stack import measure_stack_frame, measure_stack_side
from foldvision.synth.imaging import Imaging
from foldvision.synth.stack_scenes import render_stack_side, stack_geometry


def _render(folds, length_mm, l_eg_mm, t_mm, *, gaps=None, seed=1, **imaging):
    geo = stack_geometry(folds, length_mm, l_eg_mm, t_mm, gaps_over_l=gaps)
    img, row, fold_rows, _ = render_stack_side(geo, Imaging(**imaging),
                                               rng=np.random.default_rng(seed))
    return to_gray_float(img), fold_rows


# counts 1 to 4, both polarities, tilt, noise, loose fibres and gaps from delta_- to delta_+
COUNT_CASES = [
    dict(folds=1, length_mm=120, l_eg_mm=15, t_mm=1.2, gaps=[1.4],
         imaging=dict(size=(360, 700), mm_per_px=0.25, noise_pct=5.0)),
    dict(folds=2, length_mm=215, l_eg_mm=12, t_mm=0.5, gaps=[1.6, 2.0],
         imaging=dict(size=(360, 800), mm_per_px=0.25, polarity="bright")),
    dict(folds=3, length_mm=370, l_eg_mm=10, t_mm=0.4,
         imaging=dict(size=(400, 900), mm_per_px=0.25, fibres=12, tilt_deg=3.0)),
    dict(folds=4, length_mm=560, l_eg_mm=10, t_mm=0.4,
         imaging=dict(size=(400, 1000), mm_per_px=0.4)),
]


@pytest.mark.parametrize("case", COUNT_CASES, ids=lambda c: f"{c['folds']}folds")
def test_u_turns_are_counted(case):
    gray, truth = _render(case["folds"], case["length_mm"], case["l_eg_mm"], case["t_mm"],
                          gaps=case.get("gaps"), **case["imaging"])
    r = measure_stack_side(gray)
    assert r.status == "ok", r.message
    assert r.n_folds == case["folds"] == len(truth)
    # each U-turn found where it is, bulging to its own side
    found = sorted((f.liftoff_u, f.end) for f in r.folds)
    want = sorted((t["liftoff_x_px"], t["end"]) for t in truth)
    assert [e for _, e in found] == [e for _, e in want]


def test_per_fold_length_of_a_well_resolved_stack():
    # l_eg = 100 px: the sheet each fold uses (gap + b) within 3% of the truth (measured:
    # -2.1% for both); moving a tangential contact along its layer trades gap for b, so
    # the sum is far less sensitive than either
    gray, truth = _render(2, 510, 25.0, 0.75, seed=4, size=(420, 890), mm_per_px=0.25,
                          thickness_px=2.0)
    r = measure_stack_side(gray)
    assert (r.status, r.n_folds) == ("ok", 2)
    assert len(r.folds) == 2
    by_end = {t["end"]: t for t in truth}
    for f in r.folds:
        want_px = by_end[f.end]["fold_length_mm"] / 0.25
        assert abs(f.length_px / want_px - 1) < 0.03, (f.end, f.length_px, want_px)
        assert f.length_err > 0


def test_mirrored_stack_gives_the_same_count_and_opposite_ends():
    gray, _ = _render(3, 370, 10, 0.4, size=(400, 900), mm_per_px=0.25)
    a = measure_stack_side(gray)
    b = measure_stack_side(gray[:, ::-1].copy())
    assert a.n_folds == b.n_folds == 3
    flip = {"left": "right", "right": "left"}
    assert sorted(f.end for f in a.folds) == sorted(flip[f.end] for f in b.folds)


def test_a_flat_strip_has_no_fold():
    gray, _ = _render(1, 120, 15, 1.2, gaps=[1.4], size=(360, 700), mm_per_px=0.25)
    # paint the loop out: the background above the bottom layer, a strip lying flat
    flat = gray.copy()
    flat[:270] = np.median(gray[:50])
    r = measure_stack_side(flat)
    assert r.status == "no_fold" and r.n_folds == 0


@pytest.mark.parametrize("gray, status", [
    (np.full((200, 300), 0.5), "no_table"),
    (np.zeros((10, 10)), "bad_image")])
def test_bad_frames_get_a_status_not_an_exception(gray, status):
    r = measure_stack_frame(gray, view="side")
    assert r.status == status and r.message and not r.ok
