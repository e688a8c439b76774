"""The band readers' and fits' lean stand-ins for numpy's generic routines return numpy's
numbers bit for bit (band_edge.median for np.median, band_onset._gradient for np.gradient)."""
import numpy as np
import pytest

from foldvision.band_edge import median
from foldvision.band_onset import _gradient


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("n", [1, 2, 3, 8, 9, 160, 161])
def test_median_is_numpys(n, dtype):
    rng = np.random.default_rng(n)
    for _ in range(20):
        a = rng.normal(size=n).astype(dtype)
        ours, theirs = median(a), np.median(a)
        assert np.asarray(ours).dtype == np.asarray(theirs).dtype
        assert ours == theirs
    a[n // 2] = np.nan
    assert np.isnan(median(a)) and np.isnan(np.median(a))


@pytest.mark.parametrize("n", [2, 3, 40, 257])
def test_gradient_is_numpys_on_uneven_and_even_columns(n):
    rng = np.random.default_rng(n)
    f = rng.normal(size=n)
    for x in (np.sort(rng.random(n)) * 100.0,       # uneven
              np.arange(n) + 0.37,                  # columns off the integers: spacing ~1 +- ulp
              np.arange(float(n))):                 # exactly even
        assert np.array_equal(_gradient(f, x), np.gradient(f, x))
