"""The tip with no prediction: the sheet's free part found in the whole frame, its end the
farthest point from its foot, followed through the weak signal of a smeared end; and the
checks a full search's end must pass before it is reported measured.
"""
from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from ..centerline import sheet_signal
from ..io import to_gray_float
from ..kernels import Table
from .profile import sample_strip
from .result import TipResult
from .window import crop_gray, geometry, height_grid, pca_direction, refine_window, window_signal


def _pixel_graph(ys, xs, shape):
    """The 8-connected graph of a set of pixels, edges weighted by their length."""
    m = xs.size
    index = -np.ones(shape, np.int64)
    index[ys, xs] = np.arange(m)
    rows, cols, wts = [], [], []
    H, W = shape
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        y2, x2 = ys + dy, xs + dx
        inb = (y2 < H) & (x2 >= 0) & (x2 < W)
        j = np.full(m, -1)
        j[inb] = index[y2[inb], x2[inb]]
        good = j >= 0
        rows.append(np.flatnonzero(good))
        cols.append(j[good])
        wts.append(np.full(good.sum(), math.hypot(dy, dx)))
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
    return coo_matrix((np.concatenate([ww, ww]), (np.concatenate([r, c]), np.concatenate([c, r]))),
                      shape=(m, m)).tocsr()


def _piece_beyond_edge(lab, stats, k: int, height, cut: float, margin: float, min_size: float):
    """When the sheet from its foot runs out of the frame, the end may come back into it as
    a piece of its own (the sheet's middle is out of the picture): the largest other piece
    clear of the layer that enters from the frame's edge, and its point farthest along it
    from that edge. None if there is none, or if its far end is at an edge too."""
    H, W = lab.shape
    border = np.zeros(lab.shape, bool)
    border[:2, :], border[-2:, :], border[:, :2], border[:, -2:] = True, True, True, True
    on_edge = np.unique(lab[border & (lab > 0)])
    best, size = None, min_size
    for q in on_edge:
        if q == k or stats[q, cv2.CC_STAT_AREA] < size:
            continue
        best, size = int(q), stats[q, cv2.CC_STAT_AREA]
    if best is None:
        return None
    ys, xs = np.nonzero(lab == best)
    if height[ys, xs].min() <= cut:
        return None                       # it reaches the layer: not a free end
    graph = _pixel_graph(ys, xs, lab.shape)
    src = np.flatnonzero(border[ys, xs])
    dist = dijkstra(graph, indices=src, min_only=True)
    dist[~np.isfinite(dist)] = -1
    tip = int(np.argmax(dist))
    if min(xs[tip], ys[tip], W - 1 - xs[tip], H - 1 - ys[tip]) < margin:
        return None
    return ys, xs, dist, tip


#: the weak threshold of the full search, as a fraction of the strong pixels' level
WEAK_FRACTION = 0.2


def _smear_across(pts: np.ndarray, d: np.ndarray, f: int, tb: Table) -> float:
    """Width of the last stretch across its tangent beyond the sheet's blurred thickness
    (px of the full frame: a moving sheet is swept across itself during the exposure), and
    the stretch's length along it (px of the image searched)."""
    if len(pts) < 6:
        return 0.0, np.inf
    n = np.array([-d[1], d[0]])
    q = lambda a: float(np.quantile(a, 0.95) - np.quantile(a, 0.05)) + 1.0   # noqa: E731
    width, length = q((pts - pts.mean(axis=0)) @ n), q((pts - pts.mean(axis=0)) @ d)
    return f * max(0.0, width - tb.thickness_px - 2.0 * tb.blur_px), length


