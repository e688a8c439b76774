"""Analytic pixel coverage of a straight band and of a straight edge.

A pixel's value is the integral over its unit square of the scene blurred by a Gaussian
optical PSF. For a scene that varies only along one unit direction n (a straight band, a
half-plane), integrating over the square is the same as convolving, along n, with the density
of ``n . p`` for p uniform in the square: a box of width ``|n_x|`` convolved with a box of
width ``|n_y|``. So the pixel value is a 1-D convolution, exactly:

    band:  coverage(d) = [B_t * box_a * box_b * G_sigma](d)
    edge:  coverage(u) = [H   * box_a * box_b * G_sigma](u)

with B_t the indicator of |d| < t/2, H the unit step, a = |n_x|, b = |n_y|. Writing K for the
second antiderivative of the blurred step ``H * G_sigma``, each box is a divided difference,
and the whole is a sum of eight (band) or four (edge) values of K divided by a*b.

Why not the Gaussian stand-in ``Phi((t/2 - d)/s) - Phi((-t/2 - d)/s)``, s^2 = sigma^2 + 1/12?
Without optical blur it is visibly wrong on the pixel grid: a 0.5 px line's integrated
darkness swings by +-25 % with its sub-pixel position and a 1 px line's centroid by 0.06 px
(the box's Fourier transform vanishes at the sampling frequency, the Gaussian's does not).
The exact box keeps both exact for any straight band at any angle, at 4x the special-function
cost, which is still a few ms per frame. The remaining approximation is the local one: a
curved band is treated, pixel by pixel, as the straight band tangent to the nearest segment
(error of order sigma^2 * curvature, well under 0.01 px for radii above ~10 px).
"""
from __future__ import annotations

import numpy as np
from scipy.special import ndtr

_INV_SQRT_2PI = 1.0 / np.sqrt(2.0 * np.pi)

#: the smaller box width is clamped to this: it adds a variance of MIN_BOX^2 / 12 (1e-9 px^2)
#: and keeps the divided difference away from 0 / 0 for axis-aligned bands.
MIN_BOX = 1e-4


def ramp2(u: np.ndarray, sigma: float) -> np.ndarray:
    """Second antiderivative of the blurred unit step, ``K'' = H * G_sigma``.

    ``K(u) = sigma^2 Phi3(u / sigma)`` with ``Phi3(x) = ((x^2 + 1) Phi(x) + x phi(x)) / 2``;
    for ``sigma == 0`` it is ``max(u, 0)^2 / 2``.
    """
    u = np.asarray(u, dtype=float)
    if sigma == 0.0:
        up = np.maximum(u, 0.0)
        return 0.5 * up * up
    x = u / sigma
    phi = np.exp(-0.5 * x * x) * _INV_SQRT_2PI
    return (0.5 * sigma * sigma) * ((x * x + 1.0) * ndtr(x) + x * phi)


def box_widths(tx: np.ndarray, ty: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Widths of the pixel square projected on a line's normal, from its unit tangent.

    The normal is (-ty, tx), so the widths are |ty| and |tx|; the coverage formulas are
    symmetric in the two, so the same pair serves for the along-line direction.
    """
    return np.maximum(np.abs(ty), MIN_BOX), np.maximum(np.abs(tx), MIN_BOX)


def _boxed(f, u, a, b):
    """Apply box_a * box_b to a function whose second antiderivative is ``f``."""
    p = 0.5 * (a + b)
    m = 0.5 * (a - b)
    return (f(u + p) + f(u - p) - f(u + m) - f(u - m)) / (a * b)


def band_coverage(d, thickness: float, a, b, sigma: float) -> np.ndarray:
    """Fraction of a pixel covered by a straight band, blurred by the PSF.

    Parameters
    ----------
    d : array_like
        Distance of the pixel centre from the band's centreline, px.
    thickness : float
        Band width t, px.
    a, b : array_like
        Pixel widths projected on the band normal (:func:`box_widths`).
    sigma : float
        Gaussian PSF standard deviation, px (0 for none).

    Examples
    --------
    >>> import numpy as np
    >>> rows = np.arange(-5, 6) - 0.3          # a horizontal 2 px band at y = 0.3
    >>> c = band_coverage(np.abs(rows), 2.0, 1e-4, 1.0, 0.0)
    >>> round(float(c.sum()), 9), round(float((np.arange(-5, 6) * c).sum() / c.sum()), 9)
    (2.0, 0.3)
    """
    h = 0.5 * thickness

    def f(u):
        return ramp2(u + h, sigma) - ramp2(u - h, sigma)

    return _boxed(f, np.asarray(d, dtype=float), a, b)


def edge_coverage(u, a, b, sigma: float) -> np.ndarray:
    """Fraction of a pixel covered by a half-plane, ``u`` = signed distance into it (px)."""
    return _boxed(lambda v: ramp2(v, sigma), np.asarray(u, dtype=float), a, b)


def support(thickness: float, sigma: float) -> float:
    """Distance beyond which :func:`band_coverage` is below 3e-7 (exactly 0 if sigma == 0)."""
    # sqrt(2)/2 is the largest half-width of the projected pixel; 5 sigma puts the Gaussian
    # tail under 3e-7, a fiftieth of one 16-bit grey level (1.5e-5).
    return 0.5 * thickness + 0.5 * np.sqrt(2.0) + 5.0 * sigma
