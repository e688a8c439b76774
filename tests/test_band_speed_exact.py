"""The band readers' stand-ins for numpy's generic medians and gradient return numpy's
numbers bit for bit (band_edge._finite_median for np.nanmedian, _median3 for a median of
three, gradient_1d for np.gradient), and the tracker's flat crossings list is the per-column
one sliced."""
import numpy as np
import pytest

from foldvision.band_edge import (_column_crossings, _edge_crossings, _finite_median, _median3, gradient_1d,
                                  local_levels)
from foldvision.kernels import Table


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("n", [1, 2, 7, 8, 300, 301, 700])
def test_finite_median_is_nanmedian(n, dtype):
    rng = np.random.default_rng(n)
    for frac in (0.0, 0.1, 0.5):
        a = rng.normal(size=n).astype(dtype)
        a[rng.random(n) < frac] = np.nan
        if np.isnan(a).all():
            assert np.isnan(_finite_median(a))
            continue
        ours, theirs = _finite_median(a), np.nanmedian(a)
        assert np.asarray(ours).dtype == np.asarray(theirs).dtype
        assert ours == theirs
    assert np.isnan(_finite_median(np.full(4, np.nan, dtype)))


def test_median_of_three_is_numpys_with_nan_carried():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(500, 3)).astype(np.float32)
    p[rng.integers(0, 500, 40), rng.integers(0, 3, 40)] = np.nan
    p[:20] = np.round(p[:20])                       # ties
    ours = _median3(p[:, 0], p[:, 1], p[:, 2])
    assert np.array_equal(ours, np.median(p, axis=1), equal_nan=True)


@pytest.mark.parametrize("n", [2, 3, 40, 257])
def test_gradient_1d_is_numpys(n):
    rng = np.random.default_rng(n)
    f = rng.normal(size=n)
    for x in (np.sort(rng.random(n)) * 100.0, np.arange(n) + 0.37, np.arange(float(n))):
        assert np.array_equal(gradient_1d(f, x), np.gradient(f, x))


def _edge_frame(slope=0.01):
    # a blurred straight upper edge across the frame, band below (bright), noise on it
    y, x = np.mgrid[0:200, 0:300].astype(float)
    edge = 120.0 - slope * x
    img = 0.2 + 0.6 * 0.5 * (1.0 + np.tanh((y - edge) / 1.5))
    img += np.random.default_rng(0).normal(0.0, 0.02, img.shape)
    return img.astype(np.float32), Table(row0=150.0, slope=0.0, thickness_px=30.0, blur_px=1.0, polarity=1, rms_px=0.0)


def test_column_crossings_are_the_per_column_lists():
    img, table = _edge_frame()
    u = np.arange(20.0, 52.0)
    e, b = _column_crossings(img, table, u, 10.0, 60.0, 0.5)
    per_col = _edge_crossings(img, table, u, 10.0, 60.0, 0.5)
    assert len(b) == u.size + 1
    assert [e[b[k]:b[k + 1]] for k in range(u.size)] == per_col
    assert all(len(c) >= 1 for c in per_col)


def test_local_levels_window_median_is_numpys():
    # the running median over each window: np.median's middle value (odd windows)
    img, table = _edge_frame()
    u = np.arange(30.0, 90.0)
    v = 30.0 + 0.01 * u
    lev = local_levels(img, table, u, v, 12.0, 1.0)
    assert np.all(np.isfinite(lev))
    # the same from np.median over the per-column levels, recomputed here
    from foldvision.band_edge import LOCAL_LEVEL_COLUMNS, _image_points, sample_xy
    slope = np.gradient(v, u)
    norm = np.hypot(1.0, slope)
    nu, nv = -slope / norm, 1.0 / norm
    spread = float(np.clip(12.0 - 3.0 - 1.0, 0.0, 1.0))
    d = 5.0
    offs = np.array([-12.0 - spread, -12.0, -12.0 + spread, d, d + 1.0, d + 2.0])
    x, y = _image_points(table, u[:, None] + offs[None, :] * nu[:, None], v[:, None] + offs[None, :] * nv[:, None])
    p = sample_xy(img, x, y)
    col = 0.5 * (np.median(p[:, :3], axis=1) + np.median(p[:, 3:], axis=1))
    half = LOCAL_LEVEL_COLUMNS // 2
    win = np.lib.stride_tricks.sliding_window_view(np.pad(col, half, mode="edge"), LOCAL_LEVEL_COLUMNS)
    assert np.array_equal(lev, np.median(win, axis=1))
