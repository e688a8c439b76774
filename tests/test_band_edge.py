"""The band's edge readers (foldvision.band_edge) against exact synthetic edges: the
vectorised crossings, the band's width, and the column tracker across its sampling chunks."""
import numpy as np
import pytest
from scipy.special import ndtr

from foldvision.band_edge import TRACK_CHUNK_COLUMNS, _first_crossings, band_width, track_upper_edge
from foldvision.kernels import Table

ROW0 = 260.0                     # the table line's row (level): height v = ROW0 - y


def _walk(p, offs, level, i, step):
    """The reference: walk sample by sample from i until the profile falls below level."""
    j = i
    while 0 <= j + step < len(p) and p[j + step] >= level:
        j += step
    k = j + step
    if not 0 <= k < len(p) or not np.isfinite(p[k]):
        return np.nan
    return offs[j] + (p[j] - level) / (p[j] - p[k]) * (offs[k] - offs[j])


def test_first_crossings_equal_the_sample_walk_on_every_row():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(300, 41)).cumsum(axis=1)
    p[rng.random(p.shape) < 0.05] = np.nan          # samples outside the frame
    offs = 0.25 * np.arange(41) - 5.0
    for i in (0, 7, 20, 40):
        for step in (1, -1):
            want = np.array([_walk(row, offs, 0.0, i, step) for row in p])
            np.testing.assert_allclose(_first_crossings(p, offs, 0.0, i, step), want, rtol=0, atol=1e-12)


def _edge_height(u, a=0.004):
    """A flat layer's top at 40 px, rising from u = 150 like a parabola a (u - 150)^2."""
    return 40.0 + a * np.clip(u - 150.0, 0, None) ** 2


def _frame(a=0.004, sigma=1.0, lo=0.2, hi=1.0):
    """A band (bright) from below the table line up to the edge, background above; blurred
    across the edge (its perpendicular distance), 640 x 480, no noise."""
    y, x = np.mgrid[0:480, 0:640].astype(float)
    v = ROW0 - y
    e = _edge_height(x, a)
    slope = 2 * a * np.clip(x - 150.0, 0, None)
    dist = (e - v) / np.hypot(1.0, slope)           # > 0 inside the band
    return (lo + (hi - lo) * ndtr(dist / sigma)).astype(np.float32)


def _table():
    return Table(row0=ROW0, slope=0.0, thickness_px=80.0, blur_px=1.0, polarity=1, rms_px=0.05)


def test_tracker_follows_a_curving_edge_to_the_flat_layer_across_its_chunks():
    img, table = _frame(), _table()
    u0 = 380.0
    u, e = track_upper_edge(img, table, u0, float(_edge_height(u0)), +1, level=0.6, flat_columns=25)
    # from the start down the curve (slope 1.84 to 0) and 25 columns of flat layer: many
    # chunks, each resampled where the course would leave its height range
    assert len(u) > 3 * TRACK_CHUNK_COLUMNS
    np.testing.assert_array_equal(np.diff(u), -1.0)
    # it stops after 25 columns within a pixel of the flat layer's running level (the
    # parabola stays within 1 px of it up to u = 165.8)
    assert u[0] == u0 and u[-1] < 150.0 and np.all(np.abs(e[-25:] - 40.0) < 1.0)
    # the half-level crossing of a straight blurred edge is exact at any angle; the
    # parabola's curvature (<= 0.008 / px) biases it by ~sigma^2 kappa / 2 < 0.01 px
    np.testing.assert_allclose(e, _edge_height(u), rtol=0, atol=0.02)


def test_tracker_walks_up_the_rise_until_it_is_steep():
    a = 0.02
    img, table = _frame(a), _table()
    u, e = track_upper_edge(img, table, 100.0, 40.0, +1, level=0.6, flat_columns=10, towards_rise=True)
    np.testing.assert_array_equal(np.diff(u), 1.0)
    np.testing.assert_allclose(e, _edge_height(u, a), rtol=0, atol=0.03)
    # it stops where the edge's slope over its last three columns passes tan(BAND_THETA +
    # 0.05) = 2.57, i.e. at u = 150 + 2.57 / (2 a) = 214.3 (plus the chord's 1.5 columns)
    assert 214 <= u[-1] <= 217


