"""The pixel grid's share in a band's edge: each crossing's error from the edge's phase.

The edge tracker (:mod:`foldvision.band_edge`) puts each column's edge at the half-level
crossing of the profile interpolated linearly between pixel values. For a blurred step
integrated over its pixels that crossing is off the true edge by an amount that depends on
where the edge falls between two pixel centres (its phase): zero at a centre and half-way,
rms 0.031 px over phase at a PSF sigma of 0.5 px, 0.010 px at 1 px (:func:`crossing_bias_rms`,
computed exactly below; ``tests/test_band_phase.py`` reads it with the tracker itself).
Up a rising edge the phase turns over every pixel of height and the error averages out;
along the flat layer it turns only as fast as the layer is tilted against the pixel rows,
so a layer within a degree of the rows is read at nearly one phase, its level off by that
much, and the early rise with it. The cubic rise turns a level error into several times
that much contact, and the shape parameters trade with it too: on the study's case 137
(PSF 0.5 px, tilt -0.4 deg, true table line) the contact moved from -0.59 px to +0.02 px
of the truth with the errors taken out.

The error is a known function of the edge's row and the blur, so :func:`phase_corrected`
takes it out of each column (nothing is fitted to any frame).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.special import erf

from .band_edge import gradient_1d


def _pixel_step(x: np.ndarray, sigma: float) -> np.ndarray:
    """A unit step (1 below x = 0) blurred by a Gaussian of ``sigma`` and integrated over
    the pixel [x - 1/2, x + 1/2]: the antiderivative of erfc, differenced."""
    a = np.sqrt(2.0) * sigma

    def prim(y):          # integral of (1 - erf(y / a)) / 2 dy
        return 0.5 * (y - y * erf(y / a) - a / np.sqrt(np.pi) * np.exp(-(y / a) ** 2))

    return prim(x + 0.5) - prim(x - 0.5)


@lru_cache(maxsize=64)
def _bias_rms(sigma_centi: int) -> float:
    sigma = max(sigma_centi / 100.0, 0.05)
    errs = []
    for ph in np.arange(40) / 40.0:
        xs = np.arange(-8, 9) - ph                     # pixel centres, relative to the edge
        p = _pixel_step(xs, sigma)
        k = int(np.flatnonzero((p[:-1] >= 0.5) & (p[1:] < 0.5))[0])
        errs.append(xs[k] + (p[k] - 0.5) / (p[k] - p[k + 1]) - 0.0)
    return float(np.sqrt(np.mean(np.square(errs))))


def crossing_bias_rms(blur_px: float) -> float:
    """RMS over the edge's phase of the linear-interpolation half-level crossing's error
    (px) for a step blurred by ``blur_px`` (the PSF's sigma) and integrated over pixels."""
    return _bias_rms(int(round(100.0 * float(blur_px))))


def crossing_error(edge_rows: np.ndarray, sigma: np.ndarray | float) -> np.ndarray:
    """The linearly interpolated half-level crossing's error (rows; crossing minus edge) in a
    pixel column whose edge (band below, background above) lies at ``edge_rows``, for a
    step blurred by ``sigma`` and integrated over the pixels (vectorised)."""
    y = np.asarray(edge_rows, float)
    sg = np.maximum(np.asarray(sigma, float), 0.05)
    # the profile falls monotonically through one half at the edge itself: the crossing
    # lies between the pixel centre at or above the edge and the next one below it
    above = np.floor(y)
    pa, pb = _pixel_step(y - above, sg), _pixel_step(y - above - 1.0, sg)
    return above + 1.0 - (pb - 0.5) / (pb - pa) - y


def phase_corrected(table, u: np.ndarray, v: np.ndarray, blur_px: float) -> np.ndarray:
    """The upper edge's heights ``v`` (above ``table``'s line at ``u``, read by
    :func:`foldvision.band_edge.track_upper_edge`) with each column's phase error taken
    out. The tracker samples bilinearly at the point (x, y): the profile it reads is the
    blend (1 - a, a) of the two pixel columns x0 = floor(x) and x0 + 1, whose edges lie at
    y + (x0 - x) m and y + (x0 + 1 - x) m (m the edge's slope in the image), and within a
    column a sloped edge is also spread over |m| rows by the pixel's width (added to the
    blur as a box's variance m^2 / 12). A row error e is a height error -e cos(tilt)."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    if u.size < 5 or not np.isfinite(blur_px):
        return v
    xy = table.point(u, v)
    x, y = xy[:, 0], xy[:, 1]
    order = np.argsort(x)
    m = np.empty_like(x)
    m[order] = gradient_1d(y[order], x[order])        # (np.gradient's numbers)
    m = np.convolve(np.pad(m, 2, mode="edge"), np.ones(5) / 5.0, mode="valid")   # the local slope
    # the table's blur is the edges' sigma in the frame, the pixel's width (variance 1/12)
    # included; the crossing model integrates over the pixel itself
    psf2 = max(float(blur_px) ** 2 - 1.0 / 12.0, 0.05**2)
    sigma = np.sqrt(psf2 + m * m / 12.0)
    x0 = np.floor(x)
    a = x - x0
    e = (1.0 - a) * crossing_error(y + (x0 - x) * m, sigma) + a * crossing_error(y + (x0 + 1.0 - x) * m, sigma)
    return v + e / np.hypot(1.0, table.slope)
