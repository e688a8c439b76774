"""Is the reported tip the sheet's end? The sheet's signal must stop there.

The tip is read from the column model's upper band (:func:`foldvision.tip_step.locate_tip`),
which can lose a resting end that is still there: on a thin sheet whose layer thickness was
over-read (2.6 px for 1 px) the model's band cannot sit as low as the resting stretch, and
a resting stretch's amplitude can sag to half the free sheet's; the first fall then lies
tens of pixels before the end, and b and delta come out 20-50% short with every fit content
(``python -m foldvision.bench.flat_ends``). A model-free observable says so: a blur
conserves intensity, so the contrast summed across the layer's band per column (in units of
the sheet's contrast: a thickness in px) does not depend on the blur or on a misread
thickness. Past the real end it falls to the bare layer's, as under the loop (where the
sheet is far above); if over several blur widths past the reported tip it stays well above
that, at a sizeable share of the sheet's own excess just before the tip, the sheet goes on:
the tip is not the end, and the frame is not a measurement.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .fastmedian import median, row_median

#: status of a frame whose sheet's signal goes on past the reported tip
TIP_NOT_END = "tip_not_end"
#: the stretch past the tip that is checked, in blur widths (beyond the end's blurred cap)
STRETCH_BLURS = 8.0
#: past the tip, the excess over the bare layer may be at most this share of the excess
#: just before it: a resting end that goes on carries the sheet's whole thickness (share ~1),
#: half of it where its amplitude sags; a real end, none. On the flat-ends bench (seeds 11
#: and 12) real ends kept -0.15..0.19 of it, lost ones 0.90-1.02 and the sagging one 0.55
CONTINUE_SHARE = 0.4
#: and the continuation must stand this many standard errors above the bare layer (the
#: share alone would act on noise where the sheet before the tip reads faint)
N_SIGMA = 4.0


@dataclass(frozen=True)
class TipCheck:
    success: bool
    status: str            # "ok" or TIP_NOT_END
    message: str
    excess_before: float   # summed contrast above the bare layer's (px of sheet), before the tip
    excess_after: float    # the same past the tip
    excess_se: float       # standard error of excess_after


def _profiles(gray, row0, slope, u_cols, r):
    n = np.array([slope, -1.0]) / np.hypot(1.0, slope)
    tang = np.array([1.0, slope]) / np.hypot(1.0, slope)
    px = (u_cols[:, None] * tang[0] + r[None, :] * n[0]).astype(np.float32)
    py = (row0 + u_cols[:, None] * tang[1] + r[None, :] * n[1]).astype(np.float32)
    return cv2.remap(np.asarray(gray, np.float32), px, py, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE).astype(float)


def summed_contrast(gray, *, row0, slope, u_cols, height, contrast, step=0.5):
    """Per column at ``u_cols`` (px along the line ``row0 + slope x``), the image summed from
    the line up to ``height`` px above it, less the column's own background (the median of
    the 4 px above the window), over ``contrast`` (sheet minus background): px of sheet."""
    u_cols = np.asarray(u_cols, float)
    r = np.arange(0.0, height, step)
    # the window and the background rows in one sampling pass (and one float copy of the
    # frame): remap reads each point on its own, so the values are those of two passes
    Yall = _profiles(gray, row0, slope, u_cols, np.concatenate([r, np.arange(height + 1.0, height + 5.0, step)]))
    Y = Yall[:, :r.size]
    bg = row_median(Yall[:, r.size:])
    return (Y - bg[:, None]).sum(axis=1) * step / contrast


def _robust(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size < 3:
        return np.nan, np.nan
    m = median(x)
    se = 1.4826 * median(np.abs(x - m)) * 1.2533 / np.sqrt(x.size)   # the median's error
    return m, se


def _clear(u_cols, trace_u, trace_v, floor):
    """Which columns the traced sheet does not cross below ``floor`` (its lower face,
    centre height less t/2, within a pixel of the column)."""
    if trace_u is None or len(trace_u) == 0:
        return np.ones(len(u_cols), bool)
    tu, tv = np.asarray(trace_u, float), np.asarray(trace_v, float)
    low = tu[tv < floor]
    if low.size == 0:
        return np.ones(len(u_cols), bool)
    return np.min(np.abs(np.asarray(u_cols, float)[:, None] - low[None, :]), axis=1) > 1.0


def check_tip(gray, *, row0, slope, contrast, thickness_px, blur_px, u_tip, tip_dir, trace_u, trace_v,
              width=None) -> TipCheck:
    """Check that the sheet ends at ``u_tip`` (px along the layer's line ``row0 + slope x``,
    the end towards ``tip_dir``): the contrast summed over a window from the line up to a
    resting end's upper face and its blur (1.5 t + 3 blur + 2 px), past the end's blurred
    cap (t/2 + 2 blur + 1 px) over STRETCH_BLURS blur widths (at least 6 px), against the
    same just before the tip and on the bare layer under the traced loop (``trace_u``,
    ``trace_v``: its centreline's heights above the line). Columns that the traced sheet
    crosses within 3 blur of the window (a teardrop's loop overhangs its end) are left out
    past the tip and as bare layer. ``contrast``: the sheet's grey minus the background's.
    ``width``: the image width (px, columns off the image are left out)."""
    t, s = float(thickness_px), max(float(blur_px), 0.3)
    if not (np.isfinite(contrast) and abs(contrast) > 0 and np.isfinite(u_tip)):
        return TipCheck(True, "ok", "not checked (no contrast or tip)", np.nan, np.nan, np.nan)
    height = 1.5 * t + 3.0 * s + 2.0
    floor = height + 0.5 * t + 3.0 * s + 4.0          # the background rows and the sheet's blur
    cap = 0.5 * t + 2.0 * s + 1.0
    L = max(STRETCH_BLURS * s, 6.0)
    after = u_tip + tip_dir * np.arange(cap, cap + L, 1.0)
    before = u_tip - tip_dir * np.arange(cap, cap + L, 1.0)
    tu = np.asarray(trace_u, float)
    bare = np.arange(np.min(tu), np.max(tu), 3.0) if tu.size else np.array([])
    after = after[_clear(after, trace_u, trace_v, floor)]
    # (and not by the end: the untraced descent and the end itself lie there, under a
    # teardrop's overhang too)
    bare = bare[_clear(bare, trace_u, trace_v, floor) & (tip_dir * (bare - u_tip) < -(cap + 2.0 * L))]
    cols = {"after": after, "before": before, "bare": bare}
    if width is not None:
        xs = {k: v / np.hypot(1.0, slope) for k, v in cols.items()}
        cols = {k: v[(xs[k] > 2) & (xs[k] < width - 3)] for k, v in cols.items()}
    if min(c.size for c in cols.values()) < 5:
        return TipCheck(True, "ok", "not checked (too few columns in the frame)", np.nan, np.nan, np.nan)
    # one sampling pass for the three stretches
    summed = summed_contrast(gray, row0=row0, slope=slope, u_cols=np.concatenate(list(cols.values())),
                             height=height, contrast=contrast)
    ends = np.cumsum([0] + [c.size for c in cols.values()])
    f = {k: _robust(summed[a:b]) for k, a, b in zip(cols, ends[:-1], ends[1:])}
    bare, bare_se = f["bare"]
    ex_b = f["before"][0] - bare
    ex_a = f["after"][0] - bare
    se = float(np.hypot(f["after"][1], bare_se))
    if ex_a > CONTINUE_SHARE * ex_b and ex_a > N_SIGMA * se and ex_b > 0:
        return TipCheck(False, TIP_NOT_END,
                        f"the sheet's signal goes on past the reported tip: over {L:.0f} px past its end "
                        f"the layer carries {ex_a:.2f} +- {se:.2f} px of sheet above the bare layer's "
                        f"(just before the tip {ex_b:.2f}): the end lies further on, not found",
                        float(ex_b), float(ex_a), se)
    return TipCheck(True, "ok", "ok", float(ex_b), float(ex_a), se)
