"""Frame -> the substrate line (the lower layer's centreline), its tilt, the sheet's polarity,
thickness and edge blur. No files here; images in, arrays out.

Why a profile model and not a threshold: the lower layer lies on the table's edge, so its
intensity profile is a band sitting on a step (background above, table below). The centroid
or a threshold of that profile is pulled towards the table by the step; this is what leaves
a textbook pipeline's baseline 0.2 to 1 px off. Here each sampled column's profile is fitted
with the exact picture, a blurred band on a blurred step:

    I(r) = B + (S - B) Phi((r - r_t) / sigma) + (T - S) Phi((r - r_b) / sigma),

(B background, S sheet, T table; r_t, r_b the band's top and bottom edges, the bottom one
being the table's surface). Pass 1 fits each sampled column on its own (batched
Levenberg-Marquardt) to find the polarity's band, rough levels and the stretch of columns
where the layer lies; then one joint fit shares the line, the thickness and the blur over
many columns (:mod:`foldvision.substrate`).

Which columns: the loop above the table says on which side of it the layer runs (the
fold's bulb, at the lift-off, is the loop's tall end; the free end comes down onto the
layer: :func:`foldvision.sheet_above._layer_side`). The layer's columns are those on that
side up to the middle of the loop's span; the bare table beyond the bulb joins the fit as
a plain step at the layer's bottom edge (the sheet lies on the table: one surface). That
step fixes the bottom edge where the sheet's grey is the table's, or lies between the
background's and the table's (a stair, no band: pass 1 finds nothing and the layer's
columns come from the loop's shape alone). Each layer column is then checked against a fit
of the outer half of the stretch between the frame's edge and the loop (the free end's
tail and a resting end lie on or just above the layer nearer the loop), and a band that
does not carry the loop's cross-section signal t (S - B) is no layer (``no_table``).
Where the side is not known (no clear loop, as in an unfolding clip) the longest run of
pass-1 columns that agree with the joint fit is used, with the loop's thickness as a prior
where the bottom edge hides.

Measured on the random study's 200 frames (``python -m foldvision.bench.table_study
--n 200 --seed 0``): 199 lines right (within 0.3 px, thickness neither collapsed nor
over-read; 193 before the sheet's grey was bounded after a sub-blur slide and a thin
loop's pieces joined, 187 before the first guesses were made robust, 150 before the side
and the bare table), the other a 0.52 px bright sheet read 2.0 px thick, its line 0.36 px
high, until the columns where the free end rests on the layer were dropped
(:mod:`foldvision.layer_signal`; now 200, that one 0.61 px thick, 0.01 px off); |line
offset| median 0.012 px, p90 0.053 px over the 200 fitted (0.061 before); the coarse vote's
tilt within 0.27 deg on 90% (1.76 before its bins were spread). Cost about 100-130 CPU ms
a frame at the median (under load; 5% over the version before the grey bound, paired), so
the pipeline finds the table once per scene (the camera and table are fixed) and reuses it
for every frame.
"""
from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from .column_fit import fit_columns, seed_extreme, seed_step_excess
from .kernels import Table
from .layer_fits import bare_columns, fit_from_starts, from_the_edge, layer_columns, stands_out
from .layer_signal import without_second_sheet
from .sheet_above import sheet_above_table
from .substrate import centre_scatter, column_offsets, fit_layer_line