def _end_direction(xs, ys, dist, tip: int, f: int, tb: Table, side: int):
    """The outward tangent at the end of a piece (pixels ``xs, ys``, ``dist`` their path
    length from the foot, ``tip`` the farthest) and its smear across it (px of the frame)."""
    toward = np.array([xs[tip], ys[tip]], float)
    stretch = max(3.0 * tb.thickness_px + 6.0, 8.0)
    for _ in range(3):
        pts = np.stack([xs, ys], 1)[dist > dist[tip] - stretch].astype(float)
        d = pca_direction(pts, toward - pts.mean(axis=0))
        if d is None:
            return np.array([float(side), 0.0]), 0.0
        smear, length = _smear_across(pts, d, f, tb)
        # a stretch not much longer than the smear is as wide as it is long: its principal
        # axis may be the motion's, not the sheet's. Longer, the sheet's length wins
        width = smear / f + tb.thickness_px + 2.0 * tb.blur_px
        if length > 2.0 * width:
            break
        stretch = 2.0 * max(stretch, width)
    # a smear that reaches past the end's corner (the end moving across the sheet) can make
    # a corner of the swept band the farthest point, the band's edge its "end": the sheet
    # further back says which way it runs (its end is straight, carrying no moment)
    far = np.stack([xs, ys], 1)[dist > dist[tip] - 4.0 * stretch].astype(float)
    d_long = pca_direction(far, toward - far.mean(axis=0))
    if d_long is not None and float(d @ d_long) < math.cos(math.radians(45.0)):
        d = d_long
        smear, _ = _smear_across(pts, d, f, tb)
    return d, smear


