"""A thin resting end on a small frame whose resting stretch reads at column_heights' floor
(the layer's thickness as read + 0.05 px): the floor is the table's thickness, which reads
high for a sheet spanning few blurs, so the stretch's true centre lies below it and the
base prior (BASE_PRIOR_PX about that level) can move the touch-down by pixels. The
contact's shift with the prior lowered by FLOOR_MISREAD_PX joins the stated sigma; the
value stays. The frame: the vision study's seed 0 draw 29 (a 3.2 px sheet under a 1.4 px
PSF, gap 2.66, resting) rendered at 640 x 512 as the stress bench's size_640 does."""
import numpy as np
import pytest

from foldvision import measure, resting_end as resting_mod
from foldvision.bench import stress


@pytest.fixture(scope="module")
def small_resting_end():
    """resting_end's arguments for that frame, and its truth."""
    from foldvision.onset import prepare_tables
    prepare_tables()
    case = stress.study_cases(30, 0)[29]
    f, _ = stress.render_stressed(case, "size_640", stress._stress_rng(0, 29, "size_640"))
    calls = []
    orig = measure.resting_end

    def spy(*a, **kw):
        calls.append((a, kw))
        return orig(*a, **kw)
    mp = pytest.MonkeyPatch()
    mp.setattr(measure, "resting_end", spy)
    try:
        stress.measure_row(f)
    finally:
        mp.undo()
    assert len(calls) == 1
    return calls[0], f["truth"], case


def test_floored_stretch_widens_only_the_sigma(small_resting_end, monkeypatch):
    (a, kw), truth, case = small_resting_end
    ut, vt = a[0], a[1]
    t, blur = kw["t"], kw["blur"]
    # the mechanism: the thickness reads high under the blur and the resting columns sit at
    # the floor, above the sheet's true centre (t_true above the layer's)
    assert t > case["thickness_px"]
    assert t < resting_mod.FLOOR_BLURS * blur
    near = np.abs(ut - kw["u_tip"]) < 0.2 * kw["H_trace"]
    assert np.median(vt[near]) == pytest.approx(t + resting_mod.COLUMN_FLOOR_PX, abs=1e-6)
    with_floor = resting_mod.resting_end(*a, **kw)
    monkeypatch.setattr(resting_mod, "FLOOR_BLURS", 0.0)      # no stretch counts as floored
    without = resting_mod.resting_end(*a, **kw)
    assert with_floor.method == without.method == "elastica"
    assert with_floor.touch_u == without.touch_u
    assert with_floor.dead_length == without.dead_length
    assert with_floor.touch_err > without.touch_err
    # against the exact truth: the touch-down's error in stated sigmas falls (the prior's
    # level is what it misses)
    true_u = float(truth["touchdown_x_px"])       # the table is level to 1e-3 here
    assert abs(float(truth["table_slope"])) < 1e-2
    err = abs(with_floor.touch_u - true_u)
    assert err / with_floor.touch_err < err / without.touch_err


def test_resolved_sheet_is_not_floored(small_resting_end, monkeypatch):
    """The same heights with the blur taken as a third of it (the sheet spans more than
    FLOOR_BLURS blurs): the level at the floor is then the thickness read, and the sigma is
    the fit's alone."""
    (a, kw), _, _ = small_resting_end
    kw_thick = dict(kw, blur=kw["t"] / (resting_mod.FLOOR_BLURS + 0.5))
    monkeypatch.setattr(resting_mod, "FLOOR_BLURS", 0.0)
    no_floor = resting_mod.resting_end(*a, **kw_thick)
    monkeypatch.undo()
    resolved = resting_mod.resting_end(*a, **kw_thick)
    assert resolved.method == "elastica"
    assert resolved.touch_err == no_floor.touch_err
