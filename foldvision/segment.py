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
where the layer lies; then one joint fit of every column of that stretch shares the line,
the thickness and the blur (:mod:`foldvision.substrate`), the columns are checked against
it and the fit repeated on the longest run that agrees. Where the sheet's grey is the
table's, the layer's bottom edge hides and its thickness comes from the loop above the
table (its cross-section signal over its contrast), as a prior.

Measured (``foldvision bench vision``, 1280 x 1024 range frames, 0.5 to 40 px, both
polarities, tilts to 5 deg, noise to 5%, blur to 1.5 px): the line at the frame's centre
within 0.001 to 0.04 px of the truth (a line through per-column centres, before: 0.01 to
4.2 px, the worst a 2.2 px dark sheet on a table of nearly its grey). Known failures,
kept in view: which side of the fold holds the layer is taken from pass 1's run, and a
run on the bare table beside a sub-pixel sheet can leave the line a thickness off (seen
on a frame shifted by 32 columns, not on the bench's); the thinnest sheet's fit depends
on pass 1's twenty iterations (ten put a 0.5 px layer 2.7 px off). Cost 70-200 CPU ms
a frame (more than the per-column fit's 60-130), so the pipeline finds the table once
per scene (the camera and table are fixed) and reuses it for every frame.
"""
from __future__ import annotations

import dataclasses
import logging

import cv2
import numpy as np

from .column_fit import fit_columns, seed_extreme, seed_step_excess
from .kernels import Table
from .sheet_above import sheet_above_table
from .substrate import centre_scatter, column_offsets, fit_layer_line

log = logging.getLogger(__name__)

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
    for step, span in ((0.5, max_tilt_deg), (0.05, 0.6)):
        centre = best[1]
        for ang in np.arange(centre - span, centre + span + 1e-9, step):
            r = rows - np.tan(np.radians(ang)) * (cols - cm)
            hist = np.bincount(np.round(r * 2).astype(np.int64) + 4 * gray.shape[0],
                               weights=w, minlength=1)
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


def _robust_line(x: np.ndarray, y: np.ndarray, scale: float = 0.3, iters: int = 8):
    """Straight line y = a + b x by iteratively reweighted least squares (Tukey biweight)."""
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
    a, b, res, inl = _robust_line(c_ok[band].astype(float), centre[band])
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


def _fit_from_starts(Y, rows, cols, cm, fit, prior, polarity, bare=None, t_more=(),
                     t_max=np.inf):
    """The joint fit with the thickness prior (None: none), from the free fit's thickness,
    the prior's and ``t_more``; returns (fit, "ok") or (None, reason) (the valley in t is
    long and nearly flat when the bottom edge hides). (Starts with the band a thickness
    above and below were tried: where only the top edge shows, the cost cannot tell them
    apart, and they picked the wrong side as often as not.)"""
    t_starts = [fit.thickness]
    for t0 in ([prior[0]] if prior is not None else []) + [t for t in t_more if np.isfinite(t)]:
        if all(abs(t0 - u) > 0.3 * t0 for u in t_starts):
            t_starts.append(float(t0))
    starts = [(fit.a, t0) for t0 in t_starts]
    if bare is not None and np.any(bare):
        # with the bare table in the fit: its edge, the layer's bottom edge, kept where it
        # is; or the step the fit put at the bottom edge taken for the layer's top edge
        # (a band of the background's grey, its bottom edge on the layer's top, fits as well
        # when the line tilts by t between the layer's columns and the bare table's)
        bare = np.asarray(bare, bool)
        xl, xb = np.mean(cols[~bare]) - cm, np.mean(cols[bare]) - cm
        starts = []
        for t0 in t_starts:
            starts.append((fit.a + 0.5 * (fit.thickness - t0), fit.b, t0))
            # the layer's step as its top edge, the bare table's as the bottom edge: the
            # line through the two groups moved accordingly (its tilt too)
            cl = fit.a + fit.b * xl + 0.5 * (fit.thickness + t0)
            cb = fit.a + fit.b * xb + 0.5 * (fit.thickness - t0)
            b0 = (cb - cl) / (xb - xl) if xb != xl else fit.b
            starts.append((cl - b0 * xl, b0, t0))
    else:
        starts = [(a0, fit.b, t0) for a0, t0 in starts]
    fits = [fit_layer_line(Y, rows, cols, x_mid=cm, a0=a0, b0=b0, t0=t0, s0=fit.sigma,
                           t_prior=prior, bare=bare) for a0, b0, t0 in starts]
    fits = [f for f in fits if f.success]
    if fits and all(f.thickness > t_max for f in fits):
        return None, (f"no_table: every fit of the lower layer is thicker "
                      f"({min(f.thickness for f in fits):.1f} px) than the loop above the table "
                      f"allows ({t_max:.1f} px)")
    fits = [f for f in fits if f.thickness <= t_max] or [fit]
    # a band of the background's grey on the table's edge fits as well as the sheet under
    # it: the sheet is the band that stands out from the background (S clipped to the
    # frame's greys, so that a sub-blur trade of S against t does not count); judged on
    # the layer's columns (the bare table's report S = B)
    lay = np.ones(len(cols), bool) if bare is None else ~np.asarray(bare, bool)
    lo, hi = np.percentile(Y, [0.1, 99.9])
    stand = np.array([polarity * (np.clip(np.median(f.levels[f.used & lay, 1]), lo, hi)
                                  - np.median(f.levels[f.used & lay, 0]))
                      if (f.used & lay).any() else np.nan for f in fits])
    top = float(np.max(np.where(np.isfinite(stand), stand, -np.inf)))
    if not top > 0:
        # no start puts a band of the sheet's shade on the table's edge (seen on a 20 px
        # dark band, tilt -3 deg, whose loop suggests 57 px and free fit 1.3 px): no line
        loop = f", the loop above the table suggests {prior[0]:.1f} px" if prior is not None else ""
        return None, (f"no_table: no fit of the lower layer shows a band standing out of the "
                      f"background (thickness starts {', '.join(f'{t:.1f}' for t in t_starts)} px"
                      f"{loop})")
    fits = [f for f, c in zip(fits, stand) if c >= 0.5 * top]
    best = min(fits, key=lambda f: f.cost)
    log.debug("layer thickness %.3f px (starts %s)", best.thickness, t_starts)
    return best, "ok"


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


def _layer_columns(sheet, w: int) -> tuple[float, float]:
    """The columns where the lower layer can lie, from the loop's shape: on the layer's
    side (:func:`foldvision.sheet_above._layer_side`) up to the middle of the loop's span.
    The lift-off is past that middle (the bulb overhangs the lift-off by about its radius,
    under H / 2, and b >= 2 H), and beyond the bulb is the bare table, whose edge lies a
    thickness off the layer's centre. Every column when the side is not known."""
    if sheet.layer_side == 0:
        return -np.inf, np.inf
    mid = 0.5 * (sheet.loop_span[0] + sheet.loop_span[1])
    return (-np.inf, mid) if sheet.layer_side < 0 else (mid, np.inf)


def _bare_columns(cols: np.ndarray, sheet, margin: float) -> np.ndarray:
    """Columns of the bare table: past the loop's bulb, on the side away from the layer,
    ``margin`` px clear of the loop (its blurred flank and the profile window's reach)."""
    x0, x1 = sheet.loop_span
    if sheet.layer_side < 0:
        return cols > x1 + margin
    if sheet.layer_side > 0:
        return cols < x0 - margin
    return np.zeros(len(cols), bool)


def _from_the_edge(Y, rows, cols, cm, fit, sel, bare, sheet, w, polarity, t_starts, t_max):
    """(fit, columns) of the layer from the frame's edge inwards (see :func:`find_table`).

    The outer half of the stretch between the frame's edge and the loop (at least 8
    columns), with the bare table, is fitted first, from ``t_starts`` too, keeping a band
    that stands out of the background (:func:`_fit_from_starts`: with the layer's columns
    at one end of the frame and the bare table's at the other, a band of the background's
    grey, its bottom edge on the layer's top, fits as well with the line tilted by t over
    the frame's width). Where that seed is short (a free end near the frame's edge), the
    fit of every column is the reference instead, if it is a band of the sheet. Each layer column is checked against the reference (its own centre within
    max(4 spread, 0.15 px, t / 4), its residual within 3 times the reference columns'
    median), and the final fit is of the columns that agree and the bare table. (Following
    the run inwards only until three columns in a row disagreed lost the layer where the
    free end lies near the frame's edge: sweep_pet_075um frame 0, 9 columns, b 4% off.)"""
    x0, x1 = sheet.loop_span
    layer = sel & ~bare
    dist = cols if sheet.layer_side < 0 else (w - 1) - cols
    reach = (x0 if sheet.layer_side < 0 else (w - 1) - x1)
    seed = layer & (dist <= 0.5 * reach)
    if seed.sum() < 8:
        seed = layer & (dist <= np.sort(dist[layer])[min(7, layer.sum() - 1)])
    both = seed | bare
    f0, _ = _fit_from_starts(Y[both], rows[both], cols[both], cm, fit, None, polarity,
                             bare[both], t_more=t_starts, t_max=t_max)

    def sheet_band(f, cols_sel):
        return (f is not None and f.success and f.thickness <= t_max
                and _stands_out(f, f.used & ~bare[cols_sel], Y[cols_sel], polarity,
                                sheet.mass_per_px))

    # a seed of fewer than 16 columns (128 px) does not pin the line's tilt against the bare
    # table's far off (sweep_pet_040um frame 0: 8 columns, the line 2.5 px off): the fit of
    # every column comes first then
    order = [(f0, both), (fit, sel)] if seed.sum() >= 16 else [(fit, sel), (f0, both)]
    good = [(f, c) for f, c in order if sheet_band(f, c)]
    if not good:
        return fit, sel
    ref_fit, ref_sel = good[0]
    idx = np.flatnonzero(layer)
    shift, rms = column_offsets(Y[idx], rows[idx], ref_fit, cols[idx] - cm)
    ref = np.isin(idx, np.flatnonzero(ref_sel)[ref_fit.used])
    if ref.sum() < 3:
        return ref_fit, ref_sel
    spread = 1.4826 * np.median(np.abs(shift[ref] - np.median(shift[ref])))
    tol = max(4 * spread, 0.15, 0.25 * ref_fit.thickness)
    agree = (np.abs(shift) < tol) & (rms < 3.0 * np.median(rms[ref]))
    run = np.zeros(len(cols), bool)
    run[idx[agree]] = True
    if run.sum() < 6:
        return ref_fit, ref_sel
    sel2 = run | bare
    f1 = fit_layer_line(Y[sel2], rows[sel2], cols[sel2], x_mid=cm, a0=ref_fit.a, b0=ref_fit.b,
                        t0=ref_fit.thickness, s0=ref_fit.sigma, bare=bare[sel2])
    return (f1, sel2) if sheet_band(f1, sel2) else (ref_fit, ref_sel)


def _stands_out(fit, layer: np.ndarray, Y: np.ndarray, polarity: int, loop_mass: float) -> bool:
    """Whether the layer's band, over the columns ``layer``, is the sheet: its
    cross-section signal t (S - B) at least 0.4 of the loop's (``loop_mass``; the same
    sheet, and the product is conserved under blur where t and S trade), or, with no loop
    measured, its grey (clipped to the frame's) beyond the background's by a quarter of the
    table's step. A band of the background's grey is no layer."""
    if not layer.any():
        return False
    B, S, T = np.median(fit.levels[layer], axis=0)
    if np.isfinite(loop_mass) and loop_mass > 0:
        return bool(fit.thickness * polarity * (S - B) > 0.4 * loop_mass)
    lo, hi = np.percentile(Y, [0.1, 99.9])
    return bool(polarity * (np.clip(S, lo, hi) - B) > 0.25 * abs(T - B))


def _layer_only(fit, keep: np.ndarray):
    """``fit`` with only the columns ``keep`` marked used (levels of the layer alone)."""
    return dataclasses.replace(fit, used=fit.used & keep)


def find_table(gray: np.ndarray, *, max_tilt_deg: float = 8.0, column_step: int = 16,
               half_window: int = 40) -> tuple[Table | None, str]:
    """The lower layer's centreline as a line, with thickness, blur and polarity.

    Coarse line (edge vote) -> per-column band fits (polarity's band, rough thickness,
    the layer's stretch of columns) -> one joint fit of every column of that stretch
    (:mod:`foldvision.substrate`: shared line, thickness and blur). Returns
    ``(Table, "ok")`` or ``(None, reason)``; never raises on a bad frame.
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
    first = _per_column_pass(gray, cols, r_mid + slope * (cols - cm), int(max(half_window, 60)),
                             polarity, width)
    if not isinstance(first, str):
        a, b = first[:2]
        r_mid, slope = a + b * cm, b
    # the loop's cross-section once more, above the refined line (the coarse edge vote can
    # be pixels off, and then the table's own edge is taken for the loop)
    sheet = sheet_above_table(gray, r_mid + slope * (np.arange(w) - cm) - 3)
    table, msg = _table_on(gray, sheet, first, r_mid, slope, polarity, column_step)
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
                               polarity, column_step)
            if t2 is not None:
                return t2, m2
    return table, msg


def _table_on(gray, sheet, first, r_mid, slope, polarity, column_step):
    """The joint fit of :func:`find_table` given what the loop says (``sheet``) and pass 1's
    result (``first``: its tuple, or the reason it found no band)."""
    h, w = gray.shape
    cm = 0.5 * (w - 1)
    if not isinstance(first, str):
        _, _, good_cols, t_med, s_med = first
    lo, hi = _layer_columns(sheet, w)
    if not isinstance(first, str):
        good_cols = good_cols[(good_cols >= lo) & (good_cols <= hi)]
    if isinstance(first, str) or good_cols.size < 6:
        # no band on the layer's side: a sheet of the table's grey, or lighter than the table
        # (a stair, no band), shows only its top edge there; the joint fit below, with the
        # loop's thickness, still places the line, on the columns the loop's shape assigns
        # to the layer (from the frame's edge to the free end)
        if sheet.layer_side == 0:
            return None, (first if isinstance(first, str) else
                          "no_table: no column of the lower layer's side shows it")
        x0, x1 = sheet.loop_span
        run = (0.0, x0 - 16.0) if sheet.layer_side < 0 else (x1 + 16.0, w - 1.0)
        if run[1] - run[0] < 0.1 * w:
            run = (lo, hi)
        t_med, s_med = float(sheet.width), 1.0
    else:
        # the lower layer is one stretch of columns (from an edge of the frame to the
        # lift-off point): the longest run of good columns, bridging short gaps
        run = _longest_run(good_cols, max_gap=max(8 * column_step, 0.1 * w))
    # joint fit over the run, every column_step / 2, in a window fitted to the band (less of
    # the loop's feet and of the table's texture inside)
    hw = int(np.ceil(t_med + 6 * s_med + 6))
    fine = np.arange(column_step // 4, w, max(column_step // 2, 1))
    ok, c_all, rr_all, offs, Y_all = _profiles(gray, fine, r_mid + slope * (fine - cm), hw)
    in_run = (c_all >= run[0] - column_step) & (c_all <= run[1] + column_step)
    in_run &= (c_all >= lo) & (c_all <= hi)
    if in_run.sum() < 6:
        return None, "no_table: too few columns on the lower layer inside the frame"
    # the bare table beyond the loop's bulb: its edge is the layer's bottom edge (the sheet
    # lies on the table), so these columns fix the bottom edge that a sheet of the table's
    # grey hides (without them the line slid a thickness along its valley in t)
    bare_all = _bare_columns(c_all, sheet, hw)
    if bare_all.sum() < 6:
        bare_all[:] = False
    Y_all, rr_all = Y_all.astype(float), rr_all.astype(float)
    sel = in_run | bare_all
    fit = fit_layer_line(Y_all[sel], rr_all[sel], c_all[sel], x_mid=cm, a0=r_mid, b0=slope,
                         t0=t_med, s0=s_med, iterations=12, bare=bare_all[sel])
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
        fit, msg = _fit_from_starts(Y_all[sel], rr_all[sel], c_all[sel], cm, fit, prior,
                                    polarity)
        if fit is None:
            return None, msg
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
        fit, sel = _from_the_edge(Y_all, rr_all, c_all, cm, fit, sel, bare_all, sheet, w,
                                  polarity, t_loop + [t_med], t_max)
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
                                  t0=fit.thickness, s0=fit.sigma, t_prior=prior)
            if fit2.success:
                fit, sel = fit2, lay
    c_ok, rr, Y, bare = c_all[sel], rr_all[sel], Y_all[sel], bare_all[sel]
    if not fit.success:
        return None, f"no_table: the joint fit of the lower layer failed ({fit.message})"
    on_layer = fit.used & ~bare
    if bare.any() and not _stands_out(fit, on_layer, Y, polarity, sheet.mass_per_px):
        return None, ("no_table: no fit of the lower layer shows a band standing out of the "
                      f"background (last: {fit.thickness:.2f} px thick, levels "
                      f"{', '.join(f'{v:.3f}' for v in np.median(fit.levels[on_layer], 0))})")
    if on_layer.sum() < 3:
        return None, "no_table: the joint fit kept too few columns of the lower layer"
    Bv, Sv, Tv = fit.levels[on_layer].T
    cos_a = 1.0 / np.hypot(1.0, fit.b)
    used_cols = c_ok[on_layer]
    table = Table(row0=float(fit.a - fit.b * cm), slope=float(fit.b),
                  thickness_px=fit.thickness * cos_a, blur_px=fit.sigma * cos_a,
                  polarity=polarity, rms_px=centre_scatter(Y[fit.used], rr[fit.used], fit,
                                                           c_ok[fit.used] - cm, bare[fit.used]),
                  levels=(float(np.median(Bv)), float(np.median(Sv)), float(np.median(Tv))),
                  layer_columns=(float(used_cols.min()), float(used_cols.max())))
    return table, "ok"
