"""The background filter on an 8-bit frame's codes: the same float32 image as OpenCV's
opening/closing of the float levels, bit for bit, and the float path wherever a pixel is
not an 8-bit level."""
import cv2
import numpy as np
import pytest

from foldvision.square_background import (COMPOSED_SQUARE_FROM, COMPOSED_SQUARE_FROM_8BIT,
                                          EIGHT_BIT_FROM, _eight_bit_codes, square_background)
from foldvision.io.convert import to_gray_float


def _reference(img, k, closing):
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    return cv2.morphologyEx(img, cv2.MORPH_CLOSE if closing else cv2.MORPH_OPEN, kernel)


def _eight_bit_frame(shape, seed):
    """A uint8 frame (noise about a grey level, a bright line, a dark spot at the border)
    through the package's own conversion."""
    rng = np.random.default_rng(seed)
    raw = np.clip(rng.normal(110, 20, shape), 0, 255)
    raw[shape[0] // 3, :] = 250
    raw[1, -2] = 0
    return to_gray_float(raw.astype(np.uint8))


@pytest.mark.parametrize("k", [EIGHT_BIT_FROM, COMPOSED_SQUARE_FROM_8BIT - 2, COMPOSED_SQUARE_FROM_8BIT,
                               COMPOSED_SQUARE_FROM, 89, 101])
@pytest.mark.parametrize("shape", [(157, 213), (40, 300), (30, 35)])   # last: smaller than k
@pytest.mark.parametrize("closing", [False, True])
def test_eight_bit_frame_same_image_as_morphologyex(k, shape, closing):
    img = _eight_bit_frame(shape, k + shape[1])
    assert _eight_bit_codes(img) is not None          # (the 8-bit path is the one tested)
    assert k >= EIGHT_BIT_FROM
    got = square_background(img, k, closing=closing)
    assert got.dtype == np.float32 and got.shape == img.shape
    np.testing.assert_array_equal(got, _reference(img, k, closing))


@pytest.mark.parametrize("closing", [False, True])
def test_crop_view_of_a_frame(closing):
    """The trace filters crops of the frame: a strided view, not a copy."""
    frame = _eight_bit_frame((300, 400), 7)
    crop = frame[37:251, 55:389]
    assert not crop.flags.c_contiguous
    for k in (EIGHT_BIT_FROM, 61):
        np.testing.assert_array_equal(square_background(crop, k, closing=closing),
                                      _reference(np.ascontiguousarray(crop), k, closing))


@pytest.mark.parametrize("where", ["probed row", "other row"])
def test_one_pixel_off_the_levels_takes_the_float_path(where):
    img = _eight_bit_frame((120, 150), 3)
    r = 32 if where == "probed row" else 33           # rows 0, 16, 32, ... are probed first
    img[r, 40] = np.nextafter(img[r, 40], np.float32(1.0))
    assert _eight_bit_codes(img) is None
    for closing in (False, True):
        np.testing.assert_array_equal(square_background(img, 21, closing=closing),
                                      _reference(img, 21, closing))


def test_not_eight_bit_images_are_refused():
    img = _eight_bit_frame((64, 64), 5)
    shrunk = cv2.resize(img, (16, 16), interpolation=cv2.INTER_AREA)   # area averages
    assert _eight_bit_codes(shrunk) is None
    assert _eight_bit_codes(img.astype(np.float64)) is None
    nan = img.copy()
    nan[5, 5] = np.nan
    assert _eight_bit_codes(nan) is None
    # negative or above-one values round to a code whose level is not theirs
    neg = img.copy()
    neg[9, 9] = -img[9, 9] if img[9, 9] > 0 else -1.0 / 255
    assert _eight_bit_codes(neg) is None
    big = img.copy()
    big[10, 10] = 2.0
    assert _eight_bit_codes(big) is None


def test_above_mask_is_the_height_grids():
    """_above (the trace's mask of pixels above the cut, without the height grid) against
    the grid itself, on random lines, cuts and image sizes, integral cuts included."""
    from foldvision.centerline import _above, _height_grid
    from foldvision.kernels import Table

    rng = np.random.default_rng(11)
    for _ in range(400):
        h, w = (int(v) for v in rng.integers(1, 300, 2))
        slope = float(rng.uniform(-0.4, 0.4)) if rng.random() < 0.8 else 0.0
        tab = Table(row0=float(rng.uniform(-80.0, 400.0)), slope=slope, thickness_px=1.0,
                    blur_px=1.0, polarity=1, rms_px=0.0)
        cut = float(rng.uniform(-20.0, 150.0)) if rng.random() < 0.8 else float(rng.integers(0, 40))
        np.testing.assert_array_equal(_above(tab, (h, w), cut), _height_grid(tab, (h, w)) > cut)


def test_height_grid_part_is_the_whole_grids():
    from foldvision.centerline import _height_grid
    from foldvision.kernels import Table

    tab = Table(row0=211.3, slope=0.037, thickness_px=1.0, blur_px=1.0, polarity=1, rms_px=0.0)
    whole = _height_grid(tab, (240, 330))
    for rows, cols in ((slice(10, 50), slice(3, 300)), (slice(200, 400), slice(0, 330)),
                       (slice(None), slice(320, 340))):
        np.testing.assert_array_equal(_height_grid(tab, (240, 330), rows, cols), whole[rows, cols])


def test_heights_at_pixels_are_the_height_grids():
    """_HeightsAt (the skeleton's heights, read at its end points only) against the grid,
    on a box's pixels and on a shrunk copy's (every step-th pixel from an offset)."""
    from foldvision.centerline import _height_grid, _HeightsAt
    from foldvision.kernels import Table

    rng = np.random.default_rng(12)
    for _ in range(50):
        tab = Table(row0=float(rng.uniform(-50.0, 500.0)), slope=float(rng.uniform(-0.3, 0.3)),
                    thickness_px=1.0, blur_px=1.0, polarity=1, rms_px=0.0)
        shape = (int(rng.integers(50, 400)), int(rng.integers(50, 400)))
        whole = _height_grid(tab, shape)
        r0, c0 = int(rng.integers(0, 20)), int(rng.integers(0, 20))
        step = int(rng.integers(1, 5))
        ys = rng.integers(0, (shape[0] - r0) // step, 200)
        xs = rng.integers(0, (shape[1] - c0) // step, 200)
        np.testing.assert_array_equal(_HeightsAt(tab, r0, c0, step)[ys, xs],
                                      whole[r0 + step * ys, c0 + step * xs])
