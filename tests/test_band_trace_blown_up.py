"""The shrunk frame's sheet mask blown up over a crop (centerline._blown_up): every crop
pixel holds the value of the shrunk pixel it lies in, and the frame's last rows and columns
past a whole number of shrunk pixels (which no shrunk pixel covers) hold none."""
import numpy as np
import pytest

import foldvision.centerline as C


def _by_definition(mask, f, roi):
    rows, cols = roi
    hs, ws = mask.shape
    r = np.arange(rows.start, rows.stop)[:, None]
    c = np.arange(cols.start, cols.stop)[None, :]
    inside = (r < hs * f) & (c < ws * f)
    return inside & (mask[np.minimum(r // f, hs - 1), np.minimum(c // f, ws - 1)] != 0)


@pytest.mark.parametrize("f", [2, 3, 4, 5])
def test_each_crop_pixel_is_its_shrunk_pixel(f):
    rng = np.random.default_rng(f)
    for _ in range(200):
        h, w = int(rng.integers(f, 200)), int(rng.integers(f, 200))
        mask = (rng.random((h // f, w // f)) < 0.3).astype(np.uint8) * np.uint8(rng.integers(1, 3))
        r0 = int(rng.integers(0, h))
        c0 = int(rng.integers(0, w))
        roi = (slice(r0, int(rng.integers(r0 + 1, h + 1))), slice(c0, int(rng.integers(c0 + 1, w + 1))))
        got = C._blown_up(mask, f, roi)
        assert got.dtype == bool
        assert np.array_equal(got, _by_definition(mask, f, roi))


def test_a_crop_past_every_shrunk_pixel_is_empty():
    mask = np.ones((10, 12), np.uint8)
    # a 43 x 50 frame shrunk 4 times: rows 40-42 and columns 48-49 lie past its pixels
    got = C._blown_up(mask, 4, (slice(40, 43), slice(0, 50)))
    assert got.shape == (3, 50) and not got.any()
    got = C._blown_up(mask, 4, (slice(0, 43), slice(46, 50)))
    assert got.shape == (43, 4) and got[:40, :2].all() and not got[:, 2:].any() and not got[40:].any()
