"""What the part of the frame above the table says about the sheet: its polarity, a rough
width, and its cross-section signal (used by :func:`foldvision.segment.find_table`).
Half resolution: only signs, a rough width and an integral are needed.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .skeleton import thin


@dataclass(frozen=True)
class SheetAbove:
    """What the part of the frame above the table says about the sheet (half resolution)."""

    polarity: int          # +1 brighter, -1 darker than the background
    width: float           # rough thickness, px: twice the median distance to the mask's edge
    mass_per_px: float     # integrated signal across the loop per px of its length (grey x px)
    loop_span: tuple = (np.nan, np.nan)   # first and last column of the loop (full resolution)
    layer_side: int = 0    # -1: the lower layer runs to the left of the loop, +1 right, 0 unknown


def sheet_above_table(gray: np.ndarray, above_row, *, with_mass: bool = True) -> SheetAbove:
    """Polarity, a rough width and the cross-section signal of the sheet where it is an
    isolated band, above the table.

    The background comes from normalised convolution with the table masked out (a plain
    blur would drag the table's level into the background just above it); the polarity is
    the sign of the large residuals; the width twice the median distance-transform value
    along the mask's ridge. The cross-section signal is the residual summed over the
    loop's component (grown to take in the blurred flanks) over the length of its
    skeleton: divided by the sheet's contrast it gives the thickness even where the sheet
    is thinner than its blur and no profile width can (see :func:`find_table`).
    """
    h, w = gray.shape
    f = 2
    small = cv2.resize(gray, (w // f, h // f), interpolation=cv2.INTER_AREA)
    rows = np.arange(small.shape[0])[:, None]
    above = np.asarray(above_row)[:: f][: small.shape[1]] / f
    # everything is read on rows 8 px clear of the row given: that row is a first guess,
    # a few px off (a dark sheet on a dark table: 2.8 px low; the coarse edge vote can
    # sit on a thick band's lower edge), and the layer's and the table's edge, a strip of
    # the full contrast all along the frame, then either sets the mask's threshold over
    # the loop's faint blurred signal (no loop found) or, through the background's blur,
    # leaves a halo of the opposite sign that decides the polarity
    above = above - 4
    region = rows < above[None, :]
    res = small - _masked_background(small, region)
    r = res[region]
    if r.size < 100:
        return SheetAbove(-1, 2.0, np.nan)
    sub = r[::7]
    mad = 1.4826 * np.median(np.abs(sub - np.median(sub))) + 1e-6
    strong = np.abs(r) > 5 * mad
    polarity = 1 if np.sum(r[strong]) > 0 else -1
    res = np.where(region, polarity * res, 0.0)
    hits = res[res > 5 * mad]
    if hits.size < 10:
        return SheetAbove(polarity, 2.0, np.nan)
    mask = (res > 0.5 * np.quantile(hits, 0.9)).astype(np.uint8)
    dt = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
    ridge = (dt >= cv2.dilate(dt, np.ones((3, 3), np.uint8))) & (dt > 0)
    width = float(max(1.0, 2.0 * f * np.median(dt[ridge])))
    if not with_mass:
        return SheetAbove(polarity, width, np.nan)
    # the cross-section signal needs a background that the sheet itself did not raise
    free = region & ~cv2.dilate(mask, np.ones((7, 7), np.uint8)).astype(bool)
    res2 = np.where(region, polarity * (small - _masked_background(small, free)), 0.0)
    mass, span, side = _mass_per_length(res2, mask, region, f, above, width / f)
    return SheetAbove(polarity, width, mass, span, side)


def _masked_background(img: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Normalised convolution (Gaussian, 12 px) of ``img`` over the pixels ``valid``.
    The background is smooth on that scale: blurred at a quarter of the resolution and
    brought back up, 16 times cheaper than the same blur here."""
    q = 4
    qs = (max(1, img.shape[1] // q), max(1, img.shape[0] // q))
    m = valid.astype(np.float32)
    num = cv2.GaussianBlur(cv2.resize(img * m, qs, interpolation=cv2.INTER_AREA), (0, 0), 12.0 / q)
    den = cv2.GaussianBlur(cv2.resize(m, qs, interpolation=cv2.INTER_AREA), (0, 0), 12.0 / q)
    return cv2.resize(num / np.maximum(den, 1e-3), (img.shape[1], img.shape[0]),
                      interpolation=cv2.INTER_LINEAR)


def _layer_side(comp: np.ndarray, x0: int, base: np.ndarray, thickness: float = 0.0) -> int:
    """Which side of the loop the lower layer runs to: -1 left, +1 right, 0 unclear.

    The fold's bulb, at the lift-off, is the loop's tallest part (it rises to H); the free
    end comes down onto the lower layer, so the loop is low at the layer's end of its span.
    Compared: the loop's greatest height over the outer quarter of its span at each end
    (``comp`` the loop's pixels in a crop starting at column ``x0``, ``base`` the row of
    the table line per column of the frame, both at half resolution). A 2:1 ratio or
    nothing is decided (a sheet rising straight up, as in an unfolding clip, is not a fold).

    The heights are of the loop's lower face: its top less the sheet's ``thickness`` (half
    resolution). The free end resting on the layer has its top a thickness up, and so does
    the bulb: a sheet as thick as a fair part of H reads both ends tall (a 36 px sheet on a
    640 px frame, H 91 px: 27 and 50 half-res px, undecided; its lower face 10 and 33).
    Taking the same amount off both ends never turns a 2:1 ratio round, so a side read on
    the top's heights stays."""
    rr, cc = np.nonzero(comp)
    if cc.size < 20:
        return 0
    height = np.zeros(comp.shape[1])
    np.maximum.at(height, cc, base[np.clip(cc + x0, 0, base.size - 1)] - rr)
    cols = np.flatnonzero(height > 0)
    first, last = cols[0], cols[-1]
    q = max(1, (last - first) // 4)
    left, right = (max(float(height[sl].max()) - thickness, 0.0)
                   for sl in (slice(first, first + q + 1), slice(last - q, last + 1)))
    if left > 2.0 * right:
        return +1
    if right > 2.0 * left:
        return -1
    return 0


def _mass_per_length(res, mask, region, f, base, thickness=0.0):
    """Residual summed over the largest component of ``mask`` (grown by 3 px) per px of
    its skeleton's length, in full-resolution units (NaN when there is no clear loop), the
    component's first and last column (full resolution) and the layer's side
    (:func:`_layer_side`; ``base`` the table line's row per column, ``thickness`` the
    sheet's rough width, both half resolution).

    A thin sheet's loop is a one-pixel line at half resolution, which the noise can break
    into pieces a pixel apart (a 0.53 px sheet under 1.2 px of blur at 4.8% noise: 39
    pieces, the largest a 90 px stretch of its bulb, from which no side can be read). Where
    the largest piece gives no side, the pieces are joined across one-pixel gaps
    (components of the mask grown by a pixel; a closing does not bridge a gap in a line
    one pixel wide) and the largest taken again: its own pixels give the signal and the
    length (the gaps, a few percent, are left out of both). A loop whose side is read in
    one piece is left as it is."""
    first = _largest(res, mask, region, f, base, mask, thickness)
    if first[2] != 0:
        return first
    joined = _largest(res, mask, region, f, base, cv2.dilate(mask, np.ones((3, 3), np.uint8)),
                      thickness)
    return joined if joined[2] != 0 else first


def _largest(res, mask, region, f, base, links, thickness=0.0):
    """:func:`_mass_per_length` on the largest component of ``links`` (the mask, or the
    mask grown to join its pieces), counted in the mask's own pixels."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats(links, connectivity=8)
    if n <= 1:
        return np.nan, (np.nan, np.nan), 0
    lab = np.where(mask > 0, lab, 0)
    area = np.bincount(lab.ravel(), minlength=n)
    k = 1 + int(np.argmax(area[1:]))
    x0, y0, bw, bh = stats[k, :4]
    g = 4
    sl = (slice(max(0, y0 - g), y0 + bh + g), slice(max(0, x0 - g), x0 + bw + g))
    comp = (lab[sl] == k).astype(np.uint8)
    cc = np.flatnonzero(comp.any(axis=0)) + sl[1].start
    # rows of the crop are frame rows minus the crop's first row
    side = _layer_side(comp, sl[1].start, np.asarray(base, float) - sl[0].start, thickness)
    span = (float(f * cc[0]), float(f * cc[-1] + f - 1))
    grown = cv2.dilate(comp, np.ones((7, 7), np.uint8)).astype(bool) & region[sl]
    skel = thin(comp.astype(bool)).astype(np.uint8)
    # skeleton length: 4-neighbour links count 1, diagonal links sqrt(2), except where a
    # diagonal closes an L of two 4-links (the same step counted twice)
    right = skel[:, :-1] & skel[:, 1:]
    down = skel[:-1, :] & skel[1:, :]
    d1 = skel[:-1, :-1] & skel[1:, 1:]
    d2 = skel[:-1, 1:] & skel[1:, :-1]
    corner1 = d1 & (skel[:-1, 1:] | skel[1:, :-1])
    corner2 = d2 & (skel[:-1, :-1] | skel[1:, 1:])
    length = (right.sum() + down.sum()
              + np.sqrt(2.0) * ((d1 & ~corner1).sum() + (d2 & ~corner2).sum()))
    if length < 20:
        return np.nan, span, side
    return float(f * np.sum(res[sl][grown]) / length), span, side
