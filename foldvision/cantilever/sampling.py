"""Small numerical helpers shared by the stages: image sampling, the background grid, Otsu,
and polylines (arc length, smoothing, resampling). Pixel coordinates throughout: x = column,
y = row, origin at the centre of pixel (0, 0).
"""
from __future__ import annotations

import math

import cv2
import numpy as np

#: sampling step across the line, px
H_STEP = 0.5


def to_gray(gray) -> np.ndarray:
    """The frame as grey float32; raises ValueError for what is not an image."""
    arr = np.asarray(gray)
    if arr.dtype == np.float32 and arr.ndim == 2:
        if not np.all(np.isfinite(arr)):
            raise ValueError("image holds NaN or infinite values")
        return arr
    from ..io.convert import to_gray_float

    return to_gray_float(arr)


def otsu(values: np.ndarray, bins: int = 256) -> float:
    lo, hi = float(values.min()), float(values.max())
    if not hi > lo:
        return lo
    hist, edges = np.histogram(values, bins=bins, range=(lo, hi))
    centres = 0.5 * (edges[1:] + edges[:-1])
    w0 = np.cumsum(hist).astype(float)
    w1 = w0[-1] - w0
    m0 = np.cumsum(hist * centres)
    mu0 = m0 / np.maximum(w0, 1)
    mu1 = (m0[-1] - m0) / np.maximum(w1, 1)
    between = w0 * w1 * (mu0 - mu1) ** 2
    return float(edges[1:][np.argmax(between[:-1])])


def block_background(img: np.ndarray, block: int) -> np.ndarray:
    """Median of each block x block tile, then a 3 x 3 median over the tiles."""
    h, w = img.shape
    nby, nbx = -(-h // block), -(-w // block)
    pad = cv2.copyMakeBorder(img, 0, nby * block - h, 0, nbx * block - w, cv2.BORDER_REFLECT)
    tiles = pad.reshape(nby, block, nbx, block).transpose(0, 2, 1, 3).reshape(nby, nbx, -1)
    grid = np.median(tiles, axis=2).astype(np.float32)
    if min(nby, nbx) >= 3:
        grid = cv2.medianBlur(grid, 3)
    return grid


def grid_sample(grid: np.ndarray, x: np.ndarray, y: np.ndarray, cell: float) -> np.ndarray:
    """Bilinear sample of a tile grid whose tile (i, j) is centred at ((j + 0.5) cell - 0.5,
    (i + 0.5) cell - 0.5) in image px."""
    gx = ((x + 0.5) / cell - 0.5).astype(np.float32)
    gy = ((y + 0.5) / cell - 0.5).astype(np.float32)
    return cv2.remap(grid, gx, gy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def sample(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear sample of ``img`` at (x, y)."""
    return cv2.remap(img, x.astype(np.float32), y.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


def residual_along(img, grid, cell, polarity, X, Y) -> np.ndarray:
    """``polarity`` * (image - background) sampled at (X, Y)."""
    return polarity * (sample(img, X, Y) - grid_sample(grid, X, Y, cell)).astype(float)


def offsets(half: float) -> np.ndarray:
    """Sample offsets across the line, symmetric about 0 and on the same 0.5 px grid
    everywhere (so windowed sums agree between the stations and the end search)."""
    n = int(math.floor(half / H_STEP + 1e-9))
    return (np.arange(2 * n + 1) - n) * H_STEP


def arc(xy: np.ndarray) -> np.ndarray:
    """Cumulative arc length of a polyline, from 0."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])


def gauss_smooth(xy: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing of a polyline's coordinates along it (odd reflection at the ends)."""
    if sigma <= 0 or len(xy) < 3:
        return xy.copy()
    r = int(math.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    out = np.empty_like(xy)
    for j in range(2):
        # reflect about the end points (odd reflection keeps the ends' tangents)
        v = xy[:, j]
        lo = 2 * v[0] - v[1:r + 1][::-1]
        hi = 2 * v[-1] - v[-r - 1:-1][::-1]
        if len(lo) < r or len(hi) < r:
            return xy.copy()
        out[:, j] = np.convolve(np.concatenate([lo, v, hi]), k, mode="valid")
    return out


def resample(xy: np.ndarray, step: float) -> np.ndarray:
    """The polyline at equal arc-length steps of about ``step``, ends kept."""
    s = arc(xy)
    n = max(int(s[-1] / step) + 1, 2)
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, xy[:, 0]), np.interp(t, s, xy[:, 1])])


def unit_tangents(xy: np.ndarray, sigma: float) -> np.ndarray:
    """Unit tangents of a polyline, from its copy smoothed by ``sigma`` stations."""
    d = np.gradient(gauss_smooth(xy, sigma), axis=0)
    d /= np.hypot(d[:, 0], d[:, 1])[:, None]
    return d
