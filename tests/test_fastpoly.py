"""fastpoly must give np.polyfit's and np.polyval's numbers to the bit (the kernel's
results are compared frame by frame against the plain numpy calls: bench.kernel_ab)."""
import numpy as np
import pytest

from foldvision.fastpoly import polyfit, polyval


@pytest.mark.parametrize("deg", [1, 2, 3])
def test_polyfit_and_polyval_match_numpy_bit_for_bit(deg):
    rng = np.random.default_rng(deg)
    for n in (deg + 2, 7, 39, 200):
        x = np.sort(rng.uniform(-40, 5, n))
        y = 0.01 * x**2 - 0.3 * x + rng.normal(0, 0.2, n)
        assert np.array_equal(polyfit(x, y, deg), np.polyfit(x, y, deg))
        c, cov = polyfit(x, y, deg, cov=True)
        c0, cov0 = np.polyfit(x, y, deg, cov=True)
        assert np.array_equal(c, c0) and np.array_equal(cov, cov0)
        assert np.array_equal(polyval(c, x), np.polyval(c0, x))
        assert polyval(c, x[-1]) == np.polyval(c0, x[-1])


def test_polyfit_recovers_an_exact_quadratic():
    x = np.linspace(-10, 10, 21)
    assert np.allclose(polyfit(x, 2 * x**2 - x + 3, 2), [2, -1, 3], atol=1e-12)


def test_rank_deficient_fit_warns_like_numpy():
    x = np.ones(10)
    with pytest.warns(np.exceptions.RankWarning):
        polyfit(x, np.arange(10.0), 2)


def test_covariance_needs_more_points_than_coefficients():
    with pytest.raises(ValueError):
        polyfit(np.arange(3.0), np.arange(3.0), 2, cov=True)
