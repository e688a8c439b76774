"""The sheet's signal and the loop's connected component in it, above the lower layer.

* :func:`sheet_signal`: the frame minus its local background (a grey closing or opening
  wider than the sheet, :mod:`foldvision.square_background`), polarity-corrected, with
  its noise;
* the height above the table line of pixels (:func:`_height_grid`, :class:`_HeightsAt`,
  :func:`_above`: one float32 expression, so that each gives the others' numbers);
* :func:`_loop_component`: the thresholded signal's component that is the loop.

Split out of :mod:`foldvision.centerline` (635 lines), which finds the region and orders
and refines the points; the names stay importable from there.
"""
from __future__ import annotations

import cv2
import numpy as np

from .kernels import Table
from .square_background import square_background

def sheet_signal(gray: np.ndarray, table: Table, *,
                 exclude: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Polarity-corrected sheet signal: the image minus its local background (a grey
    closing or opening wider than the sheet removes the sheet and keeps the light).

    The noise is a robust sigma of the signal on a sparse grid; ``exclude`` (a boolean
    image, True on the sheet) keeps the sheet's own pixels out of it when the image is a
    small region around the sheet, where they are no longer a negligible fraction.
    """
    k = _background_kernel(table)
    if table.polarity < 0:
        sig = square_background(gray, k, closing=True) - gray
    else:
        sig = gray - square_background(gray, k, closing=False)
    sub = sig[::5, ::5]
    if exclude is not None:
        free = ~exclude[::5, ::5]
        if free.sum() >= 50:
            sub = sub[free]
    sub = np.asarray(sub, float).ravel()
    noise = 1.4826 * _quantile(np.abs(sub - _quantile(sub, 0.5)), 0.5) + 1e-6
    return sig, noise


def _background_kernel(table: Table) -> int:
    return int(2 * np.ceil(table.thickness_px + 4 * table.blur_px) + 5) | 1


def _height_grid(table: Table, shape: tuple[int, int], rows: slice = slice(None),
                 cols: slice = slice(None)) -> np.ndarray:
    """Height above the table line of every pixel centre (float32, by broadcasting); of
    the rows and columns ``rows``, ``cols`` of the image only, the same numbers as the
    whole grid's there."""
    r = np.arange(shape[0], dtype=np.float32)[rows][:, None]
    c = np.arange(shape[1], dtype=np.float32)[cols][None, :]
    return _heights(table, r, c)


def _heights(table: Table, r: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Height above the table line at float32 rows ``r`` and columns ``c`` (broadcast): the
    one expression the grid, its point reads (:class:`_HeightsAt`) and :func:`_above` share,
    so that they give the same float32 numbers."""
    return ((np.float32(table.row0) + np.float32(table.slope) * c - r)
            / np.float32(np.hypot(1.0, table.slope)))


class _HeightsAt:
    """The height grid's numbers (:func:`_height_grid`) at the pixels an index picks,
    computed at those pixels only: ``self[ys, xs]`` is the grid's value at row
    ``row0 + step ys``, column ``col0 + step xs`` (the same float32 operations on the same
    operands). The skeleton reads heights only at its end points, a few of a box's
    thousands of pixels."""

    def __init__(self, table: Table, row0: int = 0, col0: int = 0, step: int = 1):
        self.table, self.row0, self.col0, self.step = table, int(row0), int(col0), int(step)

    def __getitem__(self, index):
        ys, xs = index
        r = (self.row0 + self.step * np.asarray(ys)).astype(np.float32)
        c = (self.col0 + self.step * np.asarray(xs)).astype(np.float32)
        return _heights(self.table, r, c)


def _above(table: Table, shape: tuple[int, int], cut: float) -> np.ndarray:
    """``_height_grid(table, shape) > cut`` without the grid: in each column the height
    falls with the row (float32 rounding is monotone, so it never rises), so the mask is
    the rows above one per column, found by evaluating the grid's own expression on the
    few rows around the line's estimate there (the whole grid where those rows do not
    hold the change, which exact arithmetic puts within a hundredth of a row)."""
    h, w = shape
    hyp = float(np.hypot(1.0, table.slope))
    col = np.arange(w, dtype=np.float64)
    # the first row at or below the cut, column by column, in exact arithmetic
    est = np.floor(table.row0 + table.slope * col - cut * hyp) + 1.0
    spare = 3
    r = np.clip(est[None, :] + np.arange(-spare, spare + 1)[:, None], 0, h - 1).astype(np.intp)
    c = np.broadcast_to(np.arange(w), r.shape)
    hgt = _heights(table, r.astype(np.float32), c.astype(np.float32))
    up = hgt > cut
    # the change lies inside the rows tried unless they reach past the image on that side
    inside = ((~up[-1]) | (r[-1] == h - 1)) & (up[0] | (r[0] == 0))
    if not inside.all():
        return _height_grid(table, shape) > cut
    # rows above: every row before the first one tried that is not up (none: all tried up)
    first_down = np.where(up.all(axis=0), r[-1] + 1, r[np.argmin(up, axis=0), np.arange(w)])
    first_down = np.where(up[0], first_down, r[0])
    # (a broadcast comparison of int16 costs a fifth of int64's: 0.07 against 0.38 ms on
    # a 545 x 918 crop)
    kind = np.int16 if h < 2**15 - 1 else np.int64
    return np.arange(h, dtype=kind)[:, None] < first_down.astype(kind)[None, :]


def _quantile(x: np.ndarray, q: float) -> float:
    """np.quantile's default (linear) estimate by a partial sort: the same number, without
    its full sort and call overhead on the ~10^4 pixels of a frame."""
    pos = q * (x.size - 1)
    i = int(np.floor(pos))
    j = min(i + 1, x.size - 1)
    # one order statistic partitioned, the next one the least of those above it: numpy's
    # partition with two kth runs ~5-7 times longer than with one (measured on 3-27 x 10^3
    # float64 values: 0.02-0.29 ms against 0.007-0.04 ms). NaNs sort last, so the least
    # above the i-th is NaN whenever any NaN lies above it, while the (i+1)-th order
    # statistic is NaN only if no number does: that rare case takes the two-kth partition
    part = np.partition(x, i)
    lo = part[i]
    hi = part[i + 1:].min() if j > i else lo
    if hi != hi:
        hi = np.partition(x, (i, j))[j]
    return float(lo + (pos - i) * (hi - lo))


#: the largest fraction of the pixels above the cut that the loop's weak mask may hold:
#: three quarters of the 8-connected site-percolation density (0.407), so that noise
#: pixels over the floor make specks and a fuzz along the sheet, not one spanning cluster
WEAK_DENSITY_MAX = 0.3


def _loop_component(sig: np.ndarray, noise: float, height: np.ndarray | None, table: Table,
                    *, with_floor: bool = False, with_strong: bool = False):
    """The loop's connected component in the thresholded signal: the one with most strong
    pixels that reaches down to the layer. Returns (labels, index, its box as x, y, width,
    height) or a reason. ``height``: the image's _height_grid, or None to leave it
    unbuilt (the same masks from :func:`_above` and the grid's rows near the cut).
    ``with_floor`` adds a fourth value: the weak mask's floor (its pixels are sig > floor);
    ``with_strong`` a last one: the strong pixels' level (theirs are sig > it)."""
    t, sg = table.thickness_px, table.blur_px
    cut = t + 2.5 * sg + 1.0          # above this the loop is clear of the lower layer
    above = _above(table, sig.shape, cut) if height is None else height > cut
    # the rows wholly below the cut (a crop reaches t + its margin below the table line:
    # a third of a band's crop) hold no pixel of any mask here, so the masks, counts and
    # labels are made on the rows above them only: the same pixels in the same order, and
    # the same labels (a raster scan meets no pixel past them). The bound (the cut's
    # lowest row, two to spare) is checked on the mask, and dropped if it fails
    h_rows = _rows_between(table, sig.shape, cut, cut)[1]
    if h_rows < sig.shape[0] and above[h_rows:].any():
        h_rows = sig.shape[0]
    full_shape = sig.shape
    sig, above = sig[:h_rows], above[:h_rows]
    vals = sig[above & (sig > 6 * noise)]
    if vals.size == 0:
        return "no_sheet: nothing above the lower layer stands out of the noise"
    peak = _quantile(vals, 0.9)
    strong_level = max(0.5 * peak, 6 * noise)
    hi = (sig > strong_level) & above
    lo = (sig > max(0.25 * peak, 3 * noise)) & above
    # a grey opening or closing runs along the noise's extremes, so the bare background's
    # signal sits ~2-3 sigmas off zero and a faint sheet's 3-sigma floor keeps up to a
    # third of the bare pixels; past ~0.41 (8-connected site percolation) they form one
    # component over the whole frame, which the skeleton then thins pixel by pixel. The
    # floor is raised where the weak mask would pass WEAK_DENSITY_MAX of the pixels
    floor = max(0.25 * peak, 3 * noise)
    n_above = np.count_nonzero(above)
    if np.count_nonzero(lo) > WEAK_DENSITY_MAX * n_above:
        floor = _quantile(sig[above], 1.0 - WEAK_DENSITY_MAX)
        lo = (sig > floor) & above
    # Grana's block-based labelling, the same labels as the default algorithm; no per-label
    # statistics (a noisy frame has thousands of specks), only the loop's box, below. The
    # labels are written into the first rows of the image's label array (zero below)
    lab_image = np.zeros(full_shape, np.int32)
    n, lab = cv2.connectedComponentsWithAlgorithm(lo.view(np.uint8), 8, cv2.CV_32S, cv2.CCL_GRANA,
                                                  labels=lab_image[:h_rows])
    if n <= 1:
        return "no_sheet: no component above the lower layer"
    strong = np.bincount(lab[hi], minlength=n)
    strong[0] = 0
    reach = np.zeros(n, bool)
    # the band just above the cut, where a component reaches down to the layer: only the
    # rows it crosses are looked at (the height grid is a plane in row and column)
    top = cut + 3 * sg + 3
    r0, r1 = _rows_between(table, full_shape, cut, top)
    r1 = max(r0, min(r1, h_rows))
    near = _height_grid(table, full_shape, rows=slice(r0, r1)) if height is None else height[r0:r1]
    reach[lab[r0:r1][lo[r0:r1] & (near <= top)]] = True
    score = np.where(reach, strong, 0)
    k = int(np.argmax(score))
    if score[k] < 20:
        return "no_sheet: no sheet-like component reaches the lower layer"
    box = _box(lab == k)
    if not np.shares_memory(lab, lab_image):     # (OpenCV wrote a fresh array after all)
        lab_image[:h_rows] = lab
    out = (lab_image, k, box) + ((floor,) if with_floor else ())
    return out + (strong_level,) if with_strong else out


def _rows_between(table: Table, shape: tuple[int, int], lo: float, hi: float) -> tuple[int, int]:
    """Rows of an image of ``shape`` holding every pixel whose height above the table line
    lies in (lo, hi], with two rows to spare for the height grid's float32 rounding."""
    hyp = float(np.hypot(1.0, table.slope))
    edge = table.row0 + table.slope * np.array([0.0, shape[1] - 1.0])
    r0 = int(np.floor(edge.min() - hi * hyp)) - 2
    r1 = int(np.ceil(edge.max() - lo * hyp)) + 3
    return min(max(r0, 0), shape[0]), min(max(r1, 0), shape[0])


def _box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """Left column, top row, width and height of a mask's bounding box (as OpenCV's stats)."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return int(cols[0]), int(rows[0]), int(cols[-1] - cols[0] + 1), int(rows[-1] - rows[0] + 1)
