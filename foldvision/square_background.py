"""The background filter of the sheet signal: a grey opening or closing of the frame by a
square wider than the sheet (:func:`square_background`), which removes the sheet and keeps
the light. Used by :func:`foldvision.loop_component.sheet_signal` on every frame and crop; its
cost grows with the square, so wide squares are composed and 8-bit frames are filtered on
their codes (the same image either way, bit for bit)."""
from __future__ import annotations

import cv2
import numpy as np


#: from this width on, the background filter's square is composed rather than handed to
#: cv2.morphologyEx, whose square costs ~2k comparisons a pixel: a 13 px square, then
#: two-point combs that double the width (~13 + 4 log2(k / 13) a pixel). The same minima
#: and maxima, so the same image; measured (CPU, one thread, 800 x 700 float32) 6.1 -> 5.2
#: ms at 51 px and 12.9 -> 7.2 ms at 101 px, slower below ~40 px (the combs' extra passes)
COMPOSED_SQUARE_FROM = 51
#: the same crossing for 8-bit codes (_eight_bit_codes), measured on a 550 x 900 uint8
#: image: morphologyEx 0.77 / 0.99 / 1.55 ms at 37 / 45 / 101 px, composed 0.79 / 0.78 /
#: 0.87 ms
COMPOSED_SQUARE_FROM_8BIT = 45
#: from this width on the 8-bit path (square_background) is taken: below it the codes'
#: conversion and check cost more than the float filter they save (measured on 8-bit
#: noise, 300 x 700 and 550 x 900: float 0.30 / 0.81 ms against 0.32 / 0.83 ms at 13 px,
#: 0.41 / 1.07 against 0.34 / 0.82 ms at 17 px)
EIGHT_BIT_FROM = 15
_FIRST_SQUARE = 13

#: the grey levels of an 8-bit frame as io.to_gray_float makes them (code / 255 in float32)
_LEVELS_8BIT = (np.arange(256, dtype=np.float32) / np.float32(255)).reshape(1, 256)
#: rows of the image tried first (every PROBE_ROWS-th): an image that is not a frame's 8-bit
#: levels (the shrunk frame's area averages, a colour frame's luma) fails there, cheaply
_PROBE_ROWS = 16


def square_background(img: np.ndarray, k: int, *, closing: bool) -> np.ndarray:
    """Grey opening (or closing) of ``img`` by a k x k square (k odd), pixels outside the
    image ignored: cv2.morphologyEx's result with MORPH_RECT, at any width.

    From EIGHT_BIT_FROM px on, an image holding only an 8-bit camera's levels (every
    frame the study renders, any uint8 frame through io.to_gray_float) is filtered on its
    8-bit codes: minima and maxima commute with the strictly increasing map from code to
    level, so the result is the same float32 image, bit for bit, while OpenCV's uint8
    filters move a quarter of the bytes with four times the SIMD lanes (measured on a
    545 x 918 crop of a 38 px band, k = 89: 7.0 -> 1.3 ms for the filter, ~0.7 ms more
    for the codes, their check and the levels back)."""
    codes = _eight_bit_codes(img) if k >= EIGHT_BIT_FROM else None
    if codes is not None:
        return cv2.LUT(_square_opening(codes, k, closing, COMPOSED_SQUARE_FROM_8BIT), _LEVELS_8BIT)
    return _square_opening(img, k, closing, COMPOSED_SQUARE_FROM)


def _eight_bit_codes(img: np.ndarray) -> np.ndarray | None:
    """The uint8 codes of a float32 image whose every pixel is exactly one of
    _LEVELS_8BIT, or None (any other value, NaN included, fails the check)."""
    if img.dtype != np.float32 or img.ndim != 2 or img.size == 0:
        return None
    probe = img[::_PROBE_ROWS]
    if not _levels_of(cv2.convertScaleAbs(probe, alpha=255.0), probe):
        return None
    codes = cv2.convertScaleAbs(img, alpha=255.0)     # round(255 x), saturated to 0..255
    return codes if _levels_of(codes, img) else None


def _levels_of(codes: np.ndarray, img: np.ndarray) -> bool:
    """Whether ``codes`` are the 8-bit levels of ``img``, pixel for pixel (NaN compares
    unequal to every level)."""
    return cv2.countNonZero(cv2.compare(cv2.LUT(codes, _LEVELS_8BIT), img, cv2.CMP_NE)) == 0


def _square_opening(img: np.ndarray, k: int, closing: bool, composed_from: int) -> np.ndarray:
    if k < composed_from:
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
        return cv2.morphologyEx(img, cv2.MORPH_CLOSE if closing else cv2.MORPH_OPEN, kernel)
    first, second = (cv2.dilate, cv2.erode) if closing else (cv2.erode, cv2.dilate)
    return _square_filter(_square_filter(img, k, first), k, second)


def _square_filter(img: np.ndarray, k: int, op) -> np.ndarray:
    """cv2.erode / cv2.dilate by a centred k x k square, outside pixels ignored: the image
    padded by k // 2 with the operation's neutral value, then every window anchored at its
    first pixel (so that each kept pixel's window lies inside the padded image)."""
    h = k // 2
    if img.dtype == np.uint8:
        neutral = 255.0 if op is cv2.erode else 0.0
    else:
        neutral = np.inf if op is cv2.erode else -np.inf
    p = cv2.copyMakeBorder(img, h, h, h, h, cv2.BORDER_CONSTANT, value=float(neutral))
    m = min(_FIRST_SQUARE, k)
    p = op(p, np.ones((m, m), np.uint8), anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)
    w = m
    while w < k:
        # a comb of two points s apart widens a run of w to w + s
        s = min(w, k - w)
        comb = np.zeros((1, s + 1), np.uint8)
        comb[0, 0] = comb[0, -1] = 1
        p = op(p, comb, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)
        p = op(p, comb.T, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)
        w += s
    return p[: img.shape[0], : img.shape[1]]
