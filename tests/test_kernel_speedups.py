"""The fold kernel's speed-ups return the numbers of the code they replaced."""
import numpy as np
import pytest

from foldvision.contacts import _layer_templates, layer_heights
from foldvision.fastmedian import median
from foldvision.kernels import Table
from foldvision.measure import _smooth_descent


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_median_is_numpys_to_the_bit(dtype):
    rng = np.random.default_rng(3)
    for n in list(range(1, 30)) + [101, 256]:
        x = (rng.normal(size=n) * 10 ** rng.uniform(-3, 3)).astype(dtype)
        if n > 3:
            x[:2] = x[2]                          # ties
        assert median(x) == float(np.median(x))
        assert median(x.reshape(1, -1)) == float(np.median(x))


def test_median_nan_and_empty():
    assert np.isnan(median(np.array([1.0, np.nan, 3.0])))
    assert np.isnan(median(np.array([np.nan])))
    assert np.isnan(median(np.array([])))


def _descent_loop(ok, vt, ut, tip_dir, tol):
    """The rule as first written: walk towards the end, keep the running minimum of kept."""
    ok = ok.copy()
    lowest = np.inf
    for i in np.argsort(tip_dir * ut):
        if ok[i]:
            if vt[i] > lowest + tol:
                ok[i] = False
            else:
                lowest = min(lowest, vt[i])
    return ok


@pytest.mark.parametrize("tip_dir", [1, -1])
def test_smooth_descent_drops_what_rises_above_the_descent(tip_dir):
    # a trace descending onto the layer, then columns continuing it, two of them on a fibre
    u = tip_dir * np.arange(0.0, 30.0)
    v = 40.0 - 1.2 * np.arange(30.0)
    ut = tip_dir * np.arange(30.0, 45.0)
    vt = np.maximum(40.0 - 1.2 * np.arange(30.0, 45.0), 2.0)
    vt[[4, 9]] += 8.0
    ok = _smooth_descent(ut, vt, u, v, tip_dir, 2.0)
    assert not ok[4] and not ok[9]
    assert ok[[0, 1, 2, 3, 5, 6, 7, 8, 10, 11, 12, 13, 14]].all()


def test_smooth_descent_monotone_rule_matches_the_walk():
    rng = np.random.default_rng(7)
    for _ in range(200):
        n = int(rng.integers(1, 40))
        ut = rng.permutation(np.arange(n, dtype=float))
        vt = rng.normal(10, 3, n)
        ok = rng.random(n) < 0.8
        tol = float(rng.uniform(0.5, 3))
        for tip_dir in (1, -1):
            order = np.argsort(tip_dir * ut)
            cand = np.where(ok[order], vt[order], np.inf)
            lowest = np.concatenate([[np.inf], np.minimum.accumulate(cand)[:-1]])
            fast = ok.copy()
            fast[order] &= ~(vt[order] > lowest + tol)
            assert np.array_equal(fast, _descent_loop(ok, vt, ut, tip_dir, tol))


def test_layer_templates_cached_give_the_same_heights():
    # a flat layer 3 px thick, its centreline 1.3 px above the table line (row 60, no tilt)
    rows = np.arange(120, dtype=float)[:, None]
    from scipy.special import ndtr
    y = 60.0 - 1.3
    img = 0.2 + 0.5 * (ndtr((rows - (y - 1.5)) / 0.8) - ndtr((rows - (y + 1.5)) / 0.8)) \
        + 0.1 * ndtr((rows - (y + 1.5)) / 0.8)
    gray = np.repeat(img, 200, axis=1).astype(np.float32)
    table = Table(row0=60.0, slope=0.0, thickness_px=3.0, blur_px=0.8, polarity=1, rms_px=0.1,
                  levels=(0.2, 0.7, 0.3))
    cols = np.arange(20.0, 180.0, 4.0)
    _layer_templates.cache_clear()
    c1, r1 = layer_heights(gray, table, cols, step=0.1)
    c2, r2 = layer_heights(gray, table, cols, step=0.1)
    assert _layer_templates.cache_info().hits >= 1
    assert np.array_equal(c1, c2) and np.array_equal(r1, r2)
    assert np.allclose(c1, 1.3, atol=0.05)
    _, tc, _ = _layer_templates.__wrapped__(np.arange(-5.0, 5.0, 0.5).tobytes(), 3.0, 0.8, 0.2, 0.7, 0.3, 4.0, 0.1)
    cached = _layer_templates(np.arange(-5.0, 5.0, 0.5).tobytes(), 3.0, 0.8, 0.2, 0.7, 0.3, 4.0, 0.1)[1]
    assert np.array_equal(tc, cached) and not cached.flags.writeable


def test_kernel_ab_reports_every_difference_and_no_other():
    from foldvision.bench.kernel_ab import _differences
    from foldvision.kernels import FoldFrameResult
    a = FoldFrameResult(status="ok", message="ok", H_px=50.0, b_px=120.0)
    assert _differences(a, a) == {}
    b = FoldFrameResult(status="no_tip", message="x", H_px=50.0, b_px=121.5)
    d = _differences(a, b)
    assert d["status"] == "ok -> no_tip" and d["b_px"] == "+1.5" and "H_px" not in d


def test_thinning_hands_over_its_pixels_in_nonzero_order():
    # skeleton_path is given the thinning's own pixel list instead of scanning the box:
    # it must be np.nonzero's (row-major) list of the skeleton, and give the same path
    from foldvision.skeleton import skeleton_path, thin, thin_pixels
    rng = np.random.default_rng(5)
    yy, xx = np.mgrid[0:90, 0:160]
    arc = np.abs(np.hypot(xx - 80, yy - 95) - 60) < 3.5        # a thick arch down to the floor
    for mask in (arc, arc & (rng.random(arc.shape) > 0.05), rng.random((40, 50)) < 0.6):
        skel, ys, xs = thin_pixels(mask)
        assert np.array_equal(skel, thin(mask))
        ry, rx = np.nonzero(skel)
        assert np.array_equal(ys, ry) and np.array_equal(xs, rx)
        height = (mask.shape[0] - yy[: mask.shape[0], : mask.shape[1]]).astype(float)
        a = skeleton_path(skel, height)
        b = skeleton_path(skel, height, pixels=(ys, xs))
        assert (a is None and b is None) or np.array_equal(a, b)
    assert skeleton_path(thin(arc), (90 - yy).astype(float)) is not None


def test_whittaker_kept_factor_gives_solveh_bandeds_numbers():
    # the unweighted smoother keeps LAPACK's banded Cholesky factor per (n, weight) and
    # solves with it: the numbers of solveh_banded (pbsv: the same factor and solve), on the
    # first call, on a repeat, and after more sizes than are kept have gone through
    from scipy.linalg import solveh_banded
    from foldvision import smoothing
    rng = np.random.default_rng(2)
    sizes = [5, 40, 701, 40, 9, 13, 17, 701]          # more than _FACTORS_KEPT distinct sizes
    for n in sizes:
        y = rng.normal(size=(n, 2)) * 50
        for lam, h in ((8.0**4, 1.0), (6.0**4, 0.4999)):
            ref = solveh_banded(smoothing._penalty_bands(n, lam / h**4), y, check_finite=False)
            for _ in range(2):
                assert np.array_equal(smoothing.whittaker_smooth(y, lam=lam, h=h), ref)
            assert np.array_equal(smoothing.whittaker_smooth(y[:, 0], lam=lam, h=h), ref[:, 0])
    assert len(smoothing._FACTORS) <= smoothing._FACTORS_KEPT
