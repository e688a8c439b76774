"""A resting end whose rise is seen only far from the layer (a 2 px sheet at l_eg 167 px,
2048 x 1536: the stress bench's size_2048, seed 0 case 18). The touch-down fit leaves out
the heights within 2 blurs and a pixel of the layer, so only the rise's upper part and the
trace locate the contact, and the fit's free base trades with it: the base came out 1.86 px
above the stretch read resting (its level 0.06 px off the truth) and the contact 15.8 px
off at 1.8 px stated. Exact truth from the renderer: the stated sigma must cover it."""
import numpy as np
import pytest

from foldvision.bench import stress
from foldvision.onset import prepare_tables


@pytest.fixture(scope="module")
def frames():
    prepare_tables()
    case = stress.study_cases(19, 0)[18]
    out = {}
    for s in ("none", "size_2048"):
        f, _ = stress.render_stressed(case, s, stress._stress_rng(0, 18, s))
        out[s] = stress.measure_row(f)
    return out


@pytest.mark.parametrize("s", ["none", "size_2048"])
def test_touchdown_within_two_stated_sigma(frames, s):
    row = frames[s]
    assert row["status"] == "ok"
    assert row["dead_true_px"] > 0                     # the end rests: a touch-down to find
    assert abs(row["touch_err_px"]) <= 2.0 * row["touch_sigma_px"]
    assert abs(row["b_err_pct_l"]) <= 2.0 * row["b_sigma_pct_l"]


def test_base_on_the_stretch_keeps_its_sigma(frames):
    # the unstressed frame's base fits the stretch's level: its touch-down's sigma stays
    # the fit's own and the systematic's, a few px, not widened by a second reading
    assert frames["none"]["touch_sigma_px"] < 3.0
