"""The end of the sheet refined on a window of the frame: in the air, or lying on the table.

Only the window is converted to grey and filtered, so a tracked frame costs the window, not
the frame. In the air the signal is the morphological background-removed one of
:func:`foldvision.centerline.sheet_signal` (its kernel widened for a smeared, moving sheet);
on the table it is the raw grey level, which the table's edge does not distort.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..centerline import sheet_signal
from ..io import to_gray_float
from ..kernels import Table
from .profile import refine_end
from .result import ERR_FLOOR_PX, TipResult


def height_grid(table: Table, shape, x0: float = 0.0, y0: float = 0.0, scale: float = 1.0):
    """Height above the table line of every pixel of a (sub-sampled) window, float32."""
    h, w = shape
    cols = x0 + scale * np.arange(w, dtype=np.float32)[None, :]
    rows = y0 + scale * np.arange(h, dtype=np.float32)[:, None]
    hgt = (table.row0 + table.slope * cols - rows) / math.hypot(1.0, table.slope)
    return hgt.astype(np.float32)


def geometry(table: Table):
    """(thickness, blur, fitted length behind the end, height clear of the layer, reach of
    the background filter), px, from the lower layer."""
    t, sg = float(table.thickness_px), float(table.blur_px)
    back = max(4.0 * t, 20.0)                 # sheet behind the end used by the fit
    cut = t + 2.5 * sg + 1.0                  # above this the sheet is clear of the layer
    reach = int(np.ceil(t + 4 * sg)) + 3      # morphology's reach (sheet_signal's kernel)
    return t, sg, back, cut, reach


def window_signal(crop: np.ndarray, table: Table, spread: float):
    """sheet_signal with the background kernel widened for a smeared (moving) sheet."""
    t = float(table.thickness_px) + float(spread)
    return sheet_signal(crop, dataclasses.replace(table, thickness_px=t))


def crop_gray(image: np.ndarray, box) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """The window ``box`` = (x0, y0, x1, y1) of a stored frame as grey float, clipped to the
    frame, and the box it became."""
    h, w = image.shape[:2]
    x0, y0, x1, y1 = (int(max(0, box[0])), int(max(0, box[1])), int(min(w, box[2])),
                      int(min(h, box[3])))
    return to_gray_float(image[y0:y1, x0:x1]), (x0, y0, x1, y1)


def pca_direction(pts: np.ndarray, toward) -> np.ndarray | None:
    if len(pts) < 4:
        return None
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    d = vt[0]
    if np.dot(np.asarray(toward, float), d) < 0:
        d = -d
    return d


# ------------------------------------------------------------------------------ refinement


def finish(fit, box, table: Table, *, search: str, status: str = "ok", message: str = "",
           extras=None) -> TipResult:
    """A fit on the window ``box`` as a TipResult in frame pixels (errors floored)."""
    xy = fit.xy + np.array([box[0], box[1]], float)
    d = fit.direction
    ea, el = max(fit.along_err, ERR_FLOOR_PX), max(fit.lateral_err, ERR_FLOOR_PX)
    ax = math.hypot(ea * d[0], el * d[1])
    ay = math.hypot(ea * d[1], el * d[0])
    return TipResult(status, message, xy=(float(xy[0]), float(xy[1])), err=(ax, ay),
                     along_err=float(fit.along_err), lateral_err=float(fit.lateral_err),
                     direction=(float(d[0]), float(d[1])), height_px=float(table.height(xy)),
                     search=search, level=fit.level, edge_px=fit.edge_px, window=tuple(box),
                     extras=extras or {})


def refine_flat(image, table: Table, along_guess: float, side: int, *, search: str):
    """The end of a tip lying on the table, along the lower layer's line.

    The raw grey level is used (not the morphological signal, whose background is distorted
    where a band lies on the table's edge): across the strip above the table's surface the
    bare table shows the background, the sheet its own level, so the step is clean.
    """
    t, sg, back, _, reach = geometry(table)
    cosa = 1.0 / math.hypot(1.0, table.slope)
    d = side * np.array([cosa, table.slope * cosa])
    # the point of the line at this along coordinate
    x = along_guess * cosa
    p = np.array([x, table.row0 + table.slope * x])
    half = back + reach + 10
    crop, box = crop_gray(image, (p[0] - half, p[1] - half, p[0] + half + 1, p[1] + half + 1))
    sig = np.ascontiguousarray(table.polarity * crop, np.float32)   # the sheet positive
    local = p - np.array([box[0], box[1]], float)
    # n (d turned +90 deg) points down, towards the table, when side = +1; the strip covers
    # the band above the table's surface and the blur below it, where sheet and bare table
    # differ (below that, the table is the same with or without the sheet)
    lo, hi = -(0.5 * t + 3 * sg + 2.0), 0.5 * t + 2.0 * sg
    across = (lo, hi) if side > 0 else (-hi, -lo)
    fit = refine_end(sig, local, d, thickness=t, blur=sg, back=back, lateral=False,
                     across=across)
    B, S = table.levels[0], table.levels[1]
    expected = abs(S - B) * t if np.isfinite(B) and np.isfinite(S) else 0.0
    if fit.ok and not fit.level > 0.4 * expected:
        # a step in the table's texture, not the sheet's end: the band's contrast is missing
        fit = dataclasses.replace(fit, ok=False, reason="step_too_weak")
    if fit.ok:   # the height is the line's: as uncertain as the line is
        fit = dataclasses.replace(fit, lateral_err=max(float(table.rms_px), ERR_FLOOR_PX))
    return fit, box


def refine_window(image, table: Table, xy, d, *, spread: float, search: str,
                  status="ok", message="", extras=None) -> TipResult:
    """Refine a rough end on a window of the frame; switch to the flat model on the table."""
    t, sg, back, _, reach = geometry(table)
    half = back + 0.5 * spread + reach + 10   # the fit's strip, and the filter's reach past it
    crop, box = crop_gray(image, (xy[0] - half, xy[1] - half, xy[0] + half + 1, xy[1] + half + 1))
    sig, _ = window_signal(crop, table, spread)
    local = np.asarray(xy, float) - np.array([box[0], box[1]], float)
    fit = refine_end(sig, local, d, thickness=t, blur=sg, back=back, spread=spread)
    if not fit.ok:
        if fit.reason == "out_of_frame":
            return TipResult("tip_out_of_frame", f"the sheet's end near ({xy[0]:.0f}, "
                             f"{xy[1]:.0f}) is beyond the frame's edge, or too near it for the "
                             f"profile past the end to be seen", search=search, window=box)
        return TipResult("lost", f"no sheet end near ({xy[0]:.0f}, {xy[1]:.0f}): {fit.reason}",
                         search=search, window=box)
    res = finish(fit, box, table, search=search, status=status, message=message, extras=extras)
    if res.height_px < -(0.5 * t + 1.0):
        return TipResult("lost", f"the end found near ({xy[0]:.0f}, {xy[1]:.0f}) lies below "
                         f"the lower layer ({res.height_px:.1f} px): not the sheet's",
                         search=search, window=box)
    if res.height_px < 1.0:
        # down on the table (or nearly): the end is looked for along the table's line, whose
        # height it has (the background filter, which sees the table's edge there, is not
        # to be trusted for the lateral position, nor, at a landing, for the direction)
        side = 1 if res.direction[0] + res.direction[1] * table.slope > 0 else -1
        ffit, fbox = refine_flat(image, table, float(table.along(np.array(res.xy))), side,
                                  search="flat")
        if ffit.ok:
            return finish(ffit, fbox, table, search="flat", status=status, message=message,
                           extras=extras)
        if res.height_px < 0.0:
            return TipResult("lost", f"the end found near ({xy[0]:.0f}, {xy[1]:.0f}) is at the "
                             f"table, but no end shows along it ({ffit.reason})",
                             search=search, window=box)
    return res
