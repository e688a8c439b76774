"""The cantilever kernel against the real photograph and against rendered heavy elastica.

Synthetic frames come from :mod:`foldvision.synth.cantilever_scenes` (a local renderer built
on :func:`foldvision.synth.render_frame` stands in if that module is not importable); their
truth is the theory's shape, so every tolerance below is an error of the measurement.
"""
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from foldvision.io.convert import to_gray_float
from foldvision.measure_cantilever import CantileverFrameResult, measure_cantilever_frame

# the copy shipped in sample_frames (../shared may not sit beside every checkout)
REAL = (Path(__file__).resolve().parents[1]
        / "sample_frames/bendstiff_cantilever/example_image.jpg")
MM_PER_PX = 0.2          # synthetic scenes
W_SYNTH = 1.0            # areal weight of the synthetic sheets, N/m^2


# --- synthetic strips ------------------------------------------------------------------------

def _render_with_scenes(L_over_l, angle_deg, t_px, l_px, side, polarity, noise_pct, fibres,
                        dust, shadow, seed, clamp_px):
    from foldvision.synth.cantilever_scenes import (cantilever_layout, render_cantilever_frame,
                                                    solve_overhang)
    from foldvision.synth.imaging import Imaging

    l_mm = l_px * MM_PER_PX
    im = Imaging(size=(720, 1280), mm_per_px=MM_PER_PX, thickness_px=t_px, polarity=polarity,
                 noise_pct=noise_pct, fibres=fibres, dust=dust, shadow_depth=shadow)
    sol = solve_overhang(L_over_l * l_mm, l_mm, angle_deg)
    layout = cantilever_layout([sol], l_mm, im, clamp_px=clamp_px, side=side)
    img, row, cl = render_cantilever_frame(sol, l_mm, im, layout, thickness_mm=None,
                                           areal_weight_N_m2=W_SYNTH, rng=seed)
    truth = dict(xy=np.column_stack([cl["x_px"], cl["y_px"]]),
                 clamp=np.array([row["clamp_x_px"], row["clamp_y_px"]]),
                 tip=np.array([row["tip_x_px"], row["tip_y_px"]]),
                 L_px=row["overhang_mm"] / MM_PER_PX, peirce=row["peirce_rigidity_N_m"])
    return img, truth


def render_strip(L_over_l, angle_deg=0.0, t_px=3.0, l_px=250.0, *, side="left",
                 polarity="dark", noise_pct=1.0, fibres=0, dust=0, shadow=0.0, seed=0,
                 clamp_px=None):
    """(uint8 image, truth) of one cantilever with l_eg = ``l_px``; truth in image px."""
    return _render_with_scenes(L_over_l, angle_deg, t_px, l_px, side, polarity, noise_pct,
                               fibres, dust, shadow, seed, clamp_px)


