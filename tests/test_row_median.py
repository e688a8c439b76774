"""tip_check's row median must be np.median(X, axis=1) to the bit (NaN rows, ties, odd
and even widths): the tip check's verdicts are compared against the plain numpy kernel."""
import numpy as np

from foldvision.fastmedian import row_median


def test_row_median_is_numpys():
    rng = np.random.default_rng(0)
    for i in range(300):
        X = rng.normal(size=(int(rng.integers(1, 40)), int(rng.integers(1, 12))))
        if i % 3 == 0:
            X = np.round(X, 1)                      # ties
        if i % 4 == 0:
            X[rng.integers(0, X.shape[0]), rng.integers(0, X.shape[1])] = np.nan
        assert np.array_equal(row_median(X), np.median(X, axis=1), equal_nan=True)


def test_row_median_values():
    X = np.array([[3.0, 1.0, 2.0, 10.0], [np.nan, 1.0, 2.0, 3.0], [5.0, 5.0, 1.0, 9.0]])
    assert np.array_equal(row_median(X), [2.5, np.nan, 5.0], equal_nan=True)
    assert np.array_equal(row_median(X[:, :3]), [2.0, np.nan, 5.0], equal_nan=True)
