"""Frame + substrate -> the loop's ordered, sub-pixel centreline (pixels in, pixels out).

Order and position are found separately, because they need different things:

* order (which pixel follows which, where the ends are) comes from a coarse mask of the
  sheet above the lower layer, thinned to a skeleton; the skeleton's longest foot-to-foot
  path is the loop, so loose fibres and dust, which only ever make side branches or
  separate specks, never enter it;
* position comes from the intensity profile across the sheet (:mod:`foldvision.ridge`,
  with its repairs next to fibres): each point moves to the centroid of the
  background-subtracted profile along its normal, then (``ridge``) to the
  mode of that profile under a Gaussian weight as wide as the blurred sheet. Both are
  exact for any symmetric profile, from a sub-pixel ridge to a 40 px band, which is why
  no binary skeleton or edge pair is used for it. Arc length then comes from a smoother
  (Whittaker-Henderson, :mod:`foldvision.smoothing`) through the refined points, never
  from counting pixels.

Only a region around the loop is worked on at full resolution: the loop is found first on
the frame shrunk 4 times and followed there down along the layer as low as the
full-resolution loop reaches (:func:`_reach_along_layer`; of the study's 200 frames 28
were traced twice without it, 7 with it, 5 once only the loop itself, not its component's
noise fuzz, counts as reaching the region's edge: :func:`_clear_of`); where the loop still
reaches the region's edge, the region is widened on that side (first by twice what a
point's reading reaches, then to the frame's edge), and the whole frame is used only if
the loop is not found in it. Its figures (RMS to the exact centreline by thickness, time by
stage) are in the README's ``foldvision bench vision`` section, with the commands that make
them.

Near the lower layer the sheet's profile merges with the layer's, so points there are left
to the contact models of :mod:`foldvision.measure`.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
from scipy.interpolate import make_smoothing_spline

from .kernels import Table
from .fastmedian import median
from .skeleton import skeleton_path, thin_pixels
from .ridge import drop_strays, extend_feet, refine_along_normals
from .smoothing import smooth_curve
# the signal, heights and component (split out; the names stay importable from here)
from .loop_component import (WEAK_DENSITY_MAX, _above, _background_kernel, _box,  # noqa: F401
                             _height_grid, _heights, _HeightsAt, _loop_component, _quantile,
                             _rows_between, sheet_signal)


@dataclass(frozen=True)
class LoopTrace:
    """The loop above the lower layer: refined centreline points in frame order."""

    xy: np.ndarray          # (n, 2) x, y sub-pixel, ordered from one foot to the other
    residual: np.ndarray    # the sheet signal image used (polarity-corrected, background removed)
    cut_height: float       # points below this height above the table line were not refined
    noise: float            # noise of the signal image (robust sigma)
    origin: tuple = (0, 0)  # frame column, row of the residual's pixel (0, 0) (a crop)



def shifted_table(table: Table, x0: float, y0: float) -> Table:
    """The same line in the coordinates of a crop whose pixel (0, 0) is (x0, y0)."""
    return replace(table, row0=table.row0 + table.slope * x0 - y0)


def scaled_table(table: Table, factor: int) -> Table:
    """The same line in a frame shrunk by ``factor`` (area average: pixel i of the small
    frame is the mean of pixels f i .. f i + f - 1, centred on f i + (f - 1) / 2). The box
    average adds about f / sqrt(12) px of blur."""
    c = 0.5 * (factor - 1)
    return replace(table, row0=(table.row0 + table.slope * c - c) / factor,
                   thickness_px=table.thickness_px / factor,
                   blur_px=float(np.hypot(table.blur_px / factor, 1.0 / np.sqrt(12.0))))


def sheet_roi(gray: np.ndarray, table: Table, *, factor: int = 4, with_path: bool = False,
              with_mask: bool = False):
    """A region around the loop, found on the frame shrunk ``factor`` times.

    Returns ((row slice, column slice), sheet mask of the crop) or None when the shrunk
    frame shows no loop (the caller then works on the whole frame). The region holds the
    shrunk loop followed down along the layer (:func:`_reach_along_layer`). The margin is meant to
    keep the crop's background filter and normal profiles the whole frame's; it does not
    everywhere (a crop wider on one side moved flat_ends' 1 px bright resting end at gap
    2.6 from b 0.04% to 1.46% of l_eg: the narrower crop had cut that end 14 px short
    without touching it), so a crop's sides are moved only where the loop needs it.
    ``with_path`` adds a third value: the shrunk loop's skeleton path, foot to foot, in
    full-frame pixels (None if it has none), for the point order only. ``with_mask``: the
    second value is (sheet mask of the crop, the shrunk frame's mask), the latter for a
    grown crop's sheet mask (:func:`_blown_up`).
    """
    f = int(factor)
    h, w = gray.shape
    hs, ws = h // f, w // f
    if hs < 16 or ws < 16:
        return None
    small = cv2.resize(gray[: hs * f, : ws * f], (ws, hs), interpolation=cv2.INTER_AREA)
    stab = scaled_table(table, f)
    sig, noise = sheet_signal(small, stab)
    picked = _loop_component(sig, noise, None, stab, with_floor=True)
    if isinstance(picked, str):
        return None
    lab, k, box, floor = picked
    x0, y0, bw, bh = box
    t, sg = table.thickness_px, table.blur_px
    m = _background_kernel(table) + int(np.ceil(0.5 * t + 3.0 * sg + 2.0)) + f + 4
    c0, c1 = max(0, x0 * f - m), min(w, (x0 + bw) * f + m)
    # a side is moved only where the loop followed down along the layer would run into the
    # crop's edge (what made the crop be traced again): within the margin the crop holds
    # it already, and stays the crop it was (the same numbers)
    xr, _, wr, _ = _reach_along_layer(sig, lab, k, box, floor, stab, table, f)
    if (xr - 1) * f <= c0:
        c0 = max(0, xr * f - m)
    if (xr + wr + 1) * f >= c1:
        c1 = min(w, (xr + wr) * f + m)
    # down to below the table line across the crop: the loop's feet and the cut line
    table_rows = table.row0 + table.slope * np.array([c0, c1 - 1])
    r0 = max(0, y0 * f - m)
    r1 = min(h, max((y0 + bh) * f + m, int(np.ceil(table_rows.max() + t + m))))
    # every component, grown by a small pixel, so that dust stays out of the noise too
    mask = cv2.dilate((lab > 0).astype(np.uint8), np.ones((3, 3), np.uint8))
    roi = (slice(r0, r1), slice(c0, c1))
    crop = _blown_up(mask, f, roi)
    if with_mask:
        crop = (crop, mask)
    if not with_path:
        return roi, crop
    pad = 2
    sl = (slice(max(0, y0 - pad), y0 + bh + pad), slice(max(0, x0 - pad), x0 + bw + pad))
    path = _skeleton_path_of(lab[sl] == k, _HeightsAt(stab, sl[0].start, sl[1].start))
    if path is not None:
        # pixel i of the shrunk frame is centred on f i + (f - 1) / 2 of the full one
        path = (path + np.array([sl[1].start, sl[0].start], float)) * f + 0.5 * (f - 1)
    return roi, crop, path


def _reach_along_layer(sig, lab, k, box, floor, stab: Table, table: Table, f: int):
    """The shrunk loop's box (x, y, width, height, shrunk pixels) grown to what the
    full-resolution loop will reach: the shrunk frame's cut lies ~4 px higher than the
    full-resolution one (its blur and its pixel of spare are shrunk pixels), so a sheet
    running low along the layer (an end resting on it, the flat approach to a contact) is
    cut off sooner there, and the crop around the shrunk box clipped the full-resolution
    loop (which was then traced again in a widened crop, the first pass wasted). The
    shrunk loop is therefore followed down to the lowest height where a shrunk pixel holds
    none of the lower layer's own signal: that layer's blurred top (t / 2 + 3 blur) below
    the pixel's lowest corner, half a shrunk pixel's tilted height below its centre; the
    same floor, so the loop's own pixels are among the followed ones. Nor lower than the
    full-resolution loop reaches: a shrunk pixel whose highest corner lies under the
    full-resolution cut holds none of its pixels (a thick band's cut lies above its
    layer's top). The full-resolution mask still runs past the followed box where its
    noise pixels join the sheet's faint end along the layer (on 120 renders of seed 1: by
    1 px median, 14 px p90), which the margin or the caller's retry takes."""
    t, sg = table.thickness_px, table.blur_px
    corner = 0.5 * (1.0 + abs(stab.slope))       # a shrunk pixel's half height, tilted
    low_cut = max((0.5 * t + 3.0 * sg) / f + corner, (t + 2.5 * sg + 1.0) / f - corner)
    if low_cut >= stab.thickness_px + 2.5 * stab.blur_px + 1.0:
        return box
    x0, y0, bw, bh = box
    # only the rows from the loop's top down to the low cut, where the loop grows sideways
    # (a fraction of the frame's; a reach round above the loop's top is left to the retry)
    r1 = _rows_between(stab, sig.shape, low_cut, low_cut)[1]
    if r1 <= y0:
        return box
    # (the grid's own rows: on a few thousand pixels cheaper than _above's column search)
    low = (sig[y0:r1] > floor) & (_height_grid(stab, sig.shape, rows=slice(y0, r1)) > low_cut)
    n, elab = cv2.connectedComponentsWithAlgorithm(low.view(np.uint8), 8, cv2.CV_32S, cv2.CCL_GRANA)
    # the loop's pixels (sig > floor above the higher cut) are connected, and all in the
    # low mask: one of its components holds them all, the one at any loop pixel
    j = np.flatnonzero(lab[y0] == k)
    i = int(elab[0, j[0]]) if j.size else 0
    if i == 0:
        return box
    x, y, w, h = _box(elab == i)
    y += y0
    xa, ya = min(x, x0), min(y, y0)
    return xa, ya, max(x + w, x0 + bw) - xa, max(y + h, y0 + bh) - ya


def _blown_up(mask: np.ndarray, f: int, roi) -> np.ndarray:
    """A frame's shrunk mask blown up to full resolution (each shrunk pixel f x f), over the
    crop ``roi`` only: the frame's last rows and columns past a whole number of shrunk
    pixels stay out."""
    rows, cols = roi
    r0, r1, c0, c1 = rows.start, rows.stop, cols.start, cols.stop
    hs, ws = mask.shape
    crop = np.zeros((r1 - r0, c1 - c0), bool)
    b0, b1 = r0 // f, -(-min(r1, hs * f) // f)
    a0, a1 = c0 // f, -(-min(c1, ws * f) // f)
    if b1 <= b0 or a1 <= a0:
        return crop
    # each shrunk pixel repeated f times along its row, then each such row written f times
    # (a broadcast into the rows' f copies): the crop cv2.resize's nearest neighbour made,
    # at ~0.05 against 0.13 ms on a 489 x 894 crop (the resize's per-pixel index lookup)
    wide = np.repeat(mask[b0:b1, a0:a1] != 0, f, axis=1)[:, c0 - a0 * f: min(c1, ws * f) - a0 * f]
    tall = np.empty((b1 - b0, f, wide.shape[1]), bool)
    tall[...] = wide[:, None, :]
    part = tall.reshape(-1, wide.shape[1])[r0 - b0 * f: min(r1, hs * f) - b0 * f]
    crop[: part.shape[0], : part.shape[1]] = part
    return crop


def _resample(xy: np.ndarray, step: float) -> np.ndarray:
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    s = np.arange(0.0, d[-1] + 1e-9, step)
    return np.stack([np.interp(s, d, xy[:, 0]), np.interp(s, d, xy[:, 1])], 1)


def _trim_ends(xy: np.ndarray, table: Table, cut: float, trim: float) -> np.ndarray:
    """Drop what the skeleton gets wrong at the feet: the stretch that runs along the cut
    line (a fibre or the layer's own edge), then ``trim`` px more (a band's square end
    thins into a fork towards its corners). The contact models take over from there."""
    hgt = table.height(xy)
    near = hgt < cut + 2.0
    lo = 0
    while lo < len(xy) and near[lo]:
        lo += 1
    hi = len(xy)
    while hi > lo and near[hi - 1]:
        hi -= 1
    k = int(np.ceil(trim))
    return xy[lo + k: hi - k] if hi - lo > 2 * k + 10 else xy[lo:hi]


def _cut_end_kinks(xy: np.ndarray, chord: float, reach: float, max_turn_deg: float = 30.0):
    """Cut a fibre off either end of the path: the sheet's end is nearly straight (zero
    curvature at a contact), so a sharp turn between two chords near an end is where a
    fibre or a speck joins, and what lies beyond it is dropped."""
    if len(xy) < 4 * chord:
        return xy
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    # the turn is measured only at points within reach of either end, where it is used
    i = np.flatnonzero((d <= reach) | (d[-1] - d <= reach))
    j = np.searchsorted(d, d[i] + chord)
    k = np.searchsorted(d, d[i] - chord)
    ok = (j < len(xy)) & (k >= 0)
    j, k = np.clip(j, 0, len(xy) - 1), np.clip(k, 0, len(xy) - 1)
    a, b = xy[i] - xy[k], xy[j] - xy[i]
    cos = np.einsum("ij,ij->i", a, b) / np.maximum(np.hypot(*a.T) * np.hypot(*b.T), 1e-12)
    sharp = np.zeros(len(xy), bool)
    sharp[i] = ok & (np.degrees(np.arccos(np.clip(cos, -1, 1))) > max_turn_deg)
    head = np.flatnonzero(sharp & (d <= reach))
    tail = np.flatnonzero(sharp & (d[-1] - d <= reach))
    lo = int(head.max()) if head.size else 0
    hi = int(tail.min()) + 1 if tail.size else len(xy)
    return xy[lo:hi]


def trace_loop(gray: np.ndarray, table: Table, *, roi_factor: int = 4,
               refine_iterations: int = 3, ridge: bool = True,
               coarse_order: bool = False) -> tuple[LoopTrace | None, str]:
    """The loop's centreline above the lower layer, ordered, sub-pixel; or (None, reason).

    ``roi_factor`` > 1 finds the loop first on the frame shrunk that many times and works
    at full resolution only in a region around it (1: the whole frame). If the loop runs
    into the region's edge, the region is widened on that side (:func:`_first_growth`,
    then to the frame's edge) and the loop is traced again; if it is not found there, the
    whole frame is traced instead. ``refine_iterations``: moves to the
    profile's centroid along the normals (0: the skeleton's pixel path, unrefined);
    ``ridge``: after the first move, a Gaussian-weighted (mode-seeking) centroid as wide as
    the sheet's blurred profile (see :func:`refine_along_normals`). ``coarse_order``: the
    points' order comes from the skeleton of the shrunk frame that found the region (the
    first refinement pulls each point onto the sheet from up to half a window away), the
    feet it stops short of are grown back at full resolution (:func:`extend_feet`) and
    points a fibre pulled off the curve are dropped (:func:`drop_strays`); if that trace
    fails, the full-resolution skeleton is tried. Off by default: measured by ``foldvision
    bench vision`` it saves ~2 of the trace's ~12 CPU ms and traces as well or better (thin
    p90 0.285 px either way on the range frames, 0.078 against 0.162 px on the sample
    sweeps), but its feet differ by a few pixels and the lift-off downstream reads b worse
    (range: b median 0.40 -> 0.53%, p90 2.05 -> 2.19% of l_eg; sweeps: b p90 0.66 -> 0.84%)
    while delta gets better (range p90 2.58 -> 1.41%).
    """
    h, w = gray.shape
    rs = None
    if ridge:
        rs = float(np.hypot(table.blur_px, table.thickness_px / np.sqrt(12.0)) + 0.5)
    if roi_factor > 1:
        use_coarse = coarse_order and refine_iterations >= 1 and roi_factor <= _max_coarse_step(table)
        found = sheet_roi(gray, table, factor=roi_factor, with_path=use_coarse, with_mask=True)
        if found is not None:
            roi, (exclude, small_mask), coarse = found if use_coarse else (*found, None)
            if coarse is not None:
                trace, msg, _ = _trace(gray, table, roi, exclude, refine_iterations, rs, order=coarse,
                                        order_step=roi_factor)
                if trace is not None:
                    return trace, msg
            # a loop running into the crop's edge (what _reach_along_layer could not follow:
            # the full-resolution mask's noise fuzz along the layer past the shrunk frame's,
            # a fibre the shrunk frame did not see, a reach round above the loop) is traced
            # again in the crop reaching the frame's edge on those sides, which holds the
            # whole frame's component, at a fraction of the whole frame's cost; a side that
            # reaches the frame's edge is never clipped again, so five passes at most
            # The first growth is bounded (_first_growth): the loops that still run into the
            # first crop (the study's 5 of 200) reach a few pixels past its margin along
            # the layer, and a crop to the frame's edge cost them up to 2.4 times the
            # first crop's pixels (study case 162: 374 -> 913 columns)
            for i in range(6):
                trace, msg, clipped = _trace(gray, table, roi, exclude, refine_iterations, rs)
                if not clipped:
                    break
                roi = _grown(roi, clipped, (h, w), by=_first_growth(table) if i == 0 else None)
                exclude = _blown_up(small_mask, roi_factor, roi)
            if trace is not None:
                return trace, msg
    trace, msg, _ = _trace(gray, table, (slice(0, h), slice(0, w)), None, refine_iterations, rs)
    return trace, msg


def _grown(roi, sides, shape, by: int | None = None):
    """The crop ``roi`` reaching the frame's edge (``shape``) on the named sides, or
    reaching ``by`` px farther there (within the frame)."""
    rows, cols = roi
    if by is None:
        return (slice(0 if "top" in sides else rows.start, shape[0] if "bottom" in sides else rows.stop),
                slice(0 if "left" in sides else cols.start, shape[1] if "right" in sides else cols.stop))
    by = int(by)
    return (slice(max(0, rows.start - by) if "top" in sides else rows.start,
                  min(shape[0], rows.stop + by) if "bottom" in sides else rows.stop),
            slice(max(0, cols.start - by) if "left" in sides else cols.start,
                  min(shape[1], cols.stop + by) if "right" in sides else cols.stop))


def _first_growth(table: Table) -> int:
    """How far a clipped crop is first grown (px): twice what a point's reading reaches
    (:func:`_reading_reach`), so that a loop that ran up to the old edge lies that
    reach clear of the new one; a loop still clipped there is traced in the crop reaching
    the frame's edge (a side there is never clipped again: six passes at most)."""
    return int(np.ceil(2.0 * _reading_reach(table)))


def _ordered_path(mask: np.ndarray, height: "_HeightsAt", t: float):
    """The skeleton's foot-to-foot path through a component (pixel coordinates of
    ``mask``, whose heights ``height`` gives). A band several pixels thick is thinned on a
    copy shrunk ``k = t // 8`` times (its skeleton only orders the points; their positions
    come from the profiles), which keeps Zhang-Suen's iteration count, one per pixel of
    half-width, small."""
    k = int(max(1, t // 8))
    if k > 1:
        hs, ws = mask.shape[0] // k, mask.shape[1] // k
        if min(hs, ws) < 8:
            k = 1
    if k == 1:
        return _skeleton_path_of(mask, height)
    small = cv2.resize(mask[: hs * k, : ws * k].astype(np.float32), (ws, hs),
                       interpolation=cv2.INTER_AREA) > 0.5
    # (the shrunk copy's pixel i, j: the mask's heights at k i + k // 2, k j + k // 2)
    path = _skeleton_path_of(small, _HeightsAt(height.table, height.row0 + k // 2,
                                               height.col0 + k // 2, k))
    if path is None:
        return None
    return path * k + 0.5 * (k - 1)


def _skeleton_path_of(mask: np.ndarray, height):
    """The foot-to-foot path of a mask's skeleton (with the thinning's pixel list)."""
    skel, ys, xs = thin_pixels(mask)
    return skeleton_path(skel, height, pixels=(ys, xs))


def _max_coarse_step(table: Table) -> float:
    """The coarsest shrink factor whose skeleton still orders the points: its pixels must
    lie within the first refinement's half window (0.5 t + 3 blur + 2 px) of the sheet;
    a shrunk pixel's centre is up to half a factor off, plus as much again of skeleton
    wander across the shrunk band."""
    return 0.5 * table.thickness_px + 3.0 * table.blur_px + 2.0


def _trace(gray, table, roi, exclude, iterations, ridge_sigma, order=None, order_step=1):
    """trace_loop inside ``roi``; the third value names the sides ("left", "top", "right",
    "bottom") where the loop's component touches the crop's edge, other than the frame's
    own edge (then no trace: the crop is too small). ``order``: the points' order as a path in
    frame pixels (the skeleton of the frame shrunk ``order_step`` times) instead of this
    crop's own skeleton; its feet are then grown back at full resolution
    (:func:`extend_feet`)."""
    rows, cols = roi
    sub = gray[rows, cols]
    x0, y0 = cols.start, rows.start
    tab = shifted_table(table, x0, y0)
    sig, noise = sheet_signal(sub, tab, exclude=exclude)
    t, sg = tab.thickness_px, tab.blur_px
    cut = t + 2.5 * sg + 1.0
    if order is not None:
        path, clipped = np.asarray(order, float) - np.array([x0, y0], float), frozenset()
        if len(path) < 3:
            return None, "no_sheet: the shrunk frame's skeleton has no path between two feet", frozenset()
    else:
        picked = _loop_component(sig, noise, None, tab, with_strong=True)
        if isinstance(picked, str):
            return None, picked, frozenset()
        lab, k, (bx, by, bw, bh), strong = picked
        fh, fw = gray.shape
        clipped = frozenset(side for side, touches in (
            ("left", bx <= 0 < x0), ("top", by <= 0 < y0),
            ("right", bx + bw >= sub.shape[1] and cols.stop < fw),
            ("bottom", by + bh >= sub.shape[0] and rows.stop < fh)) if touches)
        # a component touching the crop's edge is traced on: where only its noise fuzz
        # reaches the edge (a thin sheet's weak mask, study case 120: 50 px of it past the
        # loop's side at 50-100 px above the layer) the loop itself lies clear of it, and
        # the crop is grown only if the traced loop comes within reach of that edge
        # (_clear_of), not traced twice for pixels that only make skeleton side branches.
        # Where the loop's strong pixels (noise fuzz holds next to none: they stand 6 sigmas
        # and half the sheet's peak out) come within that reach, the loop itself does, and
        # the crop is grown at once, without its skeleton (the study's 5 such frames)
        if clipped and _strong_near(sig, lab, k, strong, clipped, _reading_reach(tab)):
            return None, "clipped: the loop runs into the crop's edge", clipped
        pad = 2
        sl = (slice(max(0, by - pad), by + bh + pad), slice(max(0, bx - pad), bx + bw + pad))
        path = _ordered_path(lab[sl] == k, _HeightsAt(tab, sl[0].start, sl[1].start), t)
        if path is None or len(path) < 10:
            return None, "no_sheet: the loop's skeleton has no path between two feet", clipped
        path[:, 0] += sl[1].start
        path[:, 1] += sl[0].start
    trim = 0.6 * t + 2 * sg + 2
    # a shrunk skeleton's last pixels can hook sideways by a shrunk pixel or two: its feet
    # are cut back further, and grown again at full resolution below
    extra = 2 * order_step if order is not None else 0
    coarse = _trim_ends(_resample(path, 1.0), tab, cut, trim=trim + extra)
    if len(coarse) < 10:
        return None, "no_sheet: the loop's path is too short once its ends are trimmed", clipped
    half = 0.5 * t + 3.0 * sg + 2.0
    reach = _reading_reach(tab)
    if clipped and not _clear_of(coarse, clipped, sub.shape, reach):
        return None, "clipped: the loop runs into the crop's edge", clipped
    window = int(max(7, 2 * t))
    xy, mass = refine_along_normals(sig, coarse, half_width=half, window=window,
                                    iterations=iterations, ridge_sigma=ridge_sigma)
    # a point over noise carries less signal than the sheet: keep points with a sheet's
    # mass under their profile, then the longest contiguous run of them
    keep = (mass > 0.45 * median(mass)) & (tab.height(xy) > cut)
    idx = np.flatnonzero(keep)
    if idx.size:
        breaks = np.flatnonzero(np.diff(idx) > 4)
        starts = np.concatenate([[0], breaks + 1])
        ends = np.concatenate([breaks, [idx.size - 1]])
        j = int(np.argmax(idx[ends] - idx[starts]))
        keep[:] = False
        keep[idx[starts[j]]: idx[ends[j]] + 1] = True
        keep &= mass > 0.45 * median(mass)
    xy = xy[keep]
    if order is not None and len(xy) >= 10:
        xy = drop_strays(xy)
        # the same feet as the full-resolution skeleton's: grown down to its end (cut + 2 px,
        # where _trim_ends stops it), then trimmed as it is
        xy = extend_feet(sig, xy, tab, stop_height=cut + 2.0, min_mass=0.45 * median(mass),
                          half_width=half, window=window, iterations=iterations,
                          ridge_sigma=ridge_sigma)
        xy = _trim_ends(xy, tab, cut, trim=trim)
    # fibres are thin: their kinks are a few px long whatever the sheet (chords of 2 t on
    # a 40 px band cut a third of its loop off as "kinks")
    xy = _cut_end_kinks(xy, chord=max(5.0, min(2.0 * t, 12.0)), reach=40.0 + min(2.0 * t, 24.0))
    if len(xy) < 10:
        return None, "no_sheet: too few refined centreline points", clipped
    if clipped:
        if not _clear_of(xy, clipped, sub.shape, reach):
            return None, "clipped: the loop runs into the crop's edge", clipped
        clipped = frozenset()       # only fuzz reached the edge: this crop held the loop
    xy = xy + np.array([x0, y0], float)
    return LoopTrace(xy=xy, residual=sig, cut_height=cut, noise=noise, origin=(x0, y0)), "ok", clipped


def _reading_reach(tab: Table) -> float:
    """How far from a trace point the signal it is read from reaches (px): the wider of
    the refinement's profiles (0.5 t + 3 blur + 2 px) and the loop's signal read
    downstream (layer_level.loop_signal: 0.5 t + 4 blur + 4 px), a pixel of interpolation,
    and the background filter's k - 1 px (:func:`_clear_of`)."""
    t, sg = tab.thickness_px, tab.blur_px
    return _background_kernel(tab) - 1 + max(0.5 * t + 3.0 * sg + 2.0, 0.5 * t + 4.0 * sg + 4.0) + 1.0


def _strong_near(sig, lab, k, strong: float, sides, reach: float) -> bool:
    """Whether component ``k`` holds a strong pixel (sig > ``strong``) within ``reach``
    px of the image's named sides (only those strips are looked at)."""
    h, w = sig.shape
    r = int(np.ceil(reach))
    strips = {"left": (slice(None), slice(0, r)), "right": (slice(None), slice(max(0, w - r), w)),
              "top": (slice(0, r), slice(None)), "bottom": (slice(max(0, h - r), h), slice(None))}
    return any(np.any((lab[strips[s]] == k) & (sig[strips[s]] > strong)) for s in sides)


def _clear_of(xy: np.ndarray, sides, shape: tuple[int, int], reach: float) -> bool:
    """Whether points (crop pixels) lie farther than ``reach`` from the crop's named sides.

    ``reach`` is what a point's reading depends on: the profile along its normal (half
    its length, plus a pixel of interpolation) of a signal whose grey opening or closing
    reads k - 1 px around each pixel (an erosion and a dilation by the k px square, each
    k // 2 px): points farther from an edge read the signal a wider crop gives."""
    h, w = shape
    x, y = xy[:, 0], xy[:, 1]
    bad = {"left": x.min() < reach, "top": y.min() < reach,
           "right": x.max() > w - 1 - reach, "bottom": y.max() > h - 1 - reach}
    return not any(bad[side] for side in sides)


def smooth_centreline(xy: np.ndarray, *, lam: float | None = None, step: float = 1.0,
                      smoother: str = "whittaker"):
    """Smooth x(s), y(s) through ordered points; resampled every ``step`` px and at the end.

    Returns (xy, s, theta, kappa) with theta the tangent angle in image axes (x right,
    y down) and kappa its derivative; arc length from the smooth curve, not the point count.
    ``smoother``: "whittaker" (banded penalised least squares, O(n), the default) or
    "spline" (scipy's cubic smoothing spline with the same ``lam``; the same curve to a few
    hundredths of a pixel, 10-20 times slower, kept for the benchmark's comparison).
    """
    # a fixed smoothing (bandwidth ~ lam^(1/4) px) instead of generalised cross-validation,
    # which costs seconds per frame and is no better for a smooth sheet
    lam = 6.0**4 if lam is None else lam
    if smoother == "whittaker":
        return smooth_curve(xy, lam=lam, step=step)
    if smoother != "spline":
        raise ValueError(f"smooth_centreline: smoother must be 'whittaker' or 'spline', got {smoother!r}")
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    keep = np.concatenate([[True], np.diff(d) > 1e-6])
    xy, d = xy[keep], d[keep]
    sx = make_smoothing_spline(d, xy[:, 0], lam=lam)
    sy = make_smoothing_spline(d, xy[:, 1], lam=lam)
    fine = np.linspace(0, d[-1], max(20, int(4 * d[-1])))
    pts = np.stack([sx(fine), sy(fine)], 1)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s_f = np.concatenate([[0.0], np.cumsum(seg)])
    s_out = np.arange(0, s_f[-1], step)
    if s_f[-1] - s_out[-1] > 1e-6 * step:
        s_out = np.append(s_out, s_f[-1])
    u = np.interp(s_out, s_f, fine)
    out = np.stack([sx(u), sy(u)], 1)
    dx, dy = sx(u, 1), sy(u, 1)
    ddx, ddy = sx(u, 2), sy(u, 2)
    speed = np.hypot(dx, dy)
    theta = np.unwrap(np.arctan2(dy, dx))
    kappa = (dx * ddy - dy * ddx) / np.maximum(speed, 1e-12) ** 3
    return out, s_out, theta, kappa