def test_band_width_reads_a_band_of_known_thickness():
    # a horizontal band 24 px thick centred 100 px above the table line, blurred 1.2 px
    y, x = np.mgrid[0:480, 0:640].astype(float)
    v = ROW0 - y
    img = (0.2 + 0.8 * (ndtr((v - 88.0) / 1.2) - ndtr((v - 112.0) / 1.2))).astype(np.float32)
    xy = np.stack([np.arange(100.0, 500.0, 10.0), np.full(40, ROW0 - 100.0)], 1)
    nrm = np.tile([0.0, -1.0], (40, 1))
    assert band_width(img, xy, nrm, 0.6, 30.0) == pytest.approx(24.0, abs=0.01)
    # read over a shorter span first: the same number whether the span holds both edges
    # (16 px) or not (8 px: every profile is read again over the whole span)
    for inner in (16.0, 8.0):
        assert band_width(img, xy, nrm, 0.6, 30.0, inner_reach=inner) == band_width(img, xy, nrm, 0.6, 30.0)
    # fewer than five rows with both edges: no width
    assert np.isnan(band_width(img, xy[:4], nrm[:4], 0.6, 30.0))


@pytest.mark.parametrize("n, k", [(11, 11), (12, 11), (60, 11), (9, 5), (7, 7)])
def test_quadratic_slope_is_savgol_and_exact_on_a_parabola(n, k):
    from scipy.signal import savgol_filter

    from foldvision.band_tip import quadratic_slope
    y = np.random.default_rng(n).normal(size=n).cumsum()
    np.testing.assert_allclose(quadratic_slope(y, k), savgol_filter(y, k, 2, deriv=1), rtol=0, atol=1e-12)
    # a parabola's slope, exact everywhere including both ends' windows
    x = np.arange(n, dtype=float)
    np.testing.assert_allclose(quadratic_slope(0.03 * x**2 - 1.7 * x + 4.0, k), 0.06 * x - 1.7, rtol=0, atol=1e-12)


def test_line_fit_and_real_roots_agree_with_numpy():
    from foldvision.band_tip import _line_fit, _real_roots
    rng = np.random.default_rng(5)
    x = rng.uniform(20.0, 60.0, 40)
    y = 3.0 - 0.07 * x + rng.normal(0.0, 0.2, 40)
    m, a, cov = _line_fit(x, y)
    c, c_cov = np.polyfit(x, y, 1, cov=True)
    np.testing.assert_allclose([m, a], c, rtol=1e-10)
    np.testing.assert_allclose(cov, c_cov, rtol=1e-8)
    for A, B, C in [(1.0, -3.0, 2.0), (-2e-3, 1.1, -40.0), (1e-14, 2.0, -3.0), (1.0, 0.0, 1.0)]:
        want = np.roots([A, B, C]) if abs(A) > 1e-12 else np.array([-C / B])
        want = np.sort(want[np.isreal(want)].real)
        np.testing.assert_allclose(np.sort(_real_roots(A, B, C)), want, rtol=1e-9)


def test_upper_normals_of_a_part_are_the_whole_traces():
    from foldvision.band_edge import upper_normals
    xy = np.random.default_rng(0).normal(size=(50, 2)).cumsum(axis=0)
    whole = upper_normals(xy, _table())
    for a, b in [(0, 16), (34, 50), (10, 11), (49, 50), (0, 1)]:
        np.testing.assert_array_equal(upper_normals(xy, _table(), a, b), whole[a:b])
    # unit length, on the side away from the table (image y up: -y)
    np.testing.assert_allclose(np.hypot(*whole.T), 1.0)
    assert np.all(whole @ np.array([0.0, -1.0]) >= 0)
