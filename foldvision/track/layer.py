"""The clip's lower layer: its line (found once for the clip) and where the sheet leaves it."""
from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from ..centerline import sheet_signal
from ..io import to_gray_float
from ..kernels import Table
from ..segment import find_table
from .result import NAN
from .window import crop_gray, geometry, height_grid


def free_side(table: Table, width: int) -> int:
    """+1 if the lower layer enters from the left edge (the fold lies to its right), else -1."""
    first, last = table.layer_columns
    if not (np.isfinite(first) and np.isfinite(last)):
        return 1
    return 1 if first <= (width - 1) - last else -1


def default_liftoff(table: Table, width: int) -> float:
    """Rough lift-off column: where the lower layer's band ends (biased past the true
    lift-off by the tangential take-off; :func:`estimate_liftoff` does better)."""
    first, last = table.layer_columns
    return float(last if free_side(table, width) > 0 else first)


#: frames the clip's lower layer is looked for on, spread over the clip
TABLE_FRAMES = 5
#: a line's band stands out from the background and the table if its contrast with each is
#: at least this fraction of the table's: a line fitted along the bare table's edge has the
#: background's level for its "sheet" (measured: 0.004 of the table's contrast, against 1.5
#: on the layer), one inside the table's top the table's (0.01)
LAYER_CONTRAST = 0.2


def frame_table(image, *, pad: int = 64) -> tuple[Table | None, str]:
    """:func:`~foldvision.segment.find_table` on one frame, padded by repeating its edge rows
    when the table is too near the frame's edge for it (it needs about 60 px of frame on
    both sides of the line; unfolding footage often has the table near the bottom edge)."""
    gray = to_gray_float(image)
    # no refit of a slid fit at the bounded grey: the clip drops a slid frame's line
    # (:func:`on_layer`) and takes the others (find_table's ``bound_slid_grey``)
    table, why = find_table(gray, bound_slid_grey=False)
    if table is None:
        padded = cv2.copyMakeBorder(gray, pad, pad, 0, 0, cv2.BORDER_REPLICATE)
        table, why2 = find_table(padded, bound_slid_grey=False)
        if table is not None:
            return dataclasses.replace(table, row0=table.row0 - pad), "ok"
        why = f"{why}; padded: {why2}"
    return table, why


def on_layer(table: Table) -> bool:
    """Whether a line found on one frame can be the lower layer's: its band's grey a real
    level (a fit that collapsed to a band of no thickness reads -22 on a [0, 1] scale)."""
    S = float(table.levels[1])
    return not np.isfinite(S) or -0.5 <= S <= 1.5


def contrasted(table: Table) -> bool:
    """Whether a line's band stands out from both the background and the table
    (:data:`LAYER_CONTRAST`): then its thickness was measured on the band. A band of the
    background's grey is the table's edge, one of the table's grey the table's top (seen:
    2.5 px below the layer, on frames before release), the thickness a guess in both (a thin
    sheet under the blur often reads so: its line is still the layer's if the thickness is
    right, the layer lying on the table)."""
    B, S, T = (float(v) for v in table.levels)
    step = abs(T - B)
    return bool(np.isfinite(B + S + T) and abs(S - B) >= LAYER_CONTRAST * step
                and abs(S - T) >= LAYER_CONTRAST * step)


def clip_table(frames, *, picks: int = TABLE_FRAMES, tries: int = 3):
    """The lower layer's line for a clip: :func:`find_unfold_table` on ``picks`` readable
    frames spread over it (its first and last among them). A pick where no layer line is
    found is replaced by its neighbour towards the clip's middle (up to ``tries`` frames):
    a clip's last frame, the sheet flat over the whole table, gives the best line, and
    losing it to one bad fit costs the most. ``frames`` is a sequence of objects with
    ``ok`` and ``image``; returns ``(table, why, positions used)``."""
    n = len(frames)
    found, used, why = [], [], "no readable frame"
    for p in sorted({int(round(v)) for v in np.linspace(0, n - 1, min(n, picks))}):
        step = 1 if p < n / 2 else -1
        tried = 0
        # unreadable frames are skipped, not counted (a few more positions are allowed)
        for q in range(p, p + step * (tries + 10), step):
            if tried >= tries or not 0 <= q < n:
                break
            f = frames[q]
            if q in used or not f.ok:
                continue
            tried += 1
            table, why = frame_table(f.image)
            if table is not None and on_layer(table):
                found.append(table)
                used.append(q)
                break
            if table is not None:
                why = f"the line found on frame {q} is not on the lower layer"
    if not found:
        return None, why, used
    table, why = combine_tables(found)
    return with_fold_side(table, frames), why, used


