"""centerline._quantile: np.quantile's linear estimate from one partition and a minimum,
the same number as the two-order-statistic partition it replaced, NaNs and ties included."""
import numpy as np
import pytest

from foldvision.centerline import _quantile


def _two_kth(x, q):
    # the definition: the i-th and (i+1)-th order statistics, linearly interpolated
    pos = q * (x.size - 1)
    i = int(np.floor(pos))
    j = min(i + 1, x.size - 1)
    part = np.partition(x, (i, j))
    return float(part[i] + (pos - i) * (part[j] - part[i]))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_same_number_as_two_order_statistics(dtype):
    rng = np.random.default_rng(7)
    for _ in range(2000):
        n = int(rng.integers(1, 400))
        # few distinct values: ties at the order statistics are the common case
        x = rng.integers(-4, 5, n).astype(dtype) if rng.random() < 0.5 else rng.standard_normal(n).astype(dtype)
        if rng.random() < 0.3:
            x[rng.random(n) < rng.random()] = np.nan
        q = float(rng.choice([0.0, 0.5, 0.7, 0.9, 1.0, rng.random()]))
        a, b = _two_kth(x, q), _quantile(x, q)
        assert a == b or (np.isnan(a) and np.isnan(b)), (n, q, a, b)


def test_matches_numpy_quantile_on_finite_values():
    rng = np.random.default_rng(8)
    for n in (1, 2, 3, 10, 1001, 20000):
        x = rng.standard_normal(n)
        for q in (0.0, 0.25, 0.5, 0.7, 0.9, 1.0):
            assert _quantile(x, q) == pytest.approx(float(np.quantile(x, q)), rel=1e-12, abs=1e-15)


def test_does_not_reorder_its_input():
    x = np.array([3.0, 1.0, 2.0, 5.0, 4.0])
    _quantile(x, 0.5)
    assert x.tolist() == [3.0, 1.0, 2.0, 5.0, 4.0]