def _coarse_line(gray: np.ndarray, max_tilt_deg: float) -> tuple[float, float, float]:
    """Angle and row (at the centre column) of the strongest long near-horizontal edge
    structure, from a Hough-like vote of the strongest vertical-gradient pixels."""
    small = cv2.resize(gray, (gray.shape[1] // 2, gray.shape[0] // 2), interpolation=cv2.INTER_AREA)
    g = cv2.GaussianBlur(small, (0, 0), 1.0)
    gy = np.abs(cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3))
    gx = np.abs(cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3))
    mag = gy * (gy > 2.0 * gx)                      # near-horizontal edges only
    sample = mag[::4, ::4]
    sample = sample[sample > 0]
    if sample.size < 20:
        return np.nan, np.nan, 0.0
    thr = np.partition(sample, int(0.97 * (sample.size - 1)))[int(0.97 * (sample.size - 1))]
    rows, cols = np.nonzero(mag > thr)
    if rows.size < 20:
        return np.nan, np.nan, 0.0
    w = mag[rows, cols]
    rows = 2.0 * rows + 0.5                          # back to full-resolution pixel centres
    cols = 2.0 * cols + 0.5
    cm = 0.5 * (gray.shape[1] - 1)
    best = (-1.0, 0.0, 0.0)
    # the votes' rows come on the half-resolution grid, 2 px apart, and the bins are
    # 0.5 px: at exactly 0 deg every vote lands on every 4th bin and a tilted edge's
    # staircase piles up there (81 of the study's 200 frames, tilted up to 4 deg, read
    # 0 deg). Summed over the 2 px a sample stands for, every angle's bins fill alike.
    spread = np.array([0.5, 1.0, 1.0, 1.0, 0.5])
    for step, span in ((0.5, max_tilt_deg), (0.05, 0.6)):
        centre = best[1]
        for ang in np.arange(centre - span, centre + span + 1e-9, step):
            r = rows - np.tan(np.radians(ang)) * (cols - cm)
            hist = np.bincount(np.round(r * 2).astype(np.int64) + 4 * gray.shape[0],
                               weights=w, minlength=1)
            hist = np.convolve(hist, spread, mode="same")
            k = int(np.argmax(hist))
            if hist[k] > best[0]:
                best = (float(hist[k]), float(ang), (k - 4 * gray.shape[0]) / 2.0)
    return best[1], best[2], best[0]


def _longest_run(cols: np.ndarray, max_gap: float) -> tuple[float, float]:
    """(first, last) of the longest run of sorted values whose steps are <= max_gap."""
    cols = np.sort(cols)
    breaks = np.flatnonzero(np.diff(cols) > max_gap)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [cols.size - 1]])
    k = int(np.argmax(cols[ends] - cols[starts]))
    return float(cols[starts[k]]), float(cols[ends[k]])


def _robust_line(x: np.ndarray, y: np.ndarray, scale: float = 0.3, iters: int = 8,
                 slope0: float | None = None):
    """Straight line y = a + b x by iteratively reweighted least squares (Tukey biweight).
    With ``slope0`` the first weights come from the residuals about the line of that slope
    through the median (a plain first fit lets a few strays set the slope for good)."""
    w = np.ones_like(x)
    if slope0 is not None and x.size >= 3:
        res = y - slope0 * x
        res = res - np.median(res)
        s = max(1.4826 * np.median(np.abs(res)), scale)
        u = res / (4.685 * s)
        w = np.where(np.abs(u) < 1, (1 - u * u) ** 2, 0.0)
        if np.count_nonzero(w) < 3:
            w = np.ones_like(x)
    a = b = 0.0
    for _ in range(iters):
        A = np.stack([np.ones_like(x), x], 1) * w[:, None]
        a, b = np.linalg.lstsq(A, y * w, rcond=None)[0]
        res = y - (a + b * x)
        s = max(1.4826 * np.median(np.abs(res[w > 0])) if np.any(w > 0) else scale, 0.02)
        u = res / (4.685 * s)
        w = np.where(np.abs(u) < 1, (1 - u * u) ** 2, 0.0)
    return a, b, res, w > 0


def _profiles(gray, cols, centre_rows, hw):
    """Grey profiles down ``cols`` from ``hw`` px above to ``hw`` px below ``centre_rows``,
    for the columns where that window lies inside the frame."""
    h = gray.shape[0]
    offs = np.arange(-hw, hw + 1, dtype=np.float32)
    rr = centre_rows[:, None] + offs[None, :]
    ok = (rr[:, 0] >= 0) & (rr[:, -1] <= h - 1)
    c_ok, rr = cols[ok], rr[ok]
    if c_ok.size == 0:
        return ok, c_ok, rr, offs, np.zeros(rr.shape, np.float32)
    Y = cv2.remap(gray, np.repeat(c_ok[:, None], rr.shape[1], 1).astype(np.float32),
                  rr.astype(np.float32), cv2.INTER_LINEAR)
    return ok, c_ok, rr, offs, Y


