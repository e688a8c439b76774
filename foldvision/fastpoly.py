"""np.polyfit's and np.polyval's numbers without their overhead, for the kernel's short fits.

The fold kernel fits a handful of low-degree polynomials a frame to a few dozen points
(the tip's robust descent, the layer's robust line, the loop's top, the end angle);
np.polyfit spends ~30-40 us of its ~75 us on each in argument checks around one lstsq.
:func:`polyfit` builds the same scaled Vandermonde matrix and makes the same lstsq call
(and, with ``cov``, the same covariance arithmetic), so it returns the same numbers to the
bit; :func:`polyval` runs the same Horner steps. 1-D float arrays only.
"""
from __future__ import annotations

import warnings

import numpy as np


def polyfit(x: np.ndarray, y: np.ndarray, deg: int, *, cov: bool = False):
    """``np.polyfit(x, y, deg)`` (``cov=True``: ``np.polyfit(x, y, deg, cov=True)``) for 1-D
    float ``x`` and ``y`` of the same length; warns as it does when rank-deficient."""
    order = deg + 1
    lhs = np.vander(x, order)
    scale = np.sqrt((lhs * lhs).sum(axis=0))
    lhs /= scale
    c, resids, rank, _ = np.linalg.lstsq(lhs, y, len(x) * np.finfo(x.dtype).eps)
    c = c / scale
    if rank != order:
        warnings.warn("Polyfit may be poorly conditioned", np.exceptions.RankWarning, stacklevel=2)
    if not cov:
        return c
    if len(x) <= order:
        raise ValueError("the number of data points must exceed order to scale the covariance matrix")
    Vbase = np.linalg.inv(np.dot(lhs.T, lhs))
    Vbase /= np.outer(scale, scale)
    return c, Vbase * (resids / (len(x) - order))


def polyval(c: np.ndarray, x):
    """``np.polyval(c, x)``: the same Horner steps."""
    x = np.asanyarray(x)
    y = np.zeros_like(x)
    for pv in c:
        y = y * x + pv
    return y