def full_candidate(image, table: Table, liftoff_col: float, side: int):
    """The tip candidate from the whole frame: the free part's farthest point from its foot.

    Returns ``(kind, xy, direction, smear, alt)`` with kind "air", "layer", "table", "out" (the
    sheet runs out of the frame, and no piece of it comes back in) or "none", and ``smear``
    the width the last stretch has beyond the sheet's own (px): its motion blur across it;
    ``alt`` is the strong piece's own ``(xy, direction, smear)`` when the weak signal took
    the end well past it (None otherwise).
    """
    t, sg, _, _, _ = geometry(table)
    gray = to_gray_float(image)
    f = 2 if t >= 4.0 else 1
    if f > 1:
        h, w = gray.shape
        gray = cv2.resize(gray, (w // f, h // f), interpolation=cv2.INTER_AREA)
        # pixel centre (i, j) of the half-size image is (f j + (f-1)/2, f i + (f-1)/2)
        o = (f - 1) / 2.0
        tb = dataclasses.replace(table, row0=(table.row0 + table.slope * o - o) / f,
                                 thickness_px=table.thickness_px / f,
                                 blur_px=max(table.blur_px / f, 0.5))
    else:
        o, tb = 0.0, table
    sig, noise = sheet_signal(gray, tb)
    height = height_grid(tb, sig.shape)
    cut = tb.thickness_px + 2.5 * tb.blur_px + 1.0
    above = height > cut
    strong = above & (sig > 6 * noise)
    if strong.sum() < 10:
        return "none", None, None, 0.0, None
    peak = float(np.quantile(sig[strong], 0.9))
    hi = (sig > max(0.5 * peak, 6 * noise)) & above
    n, lab, stats, _ = cv2.connectedComponentsWithStats(hi.astype(np.uint8), connectivity=8)
    if n <= 1:
        return "none", None, None, 0.0, None
    lowest = np.full(n, np.inf)
    np.minimum.at(lowest, lab[hi], height[hi])
    size = stats[:, cv2.CC_STAT_AREA].astype(float)
    size[0] = 0
    touches = lowest <= cut + 3 * tb.blur_px + 3
    score = np.where(touches, size, 0.0)
    k = int(np.argmax(score))
    if score[k] < max(10.0, 3 * tb.thickness_px):
        return "none", None, None, 0.0, None
    # hysteresis: the piece grown through the weaker signal connected to it. A sheet
    # smeared across itself during the exposure (its end moves fastest) keeps its mass per
    # length but spreads it: at 8 px of smear the end's peak signal is half the still
    # sheet's, and the strong threshold alone stops 10-35 px short of the end
    weak = above & (sig > max(WEAK_FRACTION * peak, 6 * noise))
    _, lab_weak = cv2.connectedComponents(weak.astype(np.uint8), connectivity=8)
    mine = np.unique(lab_weak[lab == k])
    grown = np.isin(lab_weak, mine[mine > 0]) | (lab == k)
    ys, xs = np.nonzero(grown)
    strong_px = lab[ys, xs] == k
    graph = _pixel_graph(ys, xs, sig.shape)
    hk = height[ys, xs]
    low = np.flatnonzero(hk <= hk.min() + 2.0)
    lift_small = (liftoff_col - o) / f
    foot = low[np.argmin(np.abs(xs[low] - lift_small))]
    dist = dijkstra(graph, indices=int(foot))
    dist[~np.isfinite(dist)] = -1
    tip = int(np.argmax(dist))
    H, W = sig.shape
    # the end touching the frame's edge: the sheet runs out of it. Nearer than that, the
    # refinement decides (it needs the profile a few px past the end, along the sheet, and
    # says out_of_frame without it); a margin of the filter's reach here (8 px of the
    # half-size image) took an end 12 px from the edge, fully in the picture, for one
    # running out of the frame, frame after frame
    margin = 2
    if min(xs[tip], ys[tip], W - 1 - xs[tip], H - 1 - ys[tip]) < margin:
        # the sheet from the foot runs out of the frame: its end is out of the picture,
        # unless it comes back in as a piece of its own
        other = _piece_beyond_edge(lab, stats, k, height, cut, margin,
                                   max(10.0, 3 * tb.thickness_px))
        if other is None:
            return "out", f * np.array([xs[tip], ys[tip]], float) + o, None, 0.0, None
        ys, xs, dist, tip = other
        hk = height[ys, xs]
        strong_px = np.ones(xs.size, bool)
    full = lambda q: f * np.asarray(q, float) + o          # noqa: E731
    cand = full([xs[tip], ys[tip]])
    d, smear = _end_direction(xs, ys, dist, tip, f, tb, side)
    alt = None
    if not strong_px[tip]:
        # the weak signal carried the end past the strong piece's: a smeared end, or a
        # loose fibre or a speck touching the sheet. The strong piece's own end is kept
        # for the fit to choose between them (on their signal levels)
        xs_s, ys_s, dist_s = xs[strong_px], ys[strong_px], dist[strong_px]
        tip_s = int(np.argmax(dist_s))
        if np.hypot(xs_s[tip_s] - xs[tip], ys_s[tip_s] - ys[tip]) * f > \
                tb.thickness_px * f + 3.0:
            alt = (full([xs_s[tip_s], ys_s[tip_s]]),
                   *_end_direction(xs_s, ys_s, dist_s, tip_s, f, tb, side))
    if hk[tip] <= cut + 2.0:
        # the end comes down to the layer or the table: on the layer side of the lift-off it
        # rests on the lower layer (before release); beyond it, it has landed on the table
        if (cand[0] - liftoff_col) * side < 0:
            return "layer", cand, d, smear, None
        return "table", cand, d, smear, None
    return "air", cand, d, smear, alt


#: a full search's end is not trusted when the sheet's signal goes on past it carrying
#: this fraction of the end's own mass per length
BEYOND_FRACTION = 0.15


def sheet_beyond(image, table: Table, res: TipResult, spread: float, *,
                 offset: float = 0.0, mask_layer: bool = False) -> float:
    """Mass per length of signal just past a fitted end, as a fraction of the end's own.

    At a true end it is noise (about 0). Where a fast end is smeared over more than the
    weak threshold can follow (16 px at a full-interval exposure), the fit finds a step
    part way along the sheet, where the smear starts to thin it, and the faint rest of
    the sheet lies beyond it: the signal there does not vanish.
    """
    t, sg, _, _, reach = geometry(table)
    d = np.asarray(res.direction, float)
    start = 3.0 * max(res.edge_px, sg) + 1.5 + offset
    length = beyond_length(table)
    hv = 0.5 * t + 2.0 * sg + 0.5 * spread + 1.0
    half = start + length + hv + reach + 2
    x, y = res.xy
    crop, box = crop_gray(image, (x - half, y - half, x + half + 1, y + half + 1))
    sig, noise = window_signal(crop, table, spread)
    u = np.arange(start, start + length + 1e-9, 0.5)
    v = np.arange(-hv, hv + 1e-9, 0.5)
    S = sample_strip(sig, np.array([x - box[0], y - box[1]]), d, u, v)
    if mask_layer:
        # the lower layer's own signal is not the sheet going on: samples within its band
        # are left out (an end lifting off the layer points at it). Not for a full search:
        # there a sheet running down into the band past a false end is what shows it false
        n = np.array([-d[1], d[0]])
        pts = np.array([x, y]) + u[:, None, None] * d + v[None, :, None] * n
        S[table.height(pts) < geometry(table)[3]] = np.nan
    if np.isnan(S).mean() > 0.5 or not res.level > 0:
        return 0.0
    # the background filter leaves a bias of order the noise: the window's median is it
    excess = float(np.nanmean(S)) - float(np.median(sig))
    # below five sigma of the strip's mean it is noise whatever its fraction
    n_px = max(1.0, np.isfinite(S).sum() * 0.25)
    if excess < 5.0 * noise / np.sqrt(n_px):
        return 0.0
    return excess * 2.0 * hv / float(res.level)


#: an end reached through the weak signal must carry this fraction of the mass per length
#: the strong piece's end does: a smeared end keeps the sheet's (spread wider), a loose fibre
#: or a speck has a fraction of it
WEAK_LEVEL_FRACTION = 0.5


def weak_or_strong(image, table: Table, res: TipResult, alt, spread: float) -> TipResult:
    """The end through the weak signal (``res``) or the strong piece's own (``alt``)."""
    xy, d, smear = alt
    strong = refine_window(image, table, xy, d, spread=max(spread, smear), search="full")
    if not strong.ok:
        return res
    if not res.ok or not res.level > WEAK_LEVEL_FRACTION * strong.level:
        return strong
    return res


def beyond_length(table: Table) -> float:
    """Length of the stretch past an end that :func:`sheet_beyond` looks at (px)."""
    return max(2.0 * float(table.thickness_px) + 6.0, 10.0)


def faint_extent(image, table: Table, res: TipResult, spread: float, *,
                 most: int = 12) -> float:
    """How far past a fitted end the sheet's faint signal goes on (px): stretch after
    stretch of :func:`beyond_length` along the end's tangent, while each still carries
    BEYOND_FRACTION of the end's mass per length (up to ``most`` stretches)."""
    step = beyond_length(table)
    k = 0
    while k < most and sheet_beyond(image, table, res, spread, offset=k * step) \
            > BEYOND_FRACTION:
        k += 1
    return k * step


def untrusted(res: TipResult, beyond: float, extent: float = 10.0) -> TipResult:
    """A full search's end with the sheet going on past it: its position kept, flagged, its
    error the stretch it may be short by (``extent``: how far the faint signal goes on,
    :func:`faint_extent`; a fixed 10 px understated a 40 px faint end fourfold)."""
    t_err = max(res.err) + 2.0 * res.edge_px + max(extent, 10.0)
    return dataclasses.replace(
        res, status="tip_uncertain", err=(t_err, t_err), along_err=t_err,
        message=(f"end found at ({res.xy[0]:.0f}, {res.xy[1]:.0f}) by a full-frame search, but "
                 f"the sheet's signal goes on past it ({100 * beyond:.0f}% of the end's mass "
                 f"per length): a smeared end too faint to follow; not measured"))