#: the clip's first readable frames the fold's side and foot are read on
SIDE_FRAMES = 3


def fold_foot(image, table: Table) -> tuple[int, float] | None:
    """Which side of the lower layer's end the fold lies on, and its foot's column, from
    the sheet where it comes down to the layer (``(side, column)``, side as
    :func:`free_side`; None if the sheet touches down nowhere in the frame).

    Near a contact the sheet rises away from it towards the fold: at the foot (the lift-off)
    it leaves the layer for the fold's side, and before release the tip resting on the layer
    is reached by the loop from that side too. So each piece of the sheet in a band just
    above the layer that comes down to it leans one way from its lowest point, and the
    foot is the contact farthest that way. The band fits of the layer cannot say this: a
    thin sheet on the table reads as the table's edge all along it, layer or not (seen:
    the layer "from column 4 to 428" on a 432 px frame whose layer ends at 140).
    """
    t, sg, _, cut, reach = geometry(table)
    h, w = image.shape[:2]
    top_h = cut + 4.0 * t + 8.0                       # the band's top, above the line
    rows = table.row0 + table.slope * np.array([0.0, w - 1.0])
    crop, box = crop_gray(image, (0, float(rows.min()) - top_h - reach - 2, w,
                                  float(rows.max()) + reach + 2))
    if crop.shape[0] < 4:
        return None
    sig, noise = sheet_signal(crop, table)
    hh = height_grid(table, sig.shape, box[0], box[1])
    band = (hh > cut) & (hh < top_h)
    strong = band & (sig > 6.0 * noise)
    if strong.sum() < 10:
        return None
    peak = float(np.quantile(sig[strong], 0.9))
    mask = band & (sig > max(0.5 * peak, 6.0 * noise))
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    votes = []
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] < max(10.0, 3.0 * t):
            continue
        ys, xs = np.nonzero(lab == k)
        hk = hh[ys, xs]
        if hk.min() > cut + 2.0 * sg + 2.0:
            continue                      # not down at the layer (an end in the air)
        low = float(np.mean(xs[hk <= hk.min() + 1.0])) + box[0]
        lean = float(np.mean(xs)) + box[0] - low
        if abs(lean) > t:
            votes.append((int(np.sign(lean)), low, xs.size))
    if not votes:
        return None
    weight = sum(sd * m for sd, _, m in votes)
    if weight == 0:
        return None
    side = 1 if weight > 0 else -1
    lows = [lo for sd, lo, _ in votes if sd == side]
    return side, float(max(lows) if side > 0 else min(lows))


def with_fold_side(table: Table, frames, *, n: int = SIDE_FRAMES) -> Table:
    """``table`` with the layer's extent ending at the fold's foot (:func:`fold_foot` on the
    clip's first readable frames, the side their majority's, the foot their median), so
    that :func:`free_side` and :func:`default_liftoff` follow the fold; unchanged if no frame
    shows the sheet coming down to the layer. ``frames`` holds frames (``ok``, ``image``)
    or images."""
    got = []
    for f in frames[: 4 * n]:
        image = f if isinstance(f, np.ndarray) else (f.image if f.ok else None)
        if image is not None:
            r = fold_foot(image, table)
            if r is not None:
                got.append(r)
            if len(got) >= n:
                break
    if not got:
        return table
    side = 1 if sum(sd for sd, _ in got) > 0 else -1
    foot = float(np.median([c for sd, c in got if sd == side]))
    first, last = table.layer_columns
    if side > 0:
        cols = (float(first) if np.isfinite(first) and first < foot else 0.0, foot)
    else:
        cols = (foot, float(last) if np.isfinite(last) and last > foot else foot)
    return dataclasses.replace(table, layer_columns=cols)


def find_unfold_table(images, *, pad: int = 64) -> tuple[Table | None, str]:
    """The lower layer's line for a clip (the camera and table are fixed): found on each
    of ``images`` (a few frames spread over the clip, its first frame first:
    :func:`frame_table`), combined (:func:`combine_tables`), the layer's end set from the
    fold in the first image (:func:`with_fold_side`)."""
    found, why = [], "no frame given"
    for image in images:
        table, why = frame_table(image, pad=pad)
        if table is not None:
            found.append(table)
    if not found:
        return None, why
    table, why = combine_tables(found)
    return with_fold_side(table, list(images[:1]), n=1), why


