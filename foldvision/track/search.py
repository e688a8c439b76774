"""One frame, no memory: the tip near a prediction, or anywhere in the frame."""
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
from .layer import default_liftoff, free_side
from .result import LEVEL_FACTOR, TipResult
from .profile import sample_strip
from .window import (crop_gray, finish, geometry, height_grid, pca_direction, refine_flat,
                     refine_window, window_signal)


def _local_candidate(image, table: Table, guess, d, radius: float, spread: float, level):
    """Rough end near a prediction: the sheet pixel farthest along the predicted tangent."""
    t, sg, back, _, reach = geometry(table)
    half = radius + back + reach + 4
    crop, box = crop_gray(image, (guess[0] - half, guess[1] - half, guess[0] + half + 1,
                              guess[1] + half + 1))
    sig, noise = window_signal(crop, table, spread)
    if level and np.isfinite(level):
        amp = level / max(t + spread, 2.5 * sg)      # peak of a band of this mass per length
    else:
        amp = float(np.quantile(sig, 0.995))
    mask = sig > max(5.0 * noise, 0.5 * amp)
    ys, xs = np.nonzero(mask)
    if xs.size < 5:
        return None, box
    g = np.asarray(guess, float) - np.array([box[0], box[1]], float)
    pts = np.stack([xs, ys], 1).astype(float)
    dist = np.hypot(*(pts - g).T)
    near = dist < radius
    if not near.any():
        return None, box
    _, lab = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    k = lab[ys[near][np.argmin(dist[near])], xs[near][np.argmin(dist[near])]]
    mine = (lab[ys, xs] == k) & (dist < 1.5 * radius + back)
    P = pts[mine]
    proj = (P - g) @ d
    cand = P[np.argmax(proj)]
    rr = np.hypot(*(P - cand).T)
    dd = pca_direction(P[rr < max(2.5 * t, 8.0)], d)
    dd = d if dd is None else dd
    return (cand + np.array([box[0], box[1]], float), dd), box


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


def _full_candidate(image, table: Table, liftoff_col: float, side: int):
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
    margin = geometry(tb)[4]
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


