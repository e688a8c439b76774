"""Sensor noise and quantisation: the last steps of a render.

Kept apart from the geometry so a caller can re-noise one clean render many times
(``add_noise(clean, Noise(...), contrast, rng)``) without redrawing it.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.special import ndtri

from .options import Noise

_TABLE_SIZE = 1 << 16

#: output types: integer types are scaled to their full range; float32 is the linear signal
DTYPES = (np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.float32))


def as_dtype(dtype) -> np.dtype:
    """Validate an output dtype (uint8, uint16 or float32)."""
    try:
        dt = np.dtype(dtype)
    except TypeError:
        dt = None
    if dt not in DTYPES:
        raise ValueError(f"dtype must be one of uint8, uint16, float32, got {dtype!r}")
    return dt


@lru_cache(maxsize=1)
def _normal_table() -> np.ndarray:
    """65536 equiprobable standard-normal quantiles, rescaled to unit variance."""
    z = ndtri((np.arange(_TABLE_SIZE) + 0.5) / _TABLE_SIZE)
    return (z / np.sqrt(np.mean(z * z))).astype(np.float32)


def standard_normal(shape, rng: np.random.Generator) -> np.ndarray:
    """Standard-normal float32 deviates by inverse-CDF lookup from 16 random bits.

    Why not ``rng.standard_normal``: for a megapixel frame the ziggurat took 17 ms here, the
    lookup 5 ms. The price: deviates are capped at +-4.3 sigma (1 pixel in 65 000 would lie
    beyond) and take 65 536 distinct values; mean 0 and variance 1 are exact.
    """
    return _normal_table().take(rng.integers(0, _TABLE_SIZE, shape, dtype=np.uint16))


def add_noise(img: np.ndarray, noise: Noise, contrast: float,
              rng: np.random.Generator) -> np.ndarray:
    """Shot and read noise on a float image in full-scale units; returns a new array.

    Shot noise has variance ``I / full_well`` (Gaussian approximation of Poisson counts);
    read noise has standard deviation ``read_pct / 100 * contrast``.

    Examples
    --------
    >>> import numpy as np
    >>> clean = np.full((40, 60), 0.5, np.float32)
    >>> noisy = add_noise(clean, Noise(full_well=None, read_pct=10.0), 0.4,
    ...                   np.random.default_rng(0))
    >>> round(float(noisy.std()), 2)
    0.04
    """
    out = img.astype(np.float32, copy=True)
    z = standard_normal(out.shape, rng)
    sigma2 = np.float32((noise.read_pct / 100.0 * contrast) ** 2)
    if noise.full_well is not None:
        var = np.maximum(out, 0)
        var *= np.float32(1.0 / noise.full_well)
        var += sigma2
        np.sqrt(var, out=var)
        z *= var
    else:
        z *= np.sqrt(sigma2)
    out += z
    return out


def quantise(img: np.ndarray, dtype) -> np.ndarray:
    """Clip to [0, 1] and scale to the integer type's full range, rounding to nearest
    (float32 passes through unchanged)."""
    dt = as_dtype(dtype)
    if dt == np.float32:
        return img.astype(np.float32, copy=False)
    top = np.float32(np.iinfo(dt).max)
    out = np.multiply(img, top, dtype=np.float32)
    np.clip(out, 0.0, top, out=out)
    out += np.float32(0.5)           # non-negative now, so truncation rounds to nearest
    return out.astype(dt)