def combine_tables(found: list[Table]) -> tuple[Table | None, str]:
    """One line for the clip from lines found on several of its frames."""
    # lines not on the layer (the bare table's edge, a collapsed fit) are left out, unless
    # that leaves none
    found = [t for t in found if on_layer(t)] or found
    # a line that scatters far more than the others did not find the layer (the table's bare
    # edge, a shadow): keep the consistent ones
    rms = np.array([t.rms_px for t in found])
    found = [t for t, r in zip(found, rms) if r <= max(0.3, 3.0 * float(np.median(rms)))]
    # a line fitted where the fold's end still lies on the lower layer sees two layers: it
    # reads about twice as thick and half a layer high (measured: 10.2 px against 5.1 px,
    # 2.5 px high, on a frame before release); the layer's thickness is a property of the
    # sheet, the same on every frame, so lines far from the median thickness are dropped
    # (under the blur only thickness x contrast is measured, so compare no finer than the
    # blur). The median is that of the lines whose band stands out from the background,
    # when there are any; the others' thickness is not measured on the band, and their
    # centre is off by half its error (seen: 6.0 px against 4.1 on the first frames of a
    # tilted clip), so they are held to a closer tolerance
    thick = np.array([max(t.thickness_px, 2.0 * t.blur_px) for t in found])
    seen = np.array([contrasted(t) for t in found])
    med = float(np.median(thick[seen] if seen.any() else thick))
    tol = np.where(seen, 0.35 * med + 0.5, 0.15 * med + 0.3)
    found = [t for t, th, tl in zip(found, thick, tol) if abs(th - med) <= tl]
    # one line through all of them, each sampled along the stretch where its layer shows
    # (a line found on a short stretch of layer has a poorly known slope), robustly
    xs, ys = [], []
    for t in found:
        first, last = t.layer_columns
        c = np.linspace(first, last, max(2, int((last - first) / 8)))
        xs.append(c)
        ys.append(t.row0 + t.slope * c)
    x, y = np.concatenate(xs), np.concatenate(ys)
    # start from the lines that agree with the median one: a line found on the bare table
    # beside the layer (a thickness lower) would otherwise pull the first fit half-way and
    # widen the robust scale enough to be kept (seen: 11.6 px off on one of three frames)
    # (the reference is that of the lines whose band stands out, when there are any; the
    # others must agree more closely: a band of the table's grey inside its top sat 2.5 px
    # below the layer and pulled the line's slope)
    width = max(float(np.max(x)), 1.0)
    mid_rows = np.array([t.row0 + t.slope * width / 2 for t in found])
    seen = np.array([contrasted(t) for t in found])
    ref = float(np.median(mid_rows[seen] if seen.any() else mid_rows))
    agree = [abs(r - ref) <= (1.0 + 0.5 * t.thickness_px if c or not seen.any() else
                              0.5 + 0.25 * t.thickness_px)
             for t, r, c in zip(found, mid_rows, seen)]
    keep = np.concatenate([np.full(c.size, a) for c, a in zip(xs, agree)])
    for _ in range(4):
        slope, row0 = np.polyfit(x[keep], y[keep], 1)
        res = y - (row0 + slope * x)
        scale = max(1.4826 * float(np.median(np.abs(res[keep]))), 0.05)
        keep = np.abs(res) < 4.0 * scale
    rms_all = float(np.sqrt(np.mean(res[keep] ** 2)))
    # what describes the layer (its extent, thickness, blur, levels) from the lines that
    # agree with the clip's line (most of their samples kept), each a median over them: a
    # line found beside the layer, or a fit gone wrong on one frame, says nothing of it
    bounds = np.cumsum([0] + [c.size for c in xs])
    mine = [t for t, a, b in zip(found, bounds[:-1], bounds[1:]) if keep[a:b].mean() > 0.5]
    mine = mine or found
    best = mine[int(np.argmax([t.layer_columns[1] - t.layer_columns[0] for t in mine]))]
    # the layer's extent: the shortest seen (a flat sheet after impact lengthens it)
    first = max(t.layer_columns[0] for t in mine)
    last = min(t.layer_columns[1] for t in mine)
    levels = tuple(float(v) for v in np.median(np.array([t.levels for t in mine], float), 0))
    best = dataclasses.replace(
        best, row0=float(row0), slope=float(slope),
        rms_px=max(float(np.median([t.rms_px for t in mine])), rms_all),
        thickness_px=float(np.median([t.thickness_px for t in mine])),
        blur_px=float(np.median([t.blur_px for t in mine])), levels=levels,
        layer_columns=(first, last) if first <= last else best.layer_columns)
    return best, "ok"