def _flat_candidate(image, table: Table, side: int, start_col: float | None):
    """Rough end of the band lying along the table line, walking away from the layer's edge."""
    t, sg, _, _, _ = geometry(table)
    h, w = image.shape[:2]
    cols = np.arange(w, dtype=np.float32)
    rows = table.row0 + table.slope * cols
    offs = np.arange(-(0.5 * t + 2 * sg + 1), 0.5 * t + sg + 1e-6, 0.5, dtype=np.float32)
    Y = (rows[None, :] + offs[:, None]).astype(np.float32)
    X = np.repeat(cols[None, :], offs.size, 0)
    top = int(max(0, np.floor(Y.min()) - 1))
    bot = int(min(h, np.ceil(Y.max()) + 2))
    gray = to_gray_float(image[top:bot])
    prof = cv2.remap(gray, X, Y - top, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    above_rows = np.clip(np.round(rows - 0.5 * t - 4 * sg - 4).astype(int), 0, h - 1)
    ring = to_gray_float(image[above_rows[::8], np.arange(0, w, 8)][None])
    bg = float(np.median(ring))
    P = table.polarity * (prof.mean(axis=0) - bg)          # ~0 bare, > 0 where the band is
    first, last = table.layer_columns
    lay = P[int(max(first, 0)):int(min(last, w - 1)) + 1] if np.isfinite(first + last) \
        else P[:0]
    plateau = float(np.median(lay)) if lay.size else float(np.quantile(P, 0.9))
    if not plateau > 0:
        return None
    on = P > 0.5 * plateau
    order = np.arange(w) if side > 0 else np.arange(w)[::-1]
    begin = int(np.clip(round(start_col if start_col is not None else order[0]), 0, w - 1))
    k = int(np.flatnonzero(order == begin)[0])
    gap = max(int(2 * t + 5), 6)
    end, misses = k, 0
    while k < w:
        if on[order[k]]:
            end, misses = k, 0
        else:
            misses += 1
            if misses > gap:
                break
        k += 1
    if end >= w - 3:
        return "out"
    return float(order[end])


#: a full search's end is not trusted when the sheet's signal goes on past it carrying
#: this fraction of the end's own mass per length
BEYOND_FRACTION = 0.15


def _sheet_beyond(image, table: Table, res: TipResult, spread: float) -> float:
    """Mass per length of signal just past a fitted end, as a fraction of the end's own.

    At a true end it is noise (about 0). Where a fast end is smeared over more than the
    weak threshold can follow (16 px at a full-interval exposure), the fit finds a step
    part way along the sheet, where the smear starts to thin it, and the faint rest of
    the sheet lies beyond it: the signal there does not vanish.
    """
    t, sg, _, _, reach = geometry(table)
    d = np.asarray(res.direction, float)
    start = 3.0 * max(res.edge_px, sg) + 1.5
    length = max(2.0 * t + 6.0, 10.0)
    hv = 0.5 * t + 2.0 * sg + 0.5 * spread + 1.0
    half = start + length + hv + reach + 2
    x, y = res.xy
    crop, box = crop_gray(image, (x - half, y - half, x + half + 1, y + half + 1))
    sig, noise = window_signal(crop, table, spread)
    u = np.arange(start, start + length + 1e-9, 0.5)
    v = np.arange(-hv, hv + 1e-9, 0.5)
    S = sample_strip(sig, np.array([x - box[0], y - box[1]]), d, u, v)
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


def _weak_or_strong(image, table: Table, res: TipResult, alt, spread: float) -> TipResult:
    """The end through the weak signal (``res``) or the strong piece's own (``alt``)."""
    xy, d, smear = alt
    strong = refine_window(image, table, xy, d, spread=max(spread, smear), search="full")
    if not strong.ok:
        return res
    if not res.ok or not res.level > WEAK_LEVEL_FRACTION * strong.level:
        return strong
    return res


def _untrusted(res: TipResult, beyond: float) -> TipResult:
    """A full search's end with the sheet going on past it: its position kept, flagged, its
    error the stretch it may be short by."""
    t_err = max(res.err) + 2.0 * res.edge_px + 10.0
    return dataclasses.replace(
        res, status="tip_uncertain", err=(t_err, t_err), along_err=t_err,
        message=(f"end found at ({res.xy[0]:.0f}, {res.xy[1]:.0f}) by a full-frame search, but "
                 f"the sheet's signal goes on past it ({100 * beyond:.0f}% of the end's mass "
                 f"per length): a smeared end too faint to follow; not measured"))


def _overlap_err(res: TipResult, clear: float) -> TipResult:
    """An end lifted less than ``clear`` off the layer: its height is pulled towards the
    layer, by up to a quarter of the missing clearance (measured: 0.45 px at 1.8 px of lift
    with a 3.2 px clearance); the error across the table says so."""
    floor = 0.25 * (clear - res.height_px)
    ex, ey = res.err
    return dataclasses.replace(res, err=(ex, float(math.hypot(ey, floor))),
                               lateral_err=float(math.hypot(res.lateral_err, floor)))


def _level_ok(res: TipResult, level, table: Table) -> bool:
    """Whether an end's signal level is the sheet's (near the table the background filter
    sees the table's edge, and a tip on the table is fitted on the raw grey: no check)."""
    if not (level and np.isfinite(level)) or res.search == "flat" \
            or res.height_px <= 2 * geometry(table)[3]:
        return True
    return level / LEVEL_FACTOR < res.level < level * LEVEL_FACTOR


def locate_tip(image, table: Table, *, guess=None, direction=None, radius: float | None = None,
               spread: float = 0.0, level: float | None = None,
               liftoff_col: float | None = None, on_table: bool = False) -> TipResult:
    """The tip of the sheet in one frame.

    Parameters
    ----------
    image : ndarray
        The frame as stored (uint8/uint16/float in [0, 1], grey or RGB): only the windows
        looked at are converted to grey float.
    table : Table
        The lower layer's line (:func:`find_unfold_table`), fixed for a clip.
    guess, direction, radius : optional
        Predicted tip (x, y), the sheet's outward tangent there, and how far from it to look
        (px). Without a guess the whole frame is searched.
    spread : float
        Expected smear of the sheet across itself during the exposure (px).
    level : float, optional
        The sheet's signal level near its end in earlier frames (a check on the answer).
    liftoff_col : float, optional
        Column of the lift-off point; tells the sheet's two ends apart in a full search.
    on_table : bool
        The tip lay on the table in the last frame: look along the table line first.

    Returns
    -------
    TipResult
        ``status`` ``ok`` with ``search`` "tracked", "full" or "flat", or why not.

    Examples
    --------
    >>> from foldvision.synth.options import Curve
    >>> from foldvision.synth.render import render_frame
    >>> s = np.linspace(0.0, 1.0, 400)[:, None]
    >>> line = np.hstack([20 + 140 * s, 90 - 60 * s ** 2])            # ends at (160, 30)
    >>> img = render_frame([Curve(line, thickness_px=3.0, intensity=0.2)], size=(120, 200),
    ...                    dtype=np.float32)
    >>> r = locate_tip(img, Table(110.0, 0.0, 3.0, 0.7, -1, 0.0), guess=(158.0, 32.0),
    ...                direction=(0.76, -0.65), radius=10.0)
    >>> r.status, np.round(r.xy, 1).tolist()
    ('ok', [160.0, 30.0])
    """
    h, w = image.shape[:2]
    side = free_side(table, w)
    if liftoff_col is None:
        liftoff_col = default_liftoff(table, w)
    if guess is not None:
        d = np.asarray(direction, float)
        d = d / np.hypot(*d)
        radius = float(radius if radius is not None else 3 * table.thickness_px + 10)
        g = np.asarray(guess, float)
        near = lambda r: np.hypot(*(np.array(r.xy) - g)) < radius + table.thickness_px  # noqa: E731
        fside = 1 if d[0] + d[1] * table.slope > 0 else -1
        # the end where it was predicted (the usual case: one window, one fit)
        res = refine_window(image, table, g, d, spread=spread, search="tracked")
        if on_table or table.height(g) < 1.0:
            # it lay on the table in the last frame (or its motion runs into the table now:
            # it lands): it stays there unless the free fit finds its end off the layer (a
            # bounce). Below ``clear`` the end's band and the layer's overlap and the free
            # fit is pulled towards the layer (by up to 0.5 px, measured on a bouncing clip),
            # but the flat model would put the end on the layer, off by the whole lift
            clear = 0.5 * table.thickness_px + 2.0 * table.blur_px + 1.0
            # (with the sheet's own signal level: a noise "step" in the empty air above a
            # sheet at rest would otherwise pass for a bounce)
            lifted = res.ok and res.search != "flat" and res.height_px >= 1.0 and near(res) \
                and _level_ok(res, level, table)
            if lifted and res.height_px >= clear:
                return res
            fit, box = refine_flat(image, table, float(table.along(g)), fside, search="flat")
            flat = finish(fit, box, table, search="flat") if fit.ok else None
            # taking off from the table (not landing on it: a frame that holds the last of
            # the fall and the rest would read as lifted), and the same end as the one
            # along the table, within a pixel and half the blur (a sheet lying on the
            # table's edge can fool the free fit into a lift of a pixel: its end is then
            # found 2 px away, measured on a 1 px line)
            if on_table and lifted and (flat is None or abs(
                    float(table.along(np.array(res.xy)))
                    - float(table.along(np.array(flat.xy)))) < 1.0 + 0.5 * table.blur_px):
                return _overlap_err(res, clear)
            if flat is not None and near(flat):
                return flat
        if res.ok and np.hypot(*(np.array(res.xy) - g)) < radius and _level_ok(res, level, table):
            return res
        if table.height(g) < geometry(table)[3] + table.thickness_px:
            # coming down onto the table, and the free fit failed: it may have landed
            fit, box = refine_flat(image, table, float(table.along(g)), fside, search="flat")
            if fit.ok:
                flat = finish(fit, box, table, search="flat")
                if near(flat):
                    return flat
        # ... else the sheet pixel farthest along the tangent near the prediction
        cand, box = _local_candidate(image, table, guess, d, radius, spread, level)
        if cand is None:
            return TipResult("lost", f"no sheet within {radius:.0f} px of the predicted tip "
                             f"({guess[0]:.0f}, {guess[1]:.0f})", search="tracked", window=box)
        res = refine_window(image, table, cand[0], cand[1], spread=spread, search="tracked")
        jump = np.hypot(*(np.array(res.xy) - g)) if res.ok else 0.0
        if res.ok and jump > 2 * radius + table.thickness_px:
            return dataclasses.replace(res, status="lost", message=(
                f"the end found is {jump:.0f} px from the predicted tip ({guess[0]:.0f}, "
                f"{guess[1]:.0f}), farther than the search allows ({radius:.0f} px)"))
        if res.ok and not _level_ok(res, level, table):
            return dataclasses.replace(res, status="lost", message=(
                f"the end found near ({guess[0]:.0f}, {guess[1]:.0f}) has a signal level "
                f"{res.level:.3g}, not the sheet's {level:.3g}"))
        return res
    kind, cand, d, smear, alt = _full_candidate(image, table, liftoff_col, side)
    base_spread, spread = spread, max(spread, smear)
    if kind == "out":
        return TipResult("tip_out_of_frame", f"the sheet runs out of the frame at "
                         f"({cand[0]:.0f}, {cand[1]:.0f}); its end is not in the picture",
                         search="full")
    if kind == "air":
        res = refine_window(image, table, cand, d, spread=spread, search="full")
        if alt is not None:
            res = _weak_or_strong(image, table, res, alt, base_spread)
        if res.ok and res.search == "full":
            beyond = _sheet_beyond(image, table, res, spread)
            if beyond > BEYOND_FRACTION:
                return _untrusted(res, beyond)
        return res
    if kind == "layer":
        return TipResult("tip_on_layer", f"the sheet's end rests on the lower layer near "
                         f"({cand[0]:.0f}, {cand[1]:.0f}) and cannot be told from it",
                         search="full", extras={"rests_at": (float(cand[0]), float(cand[1])),
                                                "direction": (float(d[0]), float(d[1]))})
    if kind == "table":
        # the end is down near the table beyond the lift-off: still in the air, or landed
        res = refine_window(image, table, cand, d, spread=spread, search="full")
        if res.ok:
            return res
    start = cand[0] if kind == "table" else liftoff_col
    end = _flat_candidate(image, table, side, start)
    if end == "out":
        return TipResult("tip_out_of_frame", "the sheet lies along the table out of the frame",
                         search="flat")
    if end is None:
        return TipResult("no_sheet", "no sheet above the lower layer, nor along the table",
                         search="full")
    cosa = 1.0 / math.hypot(1.0, table.slope)
    fit, box = refine_flat(image, table, end / cosa, side, search="flat")
    if not fit.ok:
        return TipResult("no_sheet", f"no sheet end along the table near column {end:.0f} "
                         f"({fit.reason})", search="flat", window=box)
    return finish(fit, box, table, search="flat")
