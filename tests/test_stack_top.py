"""Top view of a folded disc: the fold count from the sector angle, against rendered truth."""
from __future__ import annotations

import math

import numpy as np
import pytest

from foldvision.io import to_gray_float
from foldvision.stack import measure_sector, measure_stack_frame
from foldvision.synth._sector import sector_coverage
from foldvision.synth.imaging import Imaging
from foldvision.synth.stack_scenes import Sector, render_sector

SIZE = (300, 420)            # not square: a row/column swap must fail


def _render(n, bisector_deg, *, radius=120.0, apex=None, seed=0, **imaging):
    im = Imaging(size=SIZE, mm_per_px=0.5, **imaging)
    sec = Sector(n, (0.0, 0.0), radius, math.radians(bisector_deg))
    ext = sec.extent()
    if apex is None:
        apex = np.array([0.5 * (SIZE[1] - 1), 0.5 * (SIZE[0] - 1)]) - 0.5 * (ext[:2] + ext[2:])
    sec = Sector(n, (float(apex[0]), float(apex[1])), radius, sec.bisector)
    return to_gray_float(render_sector(sec, im, rng=np.random.default_rng(seed))), sec


@pytest.mark.parametrize("n, bisector, polarity, noise, radius", [
    (1, 37.0, "bright", 1.0, 120.0), (2, 200.0, "dark", 1.0, 120.0),
    (3, 301.0, "bright", 3.0, 120.0), (4, 95.0, "dark", 5.0, 120.0),
    (5, 160.0, "bright", 1.0, 200.0)])
def test_count_and_angle_match_the_rendered_sector(n, bisector, polarity, noise, radius):
    gray, sec = _render(n, bisector, polarity=polarity, noise_pct=noise, seed=n,
                        radius=radius)
    r = measure_sector(gray)
    assert r.status == "ok", r.message
    assert r.n_folds == n
    # the angle to 0.2 degree (noise up to 5% of the contrast), and within 4 sigma of its
    # stated uncertainty
    err = abs(r.sector_angle_rad - sec.alpha)
    assert math.degrees(err) < 0.2
    assert err < 4 * r.sector_angle_err_rad + math.radians(0.02)
    # the apex is the arc's centre, to a pixel; the radius to 0.5%
    assert math.hypot(r.apex_xy[0] - sec.apex_px[0], r.apex_xy[1] - sec.apex_px[1]) < 1.0
    assert abs(r.radius_px / sec.radius_px - 1) < 0.005
    # the area check agrees with the edges
    assert abs(r.sector_angle_area_rad / r.sector_angle_rad - 1) < 0.02


def test_an_unfolded_disc_has_no_fold():
    gray, _ = _render(0, 0.0, radius=110.0)
    r = measure_sector(gray)
    assert (r.status, r.n_folds) == ("ok", 0)
    assert r.sector_angle_rad == pytest.approx(2 * math.pi)


def test_mirror_image_gives_the_same_angle():
    gray, _ = _render(3, 20.0, seed=3)
    a = measure_sector(gray)
    b = measure_sector(gray[:, ::-1].copy())
    assert a.n_folds == b.n_folds == 3
    assert abs(a.sector_angle_rad - b.sector_angle_rad) < math.radians(0.05)
    assert a.apex_xy[0] == pytest.approx(SIZE[1] - 1 - b.apex_xy[0], abs=0.3)


@pytest.mark.parametrize("angle_deg", [60.0, 130.0])
def test_an_angle_that_is_no_power_of_two_fraction_is_flagged(angle_deg):
    alpha = math.radians(angle_deg)
    cov = sector_coverage(SIZE, (150.0, 160.0), 110.0, 0.4, alpha)
    rng = np.random.default_rng(1)
    gray = 0.3 + 0.45 * cov + rng.normal(0, 0.005, SIZE)
    r = measure_sector(gray)
    assert r.status == "not_power_of_two", r.message
    assert math.degrees(abs(r.sector_angle_rad - alpha)) < 0.1      # still measured
    assert "not near pi / 2^(n-1)" in r.message


def test_a_shape_that_is_not_a_sector_is_not_counted():
    yy, xx = np.mgrid[0:SIZE[0], 0:SIZE[1]]
    gray = np.full(SIZE, 0.3)
    gray[(((xx - 200) / 120.0) ** 2 + ((yy - 150) / 60.0) ** 2) < 1] = 0.8   # an ellipse
    r = measure_sector(gray)
    assert r.status != "ok"


@pytest.mark.parametrize("gray, status", [
    (np.full(SIZE, 0.5), "no_sheet"),
    (np.zeros((8, 8)), "bad_image"),
    (np.zeros((4, 40, 40)), "bad_image")])
def test_bad_frames_get_a_status_not_an_exception(gray, status):
    r = measure_stack_frame(gray, view="top")
    assert r.status == status and not r.ok and r.message


def test_unknown_view_is_an_error_naming_it():
    with pytest.raises(ValueError, match="view must be one of side, top"):
        measure_stack_frame(np.zeros(SIZE), view="front")