def _distance_to(truth_xy: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Distance of each point to the truth polyline (densified to 0.05 px)."""
    from scipy.spatial import cKDTree

    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(truth_xy, axis=0).T))])
    ss = np.arange(0.0, s[-1], 0.05)
    dense = np.column_stack([np.interp(ss, s, truth_xy[:, 0]), np.interp(ss, s, truth_xy[:, 1])])
    return cKDTree(dense).query(pts)[0]


# L/l_eg, clamp angle (deg), thickness (px), l_eg (px), options
CASES = [
    pytest.param(1.0, 0.0, 3.0, 300.0, {}, id="stiff-L1-3px"),
    pytest.param(2.0, 0.0, 2.0, 250.0, dict(side="right", fibres=10), id="L2-2px-fibres-right"),
    pytest.param(3.0, 30.0, 10.0, 150.0, {}, id="L3-up30-10px"),
    pytest.param(5.0, 0.0, 2.0, 120.0, dict(fibres=8), id="hanging-L5-2px-fibres"),
    pytest.param(2.0, 15.0, 4.0, 250.0,
                 dict(polarity="bright", noise_pct=3.0, fibres=10, dust=20, shadow=0.3),
                 id="L2-up15-bright-noisy-dust-shadow"),
    pytest.param(2.0, -10.0, 6.0, 250.0, dict(polarity="bright", side="right"),
                 id="L2-down10-6px-bright-right"),
    pytest.param(1.5, 0.0, 8.0, 300.0, dict(side="right", fibres=12, seed=3),
                 id="L1.5-8px-fibres-right"),
    pytest.param(2.0, 0.0, 4.0, 250.0, dict(clamp_px=(200.0, 150.0)), id="clamp-inside-frame"),
]


@pytest.mark.parametrize("L_over_l, angle, t_px, l_px, opts", CASES)
def test_synthetic_strip(L_over_l, angle, t_px, l_px, opts):
    img, truth = render_strip(L_over_l, angle, t_px, l_px, **opts)
    side = opts.get("side", "left")
    res = measure_cantilever_frame(img, mm_per_px=MM_PER_PX, clamp_side=side,
                                   clamp_angle_deg=angle, clamp_xy_px=opts.get("clamp_px"),
                                   areal_weight=W_SYNTH)
    assert res.ok, res.message
    assert res.polarity == (1 if opts.get("polarity") == "bright" else -1)
    # centreline: every point near the truth, 0.5 px RMS (typically 0.02-0.06 px)
    d = _distance_to(truth["xy"], res.centerline)
    assert np.sqrt(np.mean(d ** 2)) < 0.5, f"centreline RMS {np.sqrt(np.mean(d ** 2)):.3f} px"
    assert np.all(np.diff(res.s_px) > 0)
    # ends: tip within 1 px, clamp within 1 px, overhang within 1 px
    assert np.hypot(*(np.array(res.tip_xy) - truth["tip"])) < 1.0
    assert np.hypot(*(np.array(res.clamp_xy) - truth["clamp"])) < 1.0
    assert abs(res.length_px - truth["L_px"]) < 1.0
    assert np.allclose(res.centerline[0], res.clamp_xy)
    assert np.allclose(res.centerline[-1], res.tip_xy)
    # the elastica fit: l_eg within 1 % and within its uncertainty (2 sigma: the error bar is
    # one-sigma; over these cases the pulls are mostly below 1)
    assert res.fit_status == 0, res.fit_message
    err = res.l_eg_px - l_px
    assert abs(err) < 0.01 * l_px, f"l_eg off by {100 * err / l_px:.3f} %"
    assert abs(err) <= 2.0 * res.l_eg_stderr_px, (
        f"l_eg off by {err:.4f} px, {err / res.l_eg_stderr_px:.2f} of its error bar")
    assert res.l_eg_stderr_px < 0.01 * l_px
    assert res.fit_rms_residual_px < 0.5
    # rigidity per width and Peirce, in physical units
    assert math.isclose(res.rigidity_N_m, W_SYNTH * (res.l_eg_mm * 1e-3) ** 3, rel_tol=1e-12)
    if angle == 0.0:
        assert res.peirce_rigidity_N_m == pytest.approx(truth["peirce"], rel=0.01)


def test_mirrored_frame_gives_mirrored_results():
    img, truth = render_strip(2.0, 10.0, 4.0, 250.0, fibres=6, seed=5)
    a = measure_cantilever_frame(img, mm_per_px=MM_PER_PX, clamp_angle_deg=10.0,
                                 areal_weight=W_SYNTH)
    b = measure_cantilever_frame(img[:, ::-1], mm_per_px=MM_PER_PX, clamp_side="right",
                                 clamp_angle_deg=10.0, areal_weight=W_SYNTH)
    assert a.ok and b.ok and b.clamp_side == "right"
    W = img.shape[1]
    mirror = np.column_stack([W - 1 - b.centerline[:, 0], b.centerline[:, 1]])
    np.testing.assert_allclose(mirror, a.centerline, atol=1e-9)
    np.testing.assert_allclose(b.s_px, a.s_px, atol=1e-9)
    assert b.tip_xy[0] == pytest.approx(W - 1 - a.tip_xy[0], abs=1e-9)
    assert b.clamp_xy[0] == pytest.approx(W - 0.5, abs=1e-9)
    for name in ("length_px", "chord_angle_deg", "l_eg_px", "l_eg_stderr_px",
                 "fit_rms_residual_px", "peirce_rigidity_N_m", "rigidity_N_m"):
        assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-9), name
    np.testing.assert_allclose(b.centerline_mm, a.centerline_mm, atol=1e-9)
    np.testing.assert_allclose(b.tip_mm, a.tip_mm, atol=1e-9)


# --- frames with nothing to measure ---------------------------------------------------------

def _nan_result(res: CantileverFrameResult):
    assert not res.ok
    assert res.centerline is None
    assert math.isnan(res.length_px) and math.isnan(res.l_eg_px)
    assert math.isnan(res.peirce_rigidity_N_m) and math.isnan(res.rigidity_N_m)
    assert res.message


def test_frame_without_a_strip_is_a_status_not_an_exception():
    rng = np.random.default_rng(1)
    blank = np.clip(0.78 + 0.01 * rng.standard_normal((720, 1280)), 0, 1).astype(np.float32)
    res = measure_cantilever_frame(blank, mm_per_px=MM_PER_PX, areal_weight=W_SYNTH)
    _nan_result(res)
    assert res.status == "no_strip"
    # dust and blobs are not a strip either
    spots = blank.copy()
    for x, y, r in ((300, 200, 3), (700, 400, 30), (1000, 600, 2)):
        cv2.circle(spots, (x, y), r, 0.2, -1)
    _nan_result(measure_cantilever_frame(spots, mm_per_px=MM_PER_PX))
    # a large blob on the clamp side: the background estimate leaves a bright rim around it,
    # which is elongated and starts at the edge, but is not a ridge
    blob = blank.copy()
    cv2.circle(blob, (30, 300), 60, 0.2, -1)
    _nan_result(measure_cantilever_frame(blob, mm_per_px=MM_PER_PX))
    _nan_result(measure_cantilever_frame(1.0 - blob, mm_per_px=MM_PER_PX))
    _nan_result(measure_cantilever_frame(np.zeros((64, 64), np.uint8), mm_per_px=1.0))


def test_unreadable_and_cut_frames_are_statuses():
    for bad in (np.full((100, 100), np.nan, np.float32), np.zeros((2, 3, 4, 5)),
                np.zeros((8, 8)), "not an image"):
        res = measure_cantilever_frame(bad, mm_per_px=MM_PER_PX)
        assert res.status == "bad_input", res.message
    img, truth = render_strip(2.0)
    res = measure_cantilever_frame(img[: int(truth["tip"][1]) - 30], mm_per_px=MM_PER_PX)
    assert res.status == "tip_outside", res.message
    _nan_result(res)


def test_argument_errors_raise():
    img = np.zeros((64, 64), np.float32)
    with pytest.raises(ValueError, match="mm_per_px"):
        measure_cantilever_frame(img, mm_per_px=0.0)
    with pytest.raises(ValueError, match="clamp_side"):
        measure_cantilever_frame(img, mm_per_px=1.0, clamp_side="top")
    with pytest.raises(ValueError, match="clamp_angle_deg"):
        measure_cantilever_frame(img, mm_per_px=1.0, clamp_angle_deg=120.0)
    with pytest.raises(ValueError, match="areal_weight"):
        measure_cantilever_frame(img, mm_per_px=1.0, areal_weight=-1.0)


# --- the real photograph ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def real_gray():
    # the photograph ships in sample_frames: its absence is a broken checkout, not a skip
    assert REAL.is_file(), f"the real cantilever photograph is missing: {REAL}"
    bgr = cv2.imread(str(REAL), cv2.IMREAD_COLOR)
    assert bgr is not None, f"{REAL} exists but OpenCV cannot decode it"
    return to_gray_float(bgr[:, :, ::-1])


def test_real_photo_against_the_reference_tool(real_gray):
    """bendstiff (phbroberg/bendstiff) reports the free end at (227.4, -102.2) mm and a Peirce
    rigidity of 0.0579 N m (its L, from that number and its end point: 250.16 mm)."""
    res = measure_cantilever_frame(real_gray, mm_per_px=0.1101, areal_weight=13.6)
    assert res.ok, res.message
    assert res.polarity == 1                      # bright strip edge on a dark background
    assert res.peirce_rigidity_N_m == pytest.approx(0.0579, rel=0.03)
    x_end, y_end = res.tip_mm
    assert abs(x_end - 227.4) < 2.0 and abs(y_end + 102.2) < 2.0
    assert res.length_mm == pytest.approx(250.16, rel=0.01)
    assert res.clamp_xy[0] == -0.5
    assert math.degrees(math.atan2(-y_end, x_end)) == pytest.approx(res.chord_angle_deg)
    # the centreline is the bright edge's middle, not the grey face below it: it stays
    # inside the edge band (about 16 px across) and is a single clamp-to-end line
    assert 10.0 < res.thickness_px < 25.0
    assert np.all(np.diff(res.centerline[:, 0]) > 0)
    # the elastica fit: a fabric is not linear elastic, and the residual says so
    assert res.fit_status == 0, res.fit_message
    assert 100.0 < res.l_eg_mm < 200.0
    assert res.rigidity_N_m == pytest.approx(13.6 * (res.l_eg_mm * 1e-3) ** 3)
    assert res.fit_rms_residual_px > 20.0 * res.scatter_px
    assert "not a linear-elastic" in res.message
    # (its time is measured, not asserted: `foldvision analyze` writes kernel_ms per frame)


def test_real_photo_mirrored(real_gray):
    a = measure_cantilever_frame(real_gray, mm_per_px=0.1101, areal_weight=13.6)
    b = measure_cantilever_frame(np.ascontiguousarray(real_gray[:, ::-1]), mm_per_px=0.1101,
                                 clamp_side="right", areal_weight=13.6)
    assert b.ok
    assert b.peirce_rigidity_N_m == pytest.approx(a.peirce_rigidity_N_m, rel=1e-9)
    np.testing.assert_allclose(b.tip_mm, a.tip_mm, atol=1e-9)
