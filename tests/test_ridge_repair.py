"""The ridge refinement's course check: points a fibre pulls off a thin sheet go back on it."""
import functools

import numpy as np
import pytest
from scipy.spatial import cKDTree

import foldvision.centerline as centerline
from foldvision.ridge import profile_normals, repair_off_course
from foldvision.io import to_gray_float
from foldvision.segment import find_table
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging


def _arc(n=400, radius=120.0, noise=0.15, seed=0):
    """Points 1 px apart on a circle of ``radius``, scattered across it by ``noise`` px."""
    rng = np.random.default_rng(seed)
    phi = np.arange(n) / radius
    true = np.stack([radius * np.cos(phi), radius * np.sin(phi)], 1)
    radial = true / radius
    return true, true + radial * rng.normal(0.0, noise, n)[:, None], radial


def test_a_junction_bump_goes_back_on_the_course_and_nothing_else_moves():
    true, xy, radial = _arc()
    bump = slice(200, 206)                 # a fibre's junction: six points 1.5-2.5 px off
    xy[bump] += radial[bump] * np.array([1.5, 2.0, 2.5, 2.5, 2.0, 1.5])[:, None]
    out = repair_off_course(xy, profile_normals(xy, 9))
    err = np.hypot(*(out - true).T)
    assert err[bump].max() < 0.35
    # points well away from the bump are the noisy input, untouched
    far = np.r_[0:190, 216:400]
    assert np.array_equal(out[far], xy[far])


def test_noise_alone_is_left_as_it_is():
    _, xy, _ = _arc(noise=0.3, seed=3)
    out = repair_off_course(xy, profile_normals(xy, 9))
    assert np.array_equal(out, xy)


def test_the_ends_are_left_to_the_end_checks():
    true, xy, radial = _arc()
    xy[5:10] += radial[5:10] * 2.0         # a fibre at a foot: cut there, not smoothed over
    out = repair_off_course(xy, profile_normals(xy, 9))
    assert np.array_equal(out[:40], xy[:40])


def _thin_frame(seed):
    # the range bench's hardest thin case: 0.8 px, 5% noise, 1.2 px blur, 4 deg tilt, fibres
    im = Imaging(size=(640, 1000), mm_per_px=0.2, thickness_px=0.8, polarity="bright", tilt_deg=4.0,
                 noise_pct=5.0, psf_sigma_px=1.2, background=0.55, contrast=0.4, fibres=4, dust=2)
    img, row, cl = render_fold_frame(fold_for_gap(1.8, 0.8 * 0.2 / 37.1), 37.1, im, thickness_mm=0.16, rng=seed)
    truth = np.stack([cl["x_px"], cl["y_px"]], 1)
    seg = np.linspace(0.0, 1.0, 40)[:, None]
    dense = (truth[:-1, None, :] * (1 - seg) + truth[1:, None, :] * seg).reshape(-1, 2)
    return to_gray_float(img), cKDTree(dense)


@pytest.mark.parametrize("seed", [1, 5])
def test_fibres_joining_a_thin_sheet_no_longer_drag_the_trace(seed, monkeypatch):
    g, truth = _thin_frame(seed)
    table = find_table(g)[0]
    trace, msg = centerline.trace_loop(g, table)
    assert trace is not None, msg
    d, _ = truth.query(trace.xy)
    assert d.max() < 1.0 and np.sqrt(np.mean(d**2)) < 0.3
    # and without the course check the same frame has points 3 px off (the test can fail)
    monkeypatch.setattr(centerline, "refine_along_normals",
                        functools.partial(centerline.refine_along_normals, repair=False))
    raw, _ = centerline.trace_loop(g, table)
    assert truth.query(raw.xy)[0].max() > 2.5