def _per_column_pass(gray, cols, centre_rows, hw, polarity, width):
    """Pass 1: a band-on-step fit in each column on its own (from two seeds), which finds
    the polarity's band, a rough thickness and blur, and the stretch of the lower layer."""
    ok_cols, c_ok, rr, offs, Y = _profiles(gray, cols, centre_rows, hw)
    if ok_cols.sum() < 8:
        return "no_table: the table line runs out of the frame"
    # initial guess: levels from the window's ends; the band is the excursion beyond
    # both levels (its sign, over all columns, is the polarity)
    n4 = max(3, rr.shape[1] // 5)
    B0 = np.median(Y[:, :n4], axis=1)
    T0 = np.median(Y[:, -n4:], axis=1)
    seeds = [seed_extreme(Y, offs, B0, T0, n4, polarity),
             seed_step_excess(Y, offs, B0, T0, n4, polarity, width)]
    fits = [fit_columns(Y.astype(float), offs.astype(float)[None, :], sd) for sd in seeds]
    better = fits[1][1] < fits[0][1]
    p = np.where(better[:, None], fits[1][0], fits[0][0])
    cost = np.where(better, fits[1][1], fits[0][1])
    B, S, T, rt, rb, sg = p.T
    noise = np.sqrt(cost / max(1, rr.shape[1] - 6))
    # a band is an excursion beyond both neighbours in the sheet's direction; a bare
    # table edge fits with S somewhere between B and T and is rejected here
    band = ((rb - rt) > 0.2) & (polarity * (S - B) > 4 * noise) & (polarity * (S - T) > 2 * noise)
    if band.sum() < 6:
        return "no_table: no column shows the lower layer lying on the table"
    # columns with something else in the window (the loop's feet, a fibre, dust) fit
    # worse than the clean ones
    band &= noise < 3.0 * np.median(noise[band])
    if band.sum() < 6:
        return "no_table: too few clean columns on the lower layer"
    centre = centre_rows[ok_cols] + 0.5 * (rt + rb)
    a, b, res, inl = _robust_line(c_ok[band].astype(float), centre[band],
                                  slope0=(centre_rows[1] - centre_rows[0]) / (cols[1] - cols[0]))
    return (a, b, c_ok[band][inl], float(np.median((rb - rt)[band][inl])),
            float(np.median(sg[band][inl])))


def _thickness_prior(gray, fit, sheet, polarity):
    """(mean, sd) of the layer's thickness from the loop above the table, or None.

    Where the sheet's grey is that of the table, the layer's bottom edge is lost in the
    noise and only its top edge fixes the line, at any thickness (a 2.2 px dark sheet on a
    dark table, 5% noise: the line 6.5 px off). The loop tells the thickness: its
    cross-section signal over its contrast S - B. A sheet's grey is one the camera recorded
    somewhere: a fitted S outside the frame's range is the sub-blur trade of S against t,
    and S = T is then the guess. 25% + 0.3 px wide.
    """
    if not np.isfinite(sheet.mass_per_px):
        return None
    Bm, Sm, Tm = np.median(fit.levels[fit.used], axis=0)
    lo, hi = np.percentile(gray[::4, ::4], [0.1, 99.9])
    contrast = polarity * ((Sm if lo <= Sm <= hi else Tm) - Bm)
    if not contrast > 0:
        return None
    t_loop = sheet.mass_per_px / contrast
    return (float(t_loop), float(0.25 * t_loop + 0.3))


def _agreeing_run(Y, rows, cols, cm, fit, ref, column_step, w, allowed):
    """Columns whose own centre agrees with the joint fit's line and whose profile fits as
    well as the reference columns', then the longest run of them (short gaps bridged).
    (Which side of the fold holds the layer is not decided here: a pass-1 run on the bare
    table beside the fold stays there; see the module docstring.)"""
    shift, rms = column_offsets(Y, rows, fit, cols - cm)
    spread = 1.4826 * np.median(np.abs(shift[ref] - np.median(shift[ref])))
    tol = max(4 * spread, 0.15, 0.25 * fit.thickness)
    agree = (rms < 3.0 * np.median(rms[ref])) & (np.abs(shift) < tol) & allowed
    if agree.sum() < 6:
        return ref
    lo, hi = _longest_run(cols[agree], max_gap=max(4 * column_step, 0.1 * w))
    return agree & (cols >= lo) & (cols <= hi)


def _layer_only(fit, keep: np.ndarray):
    """``fit`` with only the columns ``keep`` marked used (levels of the layer alone)."""
    return dataclasses.replace(fit, used=fit.used & keep)


def find_table(gray: np.ndarray, *, max_tilt_deg: float = 8.0, column_step: int = 16,
               half_window: int = 40, bound_slid_grey: bool = True) -> tuple[Table | None, str]:
    """The lower layer's centreline as a line, with thickness, blur and polarity.

    Coarse line (edge vote) -> per-column band fits (polarity's band, rough thickness,
    the layer's stretch of columns) -> one joint fit of every column of that stretch
    (:mod:`foldvision.substrate`: shared line, thickness and blur). Returns
    ``(Table, "ok")`` or ``(None, reason)``; never raises on a bad frame.

    ``bound_slid_grey``: where the free fit slides to a sheet grey no pixel can hold (the
    sub-blur trade of t against S, :func:`_grey_range`), refit with the grey held to
    [0, 1], which gives t's lower bound. A scene's one table needs it. A clip's table
    (:func:`foldvision.track.layer.clip_table`) does not: it combines several frames and
    drops the slid ones, and on a frame of a flying sheet the rough thickness that gates the
    refit is not the layer's (an unfolding clip's 4 px layer read 1.7 px at the bound, and the
    combined line cost the tracked tip 0.08 -> 0.48 px RMS).
    """
    h, w = gray.shape
    ang, r_mid, score = _coarse_line(gray, max_tilt_deg)
    if not np.isfinite(ang):
        return None, "no_table: no long near-horizontal edge in the frame"
    slope = np.tan(np.radians(ang))
    cm = 0.5 * (w - 1)
    # pass 1 only has to find the layer's stretch and rough levels: 40 columns or more
    step1 = int(max(4, min(2 * column_step, w // 40)))
    cols = np.arange(step1 // 2, w, step1)
    line_rows = r_mid + slope * (np.arange(w) - cm)
    sheet = sheet_above_table(gray, line_rows - 3, with_mass=False)
    polarity, width = sheet.polarity, sheet.width
    # the window holds the band seen from either of its edges (the vote sits on the
    # stronger one) and the levels beyond: a 40 px band in +-60 px around its top edge
    # left 20 px of table, and pass 1's line through its strays came out 1.1 deg off
    first = _per_column_pass(gray, cols, r_mid + slope * (cols - cm),
                             int(max(half_window, 60, np.ceil(2 * width + 20))), polarity, width)
    coarse = (r_mid, slope)
    if not isinstance(first, str) and len(first[2]) >= 6:
        # (a line through fewer columns is no better than the vote's: 3 columns of a 29 px
        # band, 19 px off)
        a, b = first[:2]
        r_mid, slope = a + b * cm, b
    # the loop's cross-section once more, above the refined line (the coarse edge vote can
    # be pixels off, and then the table's own edge is taken for the loop)
    sheet = sheet_above_table(gray, r_mid + slope * (np.arange(w) - cm) - 3)
    if sheet.layer_side == 0 and (r_mid, slope) != coarse:
        # pass 1 rests on the columns where the layer shows as a band: a dark sheet a
        # little lighter than a dark table is a stair, and its few "band" columns are
        # strays (a 0.5 px sheet: the line 7.8 px off and 0.6 deg out, and above it the
        # table's edge was read as the loop). The line whose loop is found, with its
        # layer's side, is the one the fit starts from.
        on_coarse = sheet_above_table(gray, coarse[0] + coarse[1] * (np.arange(w) - cm) - 3)
        if on_coarse.layer_side != 0:
            sheet, (r_mid, slope) = on_coarse, coarse
    table, msg = _table_on(gray, sheet, first, r_mid, slope, polarity, column_step, bound_slid_grey)
    if table is None and sheet.layer_side != 0:
        # the side is read from the loop's shape (a fold's bulb is its tall end); a sheet
        # that is no fold (an unfolding one whose end is still in the air) can show its tall
        # end on either side, and the fit on that side's columns then finds no band: the
        # layer is fitted without a side, as where the loop leaves it open
        t0, m0 = _table_on(gray, dataclasses.replace(sheet, layer_side=0), first, r_mid, slope, polarity,
                           column_step, bound_slid_grey)
        if t0 is not None:
            return t0, m0
    if table is not None and sheet.layer_side != 0:
        # the loop's span was read above pass 1's line, which can be a few pixels off at
        # the frame's ends (a 0.5 px sheet: 2 px, and the loop came out as a 59 px piece
        # of itself, so the bare table's columns took in the layer and the loop's feet):
        # read again above the fitted line, and the fit redone if the span moved
        cols_w = np.arange(w)
        again = sheet_above_table(gray, table.row0 + table.slope * cols_w - 3)
        moved = (again.layer_side != sheet.layer_side
                 or not np.allclose(again.loop_span, sheet.loop_span, atol=column_step))
        if moved and again.layer_side != 0:
            t2, m2 = _table_on(gray, again, first, table.row0 + table.slope * cm, table.slope,
                               polarity, column_step, bound_slid_grey)
            if t2 is not None:
                return t2, m2
    return table, msg


def _grey_range(gray: np.ndarray) -> tuple[float, float]:
    """The greys a pixel can hold, which bound the sheet's grey S in the joint fit.

    Below about twice its blur a band's thickness trades against its contrast along a
    nearly flat valley: only t |S - B| is measured (the same product the loop shows). Left
    free, the fit slides towards t ~ 0.05 px at a grey no pixel can have (the study's
    0.5-0.7 px sheets read 0.05-0.13 px; a 1 px dark one 0.05 px at S = -0.47, which then
    failed the band test and was fitted on the bare table beside the fold, its line tilted
    1.5 px over the frame), and the template's centre, a half thickness above the bottom
    edge the table fixes, moves by up to t / 2. No light
    is 0 and full scale 1 (:func:`foldvision.io.convert.to_gray_float`), so t is at least
    t |S - B| over the larger of B and 1 - B: a bound, not an estimate. (The frame's own
    range is no bound: a sub-blur sheet's grey shows nowhere, and held inside it the study's
    0.5-0.7 px bright sheets read 1.5-2 px thick, their lines 0.2-0.3 px high.)"""
    return 0.0, 1.0


def _thickness_from_loop(gray, sheet, r_mid: float, slope: float) -> float:
    """A rough thickness for the profile window: the loop's cross-section signal over the
    table's step (the sheet's own contrast is not known yet; it is 0.7 to 1.5 times the
    step on the renderer's range). Pass 1's thickness can be a blur's width on a thick band
    whose edges the per-column fits split (a 40 px band read 3 px: the window held one
    edge and the fit took it for the layer). 0 with no loop measured."""
    if not np.isfinite(sheet.mass_per_px):
        return 0.0
    h, w = gray.shape
    cols = np.arange(8, w, 16)
    line = r_mid + slope * (cols - 0.5 * (w - 1))
    above = gray[np.clip(np.round(line - 60).astype(int), 0, h - 1), cols]
    below = gray[np.clip(np.round(line + 60).astype(int), 0, h - 1), cols]
    step = abs(float(np.median(above)) - float(np.median(below)))
    return float(min(sheet.mass_per_px / step, 0.5 * h)) if step > 0 else 0.0


def _table_on(gray, sheet, first, r_mid, slope, polarity, column_step, bound_slid_grey=True):
    """The joint fit of :func:`find_table` given what the loop says (``sheet``) and pass 1's
    result (``first``: its tuple, or the reason it found no band).

    First with the sheet's grey free; where that fit ends at a grey no pixel can hold, it
    has slid along the sub-blur trade of t against S (:func:`_grey_range`) and the fit is
    redone with S held to [0, 1]. (Bounded from the start, fits whose free grey
    stays in range take other paths: the last frame of an unfolding clip, whose loop puts
    the layer on the wrong side, gave a 6 px band on the bare table instead of no table
    there and the layer on the other side.)"""
    table, msg, slid = _table_fit(gray, sheet, first, r_mid, slope, polarity, column_step, False)
    if slid and bound_slid_grey:
        t2, m2, _ = _table_fit(gray, sheet, first, r_mid, slope, polarity, column_step, True)
        if t2 is not None:
            return t2, m2
    return table, msg


def _table_fit(gray, sheet, first, r_mid, slope, polarity, column_step, bound):
    """:func:`_table_on`'s fit, with the sheet's grey bounded or not (``bound``): (Table or
    None, message, whether the last fit's sheet grey lies outside what a pixel can hold).

    Where pass 1 found no band on the layer's side (a stair) and this fit finds no layer,
    it is redone in a window that holds the band seen from either of its edges. With no
    band there is no line through band centres: the line is the coarse vote's, on the
    stair's stronger edge, which is the layer's BOTTOM edge where the sheet's step off the
    background is the smaller one (a dark sheet at low contrast), and the window of a
    thickness read from the loop's width (0.3-0.6 of a thick band's) then ends at or
    inside the band's top edge (a 38 px sheet at contrast 0.16, read 23 px wide: its +-35
    px window took the sheet's grey for the background and slid to a 0.05 px band,
    ``no_table``). Only as a retry: the study's 55 stair frames whose fit finds the layer
    are left as they were (the wider window takes in more of the loop's feet)."""
    table, msg, slid = _table_fit_in(gray, sheet, first, r_mid, slope, polarity, column_step, bound)
    if table is None and _no_band_on_layer(first, sheet, gray.shape[1]):
        t2, m2, s2 = _table_fit_in(gray, sheet, first, r_mid, slope, polarity, column_step, bound,
                                   wide=True)
        if t2 is not None:
            return t2, m2, s2
    return table, msg, slid


def _no_band_on_layer(first, sheet, w: int) -> bool:
    """Whether pass 1 found fewer than 6 band columns where the layer can lie."""
    if isinstance(first, str):
        return True
    lo, hi = layer_columns(sheet, w)
    good = first[2]
    return int(((good >= lo) & (good <= hi)).sum()) < 6


def _table_fit_in(gray, sheet, first, r_mid, slope, polarity, column_step, bound, wide=False):
    """One joint fit of :func:`_table_fit` (``wide``: the window of the retry)."""
    h, w = gray.shape
    cm = 0.5 * (w - 1)
    if not isinstance(first, str):
        _, _, good_cols, t_med, s_med = first
    lo, hi = layer_columns(sheet, w)
    if not isinstance(first, str):
        good_cols = good_cols[(good_cols >= lo) & (good_cols <= hi)]
    if isinstance(first, str) or good_cols.size < 6:
        # no band on the layer's side: a sheet of the table's grey, or lighter than the table
        # (a stair, no band), shows only its top edge there; the joint fit below, with the
        # loop's thickness, still places the line, on the columns the loop's shape assigns
        # to the layer (from the frame's edge to the free end)
        if sheet.layer_side == 0:
            return None, (first if isinstance(first, str) else
                          "no_table: no column of the lower layer's side shows it"), False
        t_med, s_med = float(sheet.width), 1.0
    if sheet.layer_side != 0:
        # every column of the layer's side: under the loop, where it stands high, the layer
        # shows clear of it and pins the tilt (pass 1's run, or the columns up to the loop's
        # start, left 10 to 14 columns where the free end lies near the frame's edge:
        # sweep_pet_125um frame 0, b 1.7% off); the free end's tail is weeded out column
        # by column (from_the_edge)
        run = (max(lo, 0.0), min(hi, w - 1.0))
    else:
        # the lower layer is one stretch of columns (from an edge of the frame to the
        # lift-off point): the longest run of good columns, bridging short gaps
        run = _longest_run(good_cols, max_gap=max(8 * column_step, 0.1 * w))
    # joint fit over the run, every column_step / 2, in a window fitted to the band (less of
    # the loop's feet and of the table's texture inside)
    # and at least as wide as the loop says the sheet is thick, whether or not its side is
    # known (pass 1's thickness can be a blur's width: a 36 px band whose loop leaves the
    # side open was fitted in a 14 px window and its line put 19 px off; the bands bench's
    # 40 px dark band, read 25.7 px, is now read 40.2 px)
    t_win = _thickness_from_loop(gray, sheet, r_mid, slope)
    hw = int(np.ceil(max(t_med, t_win) + 6 * s_med + 6))
    if wide:
        # the band seen from either edge, as pass 1's window holds it (:func:`_table_fit`)
        hw = max(hw, int(np.ceil(max(60.0, 2.0 * max(t_med, t_win) + 20.0))))
    fine = np.arange(column_step // 4, w, max(column_step // 2, 1))
    ok, c_all, rr_all, offs, Y_all = _profiles(gray, fine, r_mid + slope * (fine - cm), hw)
    in_run = (c_all >= run[0] - column_step) & (c_all <= run[1] + column_step)
    in_run &= (c_all >= lo) & (c_all <= hi)
    if in_run.sum() < 6:
        return None, "no_table: too few columns on the lower layer inside the frame", False
    # the bare table beyond the loop's bulb: its edge is the layer's bottom edge (the sheet
    # lies on the table), so these columns fix the bottom edge that a sheet of the table's
    # grey hides (without them the line slid a thickness along its valley in t)
    bare_all = bare_columns(c_all, sheet, hw)
    if bare_all.sum() < 6:
        bare_all[:] = False
    Y_all, rr_all = Y_all.astype(float), rr_all.astype(float)
    sel = in_run | bare_all
    # with ``bound``, the sheet's grey held to [0, 1] where the band may lie under its blur
    # (the trade of t against S runs along a valley at about twice the blur or thinner): its
    # rough thickness, pass 1's or the loop's, whichever is less (each can read a thin band
    # several times over), under twice pass 1's blur. A resolved band shows its grey and is
    # left free (bounded, a seed fit on 8 columns at the frame's edge took a 27.6 px sheet
    # for a 16 px band of full-scale grey)
    t_rough = min(t_med, t_win) if t_win > 0 else t_med          # (0: no loop measured)
    s_range = _grey_range(gray) if bound and t_rough < 2.0 * s_med else None
    fit = fit_layer_line(Y_all[sel], rr_all[sel], c_all[sel], x_mid=cm, a0=r_mid, b0=slope,
                         t0=t_med, s0=s_med, iterations=12, bare=bare_all[sel], s_range=s_range)
    layer_fit = _layer_only(fit, ~bare_all[sel])
    prior = None
    if not bare_all.any():
        prior = _thickness_prior(gray, layer_fit, sheet, polarity) if fit.success else None
        if prior is None and fit.success:
            # no loop to measure: where the bottom edge hides, the per-column fits' median
            # thickness is the only bound there is on the slide along t
            Bm, Sm, Tm = np.median(fit.levels[fit.used], axis=0)
            if abs(Sm - Tm) < 0.25 * abs(Sm - Bm):
                prior = (t_med, 0.25 * t_med + 0.3)
    # the lower layer is the loop's sheet: no thicker than the loop looks (its half-resolution
    # width reads thick bands 0.27-0.48 of their thickness, thin ones 1.1-7 times), nor
    # than the profile window
    t_max = min(4.0 * sheet.width + 4.0, 2.0 * hw) if bare_all.any() else np.inf
    if prior is not None:
        fit, msg = fit_from_starts(Y_all[sel], rr_all[sel], c_all[sel], cm, fit, prior,
                                    polarity, s_range=s_range)
        if fit is None:
            return None, msg, False
    if fit.success and bare_all.any():
        # the side is known: the lower layer alone shows from the frame's edge inwards, up
        # to where the free end comes down near it (a resting end doubles it; the tail just
        # above it pulls the line up, 0.7 px on a 0.7 px sheet): refitted on the run of
        # columns, from the edge, that agree with a fit of the outer half of that stretch.
        # With the bottom edge fixed by the bare table t needs no prior, but a fit can end
        # in the valley's other minimum (the layer's step taken as a band of the
        # background's grey): restarts from the loop's thickness too (its signal over the
        # contrast of the sheet, or of the table where the sheet has the table's grey)
        Bm, Sm, Tm = np.median(layer_fit.levels[layer_fit.used], axis=0)
        t_loop = [sheet.mass_per_px / c for c in (polarity * (Sm - Bm), polarity * (Tm - Bm))
                  if c > 0]
        fit, sel = from_the_edge(Y_all, rr_all, c_all, cm, fit, sel, bare_all, sheet, w,
                                  polarity, t_loop + [t_med], t_max, s_range=s_range)
        # nor where the free end rests on the layer or its tail hangs just above it: under
        # the blur no offset shows them, their doubled signal does (a 0.52 px sheet read
        # 2.0 px thick, its line 0.36 px high)
        fit, sel = without_second_sheet(Y_all, rr_all, c_all, cm, fit, sel, bare_all, polarity,
                                        sheet.mass_per_px, s_range, _grey_range(gray))
    elif fit.success:
        # the run from pass 1 can be short, or the bare table beside the fold: every column
        # is checked against the joint fit, and the fit repeated on the longest run that
        # agrees with it (a bare table edge sits a thickness off the layer's centre, a foot
        # of the loop or a speck fits badly)
        ref = np.zeros(len(c_all), bool)
        ref[sel] = fit.used
        lay = _agreeing_run(Y_all, rr_all, c_all, cm, fit, ref, column_step, w,
                            (c_all >= lo) & (c_all <= hi))
        if lay.sum() >= 6 and not np.array_equal(lay, ref):
            shift, _ = column_offsets(Y_all[lay], rr_all[lay], fit, c_all[lay] - cm)
            fit2 = fit_layer_line(Y_all[lay], rr_all[lay], c_all[lay], x_mid=cm,
                                  a0=fit.a + float(np.median(shift)), b0=fit.b,
                                  t0=fit.thickness, s0=fit.sigma, t_prior=prior, s_range=s_range)
            if fit2.success:
                fit, sel = fit2, lay
    c_ok, rr, Y, bare = c_all[sel], rr_all[sel], Y_all[sel], bare_all[sel]
    if not fit.success:
        return None, f"no_table: the joint fit of the lower layer failed ({fit.message})", False
    on_layer = fit.used & ~bare
    lo_g, hi_g = _grey_range(gray)
    s_layer = float(np.median(fit.levels[on_layer, 1])) if on_layer.any() else np.nan
    slid = bool(s_range is None and not lo_g <= s_layer <= hi_g)
    if bare.any() and not stands_out(fit, on_layer, Y, polarity, sheet.mass_per_px):
        return None, ("no_table: no fit of the lower layer shows a band standing out of the "
                      f"background (last: {fit.thickness:.2f} px thick, levels "
                      f"{', '.join(f'{v:.3f}' for v in np.median(fit.levels[on_layer], 0))})"), slid
    if on_layer.sum() < 3:
        return None, "no_table: the joint fit kept too few columns of the lower layer", slid
    Bv, Sv, Tv = fit.levels[on_layer].T
    cos_a = 1.0 / np.hypot(1.0, fit.b)
    used_cols = c_ok[on_layer]
    table = Table(row0=float(fit.a - fit.b * cm), slope=float(fit.b),
                  thickness_px=fit.thickness * cos_a, blur_px=fit.sigma * cos_a,
                  polarity=polarity, rms_px=centre_scatter(Y[fit.used], rr[fit.used], fit,
                                                           c_ok[fit.used] - cm, bare[fit.used]),
                  levels=(float(np.median(Bv)), float(np.median(Sv)), float(np.median(Tv))),
                  layer_columns=(float(used_cols.min()), float(used_cols.max())))
    return table, "ok", slid
