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


def find_unfold_table(images, *, pad: int = 64) -> tuple[Table | None, str]:
    """The lower layer's line for a clip (the camera and table are fixed): found on each
    of ``images`` (a few frames spread over the clip) and the median one kept.

    :func:`~foldvision.segment.find_table` needs about 60 px of frame on both sides of the
    line; a table near the frame's edge (common in unfolding footage, where the sheet sweeps
    the height of the frame) is found on the frame padded by repeating its edge rows.
    """
    found, why = [], "no frame given"
    for image in images:
        gray = to_gray_float(image)
        table, why = find_table(gray)
        if table is None:
            padded = cv2.copyMakeBorder(gray, pad, pad, 0, 0, cv2.BORDER_REPLICATE)
            table, why2 = find_table(padded)
            if table is not None:
                table = dataclasses.replace(table, row0=table.row0 - pad)
            else:
                why = f"{why}; padded: {why2}"
        if table is not None:
            found.append(table)
    if not found:
        return None, why
    # a line that scatters far more than the others did not find the layer (the table's bare
    # edge, a shadow): keep the consistent ones
    rms = np.array([t.rms_px for t in found])
    found = [t for t, r in zip(found, rms) if r <= max(0.3, 3.0 * float(np.median(rms)))]
    # a line fitted where the fold's end still lies on the lower layer sees two layers: it
    # reads about twice as thick and half a layer high (measured: 10.2 px against 5.1 px,
    # 2.5 px high, on a frame before release); the layer's thickness is a property of the
    # sheet, the same on every frame, so lines far from the median thickness are dropped
    # (under the blur only thickness x contrast is measured, so compare no finer than the blur)
    thick = np.array([max(t.thickness_px, 2.0 * t.blur_px) for t in found])
    med = float(np.median(thick))
    found = [t for t, th in zip(found, thick) if abs(th - med) <= 0.35 * med + 0.5]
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
    width = max(float(np.max(x)), 1.0)
    mid_rows = np.array([t.row0 + t.slope * width / 2 for t in found])
    ref = float(np.median(mid_rows))
    agree = [abs(r - ref) <= 1.0 + 0.5 * t.thickness_px for t, r in zip(found, mid_rows)]
    keep = np.concatenate([np.full(c.size, a) for c, a in zip(xs, agree)])
    for _ in range(4):
        slope, row0 = np.polyfit(x[keep], y[keep], 1)
        res = y - (row0 + slope * x)
        scale = max(1.4826 * float(np.median(np.abs(res[keep]))), 0.05)
        keep = np.abs(res) < 4.0 * scale
    best = found[int(np.argmax([t.layer_columns[1] - t.layer_columns[0] for t in found]))]
    rms_all = float(np.sqrt(np.mean(res[keep] ** 2)))
    # the layer's extent: the shortest seen (a flat sheet after impact lengthens it)
    first = max(t.layer_columns[0] for t in found)
    last = min(t.layer_columns[1] for t in found)
    best = dataclasses.replace(
        best, row0=float(row0), slope=float(slope),
        rms_px=max(float(np.median([t.rms_px for t in found])), rms_all),
        thickness_px=float(np.median([t.thickness_px for t in found])),
        blur_px=float(np.median([t.blur_px for t in found])),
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
