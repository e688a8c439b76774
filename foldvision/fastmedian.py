"""np.median's number without its overhead, for the short arrays of the per-frame kernel.

The fold kernel takes ~40 medians a frame of a few dozen to a few hundred values (robust
means of the layer's level, MAD clips of fits, mass thresholds); np.median spends ~15-25 us
on each in argument handling around one partial sort, more than the sort itself.
:func:`median` does the same partial sort and the same arithmetic (the mean of the two
middle values, in the input's dtype), so it returns the same number, NaN included.
"""
from __future__ import annotations

import numpy as np


def median(x) -> float:
    """The median of all of ``x`` (flattened), exactly as ``float(np.median(x))``: NaN if
    ``x`` holds a NaN or is empty."""
    a = np.asarray(x)
    if a.ndim != 1:
        a = a.ravel()
    n = a.size
    if n == 0:
        return float("nan")
    h = n // 2
    # NaNs sort last: the last place, partitioned too, says whether there is one
    part = np.partition(a, (h - 1, h, n - 1) if n % 2 == 0 else (h, n - 1))
    if np.isnan(part[-1]):
        return float("nan")
    if n % 2:
        return float(part[h])
    return float((part[h - 1] + part[h]) / 2)


def row_median(X: np.ndarray) -> np.ndarray:
    """``np.median(X, axis=1)`` for a 2-D float array: the same partial sort and the same
    mean of the middle two, NaN for a row holding one, without its ~100 us of overhead."""
    n = X.shape[1]
    h = n // 2
    part = np.partition(X, (h - 1, h, n - 1) if n % 2 == 0 else (h, n - 1), axis=1)
    med = (part[:, h - 1] + part[:, h]) / 2 if n % 2 == 0 else part[:, h].copy()
    med[np.isnan(part[:, -1])] = np.nan
    return med