def estimate_liftoff(image, table: Table, side: int | None = None) -> dict:
    """Where the sheet leaves the lower layer, from the shape of the sheet near its foot.

    A free contact carries no moment, so the height above the layer rises as a cube of the
    distance from the lift-off, h = k (x - x0)^3 (the fold kernel's cubic onset); the cube
    root of the heights of the sheet's centroid, column by column, between the layer's top
    and a few thicknesses above it, is a straight line crossing zero at x0. Returns a dict
    with ``column``, ``err_px`` (one sigma), ``n_columns``, ``method`` and ``status``.

    The cubic holds over a stretch that shrinks in height as the sheet opens (the heights
    near the foot scale with what is left of the fold), so the estimate is best on the
    clip's first frames, where the pipeline takes it.
    """
    t, sg, _, cut, reach = geometry(table)
    h, w = image.shape[:2]
    side = free_side(table, w) if side is None else side
    end = default_liftoff(table, w)
    span = 12 * t + 60
    x0, x1 = (end - span, end + 3 * span) if side > 0 else (end - 3 * span, end + span)
    rows = table.row0 + table.slope * np.array([x0, x1])
    top = float(rows.min()) - (cut + 8 * t + 30)
    crop, box = crop_gray(image, (x0, top - reach, x1, float(rows.max()) + reach + 2))
    sig, noise = sheet_signal(crop, table)
    hmax = cut + 3 * t + 6
    hh = height_grid(table, sig.shape, box[0], box[1])
    half = 0.5 * t + 2 * sg + 1           # the sheet's profile across a column
    layer_top = 0.5 * t + 2 * sg          # where the lower layer's profile ends
    pts = []
    for j in range(sig.shape[1]):
        col, hc = sig[:, j], hh[:, j]
        band = (hc > cut) & (hc < hmax)
        if band.sum() < 3:
            continue
        v = np.where(band, col, 0.0)
        k = int(np.argmax(v))
        if v[k] < 6 * noise:
            continue
        win = np.abs(hc - hc[k]) <= half
        # the whole profile clear of the layer's and inside the band: else it is cut off
        if not (hc[win].min() > layer_top and hc[win].max() < hmax):
            continue
        wv = np.clip(col[win] - 0.2 * v[k], 0, None)
        if wv.sum() <= 0:
            continue
        pts.append((box[0] + j, float(np.sum(wv * hc[win]) / wv.sum())))
    out = {"method": "cubic onset of the sheet's height near its foot", "column": NAN,
           "err_px": NAN, "n_columns": len(pts), "status": "failed"}
    if len(pts) < 6:
        out["message"] = f"only {len(pts)} columns show the sheet near its foot"
        return out
    P = np.array(pts)
    # the foot side only: the run of columns nearest the layer's end, rising away from it
    order = np.argsort(P[:, 0] * side)
    P = P[order]
    jumps = np.flatnonzero(np.abs(np.diff(P[:, 0])) > 3)
    if jumps.size:
        P = P[: jumps[0] + 1]
    if len(P) < 6:
        out["message"] = "the sheet near its foot is too short to fit"
        return out
    x, cbrt = P[:, 0], np.cbrt(P[:, 1])
    A = np.stack([np.ones_like(x), x], 1)
    coef, *_ = np.linalg.lstsq(A, cbrt, rcond=None)
    res = cbrt - A @ coef
    s2 = float(res @ res) / max(1, len(x) - 2)
    cov = s2 * np.linalg.inv(A.T @ A)
    a, b = coef
    col = -a / b
    # d col = -da/b + a db/b^2
    g = np.array([-1.0 / b, a / b ** 2])
    err = float(np.sqrt(max(g @ cov @ g, 0.0)))
    # the model's own error: how far a quadratic in the cube root (a quartic correction to
    # the cubic onset) moves the root
    q = np.polyfit(x - col, cbrt, 2)
    roots = np.roots(q).real[np.isreal(np.roots(q))] + col if q[0] != 0 else np.array([col])
    shift = float(np.min(np.abs(roots - col))) if roots.size else float(np.ptp(x))
    err = float(np.hypot(err, shift))
    out.update(column=float(col), err_px=err, status="ok", message=(
        f"{len(x)} columns from {x.min():.0f} to {x.max():.0f}; a quartic correction moves "
        f"it by {shift:.2g} px"))
    return out
