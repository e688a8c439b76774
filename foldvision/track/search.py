"""One frame, no memory: the tip near a prediction, or anywhere in the frame."""
from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from ..io import to_gray_float
from ..kernels import Table
from .full_search import (BEYOND_FRACTION, faint_extent, full_candidate, sheet_beyond,
                          untrusted, weak_or_strong)
from .layer import default_liftoff, free_side
from .result import LEVEL_FACTOR, TipResult
from .window import (crop_gray, finish, geometry, pca_direction, refine_flat,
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


def _overlap_err(res: TipResult, clear: float) -> TipResult:
    """An end lifted less than ``clear`` off the layer: its height is pulled towards the
    layer, by up to a quarter of the missing clearance (measured: 0.45 px at 1.8 px of lift
    with a 3.2 px clearance); the error across the table says so."""
    floor = 0.25 * (clear - res.height_px)
    ex, ey = res.err
    return dataclasses.replace(res, err=(ex, float(math.hypot(ey, floor))),
                               lateral_err=float(math.hypot(res.lateral_err, floor)))


def _level_ok(res: TipResult, level, table: Table) -> bool:
    """Whether an end's signal is the sheet's: its step no sharper than the optics allow
    (a noise "step" fits narrower than the blur: measured 0.2 px against a 0.86 px blur, on
    a sheet at rest read as lifted by 2.4 px) and its level within LEVEL_FACTOR of the
    running one. Near the table the background filter sees the table's edge and lowers the
    level (measured: 0.35 of the sheet's at 0.25 px above the layer, on a bouncing clip), so
    there the factor is squared; a tip on the table is fitted on the raw grey: no check."""
    if res.search == "flat":
        return True
    if res.edge_px < 0.5 * table.blur_px:
        return False
    if not (level and np.isfinite(level)):
        return True
    factor = LEVEL_FACTOR if res.height_px > 2 * geometry(table)[3] else LEVEL_FACTOR ** 2
    return level / factor < res.level < level * factor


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
            why = (f"a step {res.edge_px:.2g} px wide, sharper than the optics' blur "
                   f"({table.blur_px:.2g} px)" if res.edge_px < 0.5 * table.blur_px else
                   f"a signal level {res.level:.3g}, not the sheet's {level:.3g}")
            return dataclasses.replace(res, status="lost", message=(
                f"the end found near ({guess[0]:.0f}, {guess[1]:.0f}) has {why}"))
        return res
    kind, cand, d, smear, alt = full_candidate(image, table, liftoff_col, side)
    base_spread, spread = spread, max(spread, smear)
    if kind == "out":
        return TipResult("tip_out_of_frame", f"the sheet runs out of the frame at "
                         f"({cand[0]:.0f}, {cand[1]:.0f}); its end is not in the picture",
                         search="full")
    if kind == "air":
        res = refine_window(image, table, cand, d, spread=spread, search="full")
        if alt is not None:
            res = weak_or_strong(image, table, res, alt, base_spread)
        if res.ok and res.search == "full":
            beyond = sheet_beyond(image, table, res, spread)
            if beyond > BEYOND_FRACTION:
                return untrusted(res, beyond, faint_extent(image, table, res, spread))
        return res
    if kind == "layer":
        return TipResult("tip_on_layer", f"the sheet's end rests on the lower layer near "
                         f"({cand[0]:.0f}, {cand[1]:.0f}) and cannot be told from it",
                         search="full", extras={"rests_at": (float(cand[0]), float(cand[1])),
                                                "direction": (float(d[0]), float(d[1]))})
    if kind == "table":
        # the end is down near the table beyond the lift-off: still in the air, or landed
        res = refine_window(image, table, cand, d, spread=spread, search="full")
        # ... unless the sheet goes on past the end found: then it is where the sheet comes
        # down to the table, and the end lies further along it (seen: 17-81 px short, on a
        # simulated sheet that lands in a wave)
        if res.ok and (res.search == "flat" or not sheet_beyond(image, table, res, spread)
                       > BEYOND_FRACTION):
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
    flat = finish(fit, box, table, search="flat")
    # the walk along the table finds an end lying on it, or one lifted off it by less than
    # the search's cut (a bouncing tip: the flat model put it on the table, up to 4.6 px
    # off): it is looked at as the tracker looks at a tip that lay on the table
    d = side * np.array([cosa, table.slope * cosa])
    again = locate_tip(image, table, guess=flat.xy, direction=d,
                       radius=3.0 * table.thickness_px + 10.0, liftoff_col=liftoff_col,
                       on_table=True)
    if not again.ok:
        return flat
    return again if again.search == "flat" else dataclasses.replace(again, search="full")
