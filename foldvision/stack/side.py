"""Side view of a folded strip: count the U-turns and measure the sheet each one uses.

Where layers lie on one another they merge into one band, so the strip's path cannot be
followed through the stack; the U-turns are found from what they alone make: each loop
encloses a hole, a region of background closed off by the loop above and the layer it
stands on below. Topology does not care how many layers touch, how thin the sheet is, or
how bright. The kernel:

1. finds the table's top surface: the strongest near-horizontal step in every column strip,
   sub-pixel, and a line through the *lowest* of them (layers lying on the table only ever
   raise the step), so a stack covering any part of the table is ignored;
2. removes a smooth background (a cubic surface fitted to the pixels away from the sheet,
   above the table) and thresholds the sheet's signal;
3. takes the holes: background regions not reaching the frame's border, closed by the
   sheet and the table. A hole is a U-turn if it is tall for its width
   (:data:`MIN_HOLE_ASPECT`; the thin gaps left between loosely stacked layers are not) and
   stands on the stack (solid all the way down to the table under its lowest point: a loose
   fibre across a loop cuts off an upper piece, which stands on the fibre and is rejected);
4. for each U-turn, the side its nose bulges to (the hole reaches past its own floor on
   that side only), its contacts and its length. Near a contact the sheet merges with the
   layer, so the height there comes from the first moment of the signal down each column,
   divided by one layer's signal (measured on the loop's top): the layers below do not
   change along the column window, so the moment moves exactly with the sheet's height
   (no threshold). The lift-off (from the layer the loop stands on) and the touch-down
   (on it, where the strip runs on as the next layer) are both tangential with zero
   curvature: a cubic onset (:func:`foldvision.contacts.fit_onset`) locates each. The
   loop's own centreline above a quarter of its height is the hole's outline moved to the
   centroid of the sheet's profile. The sheet the fold uses is gap + b (the layer under
   the loop plus the loop), with the contacts' uncertainties.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import replace

import cv2
import numpy as np

from ..centerline import refine_along_normals, smooth_centreline
from ..contacts import fit_onset
from ..kernels import Table
from .result import StackFrameResult, UTurnMeasurement

#: a U-turn's hole is at least this tall (px) and this tall for its width: a loop stands
#: 0.9 l_eg high over 2 to 3 l_eg of table (0.3 to 0.45 in the theory), while a gap left
#: between two loosely stacked layers is long and a few pixels high
MIN_HOLE_HEIGHT_PX = 8.0
MIN_HOLE_ASPECT = 0.15
#: holes apart by a barrier at most this wide (px) are one hole cut by a loose fibre
FIBRE_BARRIER_PX = 4
#: the loop's traced centreline starts this fraction of its height above its floor (and at
#: least two sheet thicknesses and a pixel, where the sheet stands clear of the layer);
#: below it, the moment heights and the cubic onsets take over. It must stay well under
#: the nose (0.51 H for every gap in the theory), where the lower branch turns vertical and
#: a column would cross the sheet along its length
JOIN_FRACTION = 0.12
METHOD = ("side view: holes closed by the sheet (one per U-turn); contacts by cubic onsets "
          "of the column moment heights")


def _inflate(on, u: np.ndarray, v: np.ndarray):
    """The onset fit with its u0 uncertainty widened for correlated residuals.

    fit_onset's profile error takes the heights as independent; neighbouring columns share
    the background's residual, the table's texture and the blur, so with the residuals'
    lag-1 autocorrelation rho (AR(1)) the variance grows by (1 + rho) / (1 - rho).
    """
    if not np.isfinite(on.u0_err):
        return on
    order = np.argsort(u)
    res = v[order] - on.height(u[order])
    res = res - np.median(res)
    rho = float(np.clip((res[:-1] @ res[1:]) / max(res @ res, 1e-12), 0.0, 0.95))
    return replace(on, u0_err=float(on.u0_err * math.sqrt((1 + rho) / (1 - rho))))


def _table_surface(gray: np.ndarray, strip: int = 8):
    """Row of the table's top surface at column 0, slope, and the sign of the step."""
    h, w = gray.shape
    sm = cv2.GaussianBlur(gray.astype(np.float32), (0, 0), 1.0)
    cols = np.arange(strip // 2, w - strip // 2, strip)
    prof = cv2.resize(sm, (cols.size, h), interpolation=cv2.INTER_AREA)   # strip means
    d = np.diff(prof, axis=0)
    lo = h // 3                      # the table is in the lower two thirds (a side view)
    mean_d = np.median(d[lo:], axis=1)
    sign = 1.0 if abs(mean_d.max()) > abs(mean_d.min()) else -1.0
    dd = sign * d[lo:]
    j = np.argmax(dd, axis=0)
    jj = np.clip(j, 1, dd.shape[0] - 2)
    k = np.arange(cols.size)
    y0, y1, y2 = dd[jj - 1, k], dd[jj, k], dd[jj + 1, k]
    den = y0 - 2 * y1 + y2
    frac = np.where(den < 0, 0.5 * (y0 - y2) / np.where(den < 0, den, -1), 0.0)
    rows = lo + jj + 0.5 + np.clip(frac, -0.5, 0.5)     # d[i] sits between rows i and i+1
    strength = y1
    keep = strength > 0.5 * np.median(strength)
    x, y = cols[keep].astype(float), rows[keep]
    if x.size < 8:
        return None
    # a line through the *lowest* steps: layers lying on the table raise the step by
    # multiples of their thickness, never lower it. From a first line through all steps
    # (its slope is close: the table is near horizontal), keep those within 1.5 px of the
    # lowest few (the 95th percentile of the residual), refit, repeat.
    a, b = np.polyfit(x, y, 1)[::-1]
    for _ in range(4):
        r = y - (a + b * x)
        sel = r > np.percentile(r, 95) - 1.5
        if sel.sum() < 8:
            sel = r >= np.sort(r)[-8]
        a, b = np.polyfit(x[sel], y[sel], 1)[::-1]
    r = y - (a + b * x)
    sd = 1.4826 * float(np.median(np.abs(r[np.abs(r) < 1.0]))) + 0.02
    sel = np.abs(r) < max(3.0 * sd, 0.3)
    if sel.sum() >= 8:
        a, b = np.polyfit(x[sel], y[sel], 1)[::-1]
    return float(b), float(a), sign, int(sel.sum())


def _background(gray: np.ndarray, above: np.ndarray, exclude: np.ndarray) -> np.ndarray:
    """A cubic surface through the background pixels (above the table, not sheet), fitted
    on every 4th pixel and evaluated as a sum of outer products (cheap at full size)."""
    h, w = gray.shape
    yy, xx = np.mgrid[0:h:4, 0:w:4]
    sel = above[::4, ::4] & ~exclude[::4, ::4]
    X, Y = xx[sel] / w - 0.5, yy[sel] / h - 0.5
    powers = [(i, j) for i in range(4) for j in range(4 - i)]
    A = np.stack([X ** i * Y ** j for i, j in powers], -1)
    coef, *_ = np.linalg.lstsq(A, gray[::4, ::4][sel], rcond=None)
    xs = (np.arange(w) / w - 0.5).astype(np.float32)
    ys = (np.arange(h) / h - 0.5).astype(np.float32)
    out = np.zeros((h, w), np.float32)
    for c, (i, j) in zip(coef, powers):
        out += np.float32(c) * np.outer(ys ** j, xs ** i)
    return out


def _contour_normals(P: np.ndarray, k: int = 3) -> np.ndarray:
    t = np.roll(P, -k, axis=0) - np.roll(P, k, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-9)
    return np.stack([t[:, 1], -t[:, 0]], 1)


def measure_stack_side(gray: np.ndarray) -> StackFrameResult:
    """Fold count and per-fold lengths of a side view of a folded strip (module docstring)."""
    gray = np.asarray(gray, dtype=np.float64)
    base = dict(view="side", method=METHOD)
    if gray.ndim != 2 or min(gray.shape) < 32:
        return StackFrameResult("bad_image", f"expected a 2-D grey image of at least 32 x 32 px, "
                                f"got shape {gray.shape}", **base)
    h, w = gray.shape
    ts = _table_surface(gray)
    if ts is None:
        return StackFrameResult("no_table", "no_table: no near-horizontal step across the frame",
                                **base)
    slope, row0, step_sign, _ = ts
    cos_a = 1.0 / math.hypot(1.0, slope)
    Yr, Xc = np.mgrid[0:h, 0:w]
    v_img = (row0 + slope * Xc - Yr) * cos_a            # height above the table surface, px
    above = v_img > 2.0
    # first pass: background without a sheet mask, to find the sheet; second with it
    bg = _background(gray, above & (v_img < 0.9 * h), np.zeros_like(above))
    resid = gray - bg
    noise = 1.4826 * float(np.median(np.abs(resid[above] - np.median(resid[above])))) + 1e-6
    # the sheet's polarity: the side of the background its strongest pixels lie on
    lo, hi = np.percentile(resid[above], [0.2, 99.8])
    pol = 1.0 if abs(hi) > abs(lo) else -1.0
    rough = (pol * resid > 6 * noise) & above
    bg = _background(gray, above, cv2.dilate(rough.astype(np.uint8), np.ones((9, 9))) > 0)
    sig = (pol * (gray - bg)).astype(np.float32)
    sig_above = sig[above]
    noise = 1.4826 * float(np.median(np.abs(sig_above - np.median(sig_above)))) + 1e-6
    peak = float(np.percentile(sig_above, 99.9))
    if not peak > 8 * noise:
        return StackFrameResult("no_sheet", "no_sheet: nothing stands out from the background "
                                "above the table", **base)
    sheet = (sig > max(5 * noise, 0.25 * peak)) & above
    solid = sheet | (v_img <= 2.0)
    n, lab, stats, _ = cv2.connectedComponentsWithStats((~solid).astype(np.uint8), connectivity=4)
    # apparent thickness: the short runs of sheet pixels down the columns (a loop's branches;
    # the stack's layers merge into longer runs)
    col = sheet[:, ::2].astype(np.int8)
    edges = np.diff(np.vstack([np.zeros((1, col.shape[1]), np.int8), col,
                               np.zeros((1, col.shape[1]), np.int8)]), axis=0)
    starts, ends = np.nonzero(edges.T == 1), np.nonzero(edges.T == -1)
    lengths = ends[1] - starts[1]
    thick = float(np.percentile(lengths, 25)) if lengths.size else 1.0
    thick = max(1.0, min(thick, 0.05 * h))
    # every background region closed off from the frame's border; a loose fibre reaching
    # across a loop splits its hole, so holes separated by a barrier thinner than
    # :data:`FIBRE_BARRIER_PX` are one (the walls between two loops are two sheets and a
    # clearance: thicker)
    inner = np.zeros((h, w), np.uint8)
    for k in range(1, n):
        x, y, ww, hh, area = stats[k]
        if not (x == 0 or y == 0 or x + ww >= w or y + hh >= h):
            inner[lab == k] = 1
    r = FIBRE_BARRIER_PX // 2 + 1
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    merged = cv2.morphologyEx(inner, cv2.MORPH_CLOSE, disk)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(merged, connectivity=4)
    folds = []
    for k in range(1, n):
        x, y, ww, hh, area = stats[k]
        m = lab == k
        vv = v_img[m]
        height = float(vv.max() - vv.min())
        if height < max(MIN_HOLE_HEIGHT_PX, MIN_HOLE_ASPECT * ww):
            continue
        ys, xs = np.nonzero(m)
        i = int(np.argmin(vv))
        col, row = xs[i], ys[i]
        below = solid[row + 1:, col]
        if below.size and not below[: max(1, int(math.ceil(row0 + slope * col)) - row)].all():
            continue                     # stands on something other than the stack
        folds.append((m, xs, ys, vv))
    if not folds:
        return StackFrameResult("no_fold", "no_fold: no U-turn (no hole closed by the sheet "
                                "above the table)", n_folds=0, thickness_px=thick, **base)
    table = Table(row0=row0, slope=slope, thickness_px=thick, blur_px=float("nan"),
                  polarity=int(pol), rms_px=float("nan"))
    u_img = (Xc + slope * (Yr - row0)) * cos_a
    folds.sort(key=lambda f: f[1].mean())
    out, notes = [], []
    for idx, (m, xs, ys, vv) in enumerate(folds, 1):
        others = [(float(u_img[f[0]].min()), float(u_img[f[0]].max()))
                  for j, f in enumerate(folds, 1) if j != idx]
        res = _measure_uturn(idx, m, sig, u_img, v_img, thick, table, noise, others)
        if isinstance(res, str):
            # counted, but not measured: its side and extent only, lengths NaN
            notes.append(f"U-turn {idx}: {res}")
            res = _unmeasured(idx, m, u_img, v_img, thick)
        out.append(res)
    message = f"{len(folds)} U-turn(s)" + (f"; lengths not measured for {'; '.join(notes)}"
                                           if notes else "")
    return StackFrameResult("ok", message, n_folds=len(folds), folds=tuple(out), table=table,
                            thickness_px=thick, extras={"noise": noise}, **base)


def _column_moments(sig, u_img, v_img, u_cols, v_lo, v_hi, table: Table, noise: float):
    """sum(sig v) and sum(sig) down the table's normal at positions ``u_cols`` (px)."""
    cos_a = 1.0 / math.hypot(1.0, table.slope)
    tang = np.array([1.0, table.slope]) * cos_a
    nrm = np.array([table.slope, -1.0]) * cos_a          # up
    r = np.arange(v_lo, v_hi + 1e-9, 0.5)
    foot = np.stack([u_cols * tang[0] - table.slope * 0, 0 * u_cols], 1)
    # point at (u, v): foot of u on the surface line, plus v along the normal
    x0 = u_cols * tang[0] + (-table.row0 * table.slope) * cos_a * tang[0]
    y0 = table.row0 + table.slope * x0
    px = (x0[:, None] + r[None] * nrm[0]).astype(np.float32)
    py = (y0[:, None] + r[None] * nrm[1]).astype(np.float32)
    del foot
    prof = cv2.remap(sig, px, py, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=0).astype(float)
    # what is left of the background in each column (the smooth surface is not exact to a
    # fraction of the noise, and the moment weighs it by the height): its median over the
    # samples without sheet, removed; then only samples clearly on the sheet are summed
    bgk = np.where(prof < 3 * noise, prof, np.nan)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # a column all on the sheet
        off = np.nanmedian(bgk, axis=1)
    prof = prof - np.nan_to_num(off)[:, None]
    prof = np.where(prof > 3 * noise, prof, 0.0)
    return (prof * r[None]).sum(1) * 0.5, prof.sum(1) * 0.5


def m_dil(m: np.ndarray, thick: float) -> np.ndarray:
    """The ring of pixels around a hole within reach of its sheet."""
    k = int(2 * math.ceil(thick) + 3)
    return (cv2.dilate(m.astype(np.uint8), np.ones((k, k), np.uint8)) > 0) & ~m


def _side_of(uu: np.ndarray, vv: np.ndarray, thick: float):
    """Floor, height, the floor's ends and the side the nose bulges to, from a hole."""
    floor = float(np.percentile(vv, 1))
    low = vv < floor + 2 * thick
    a, b = float(uu[low].min()), float(uu[low].max())
    U0, U1 = float(uu.min()), float(uu.max())
    end = "right" if (U1 - b) > (a - U0) else "left"
    return floor, float(vv.max() - floor), a, b, U0, U1, end


def _unmeasured(idx, m, u_img, v_img, thick) -> UTurnMeasurement:
    floor, H, a, b, U0, U1, end = _side_of(u_img[m], v_img[m], thick)
    nan = float("nan")
    return UTurnMeasurement(idx, end, nan, nan, nan, nan, float(floor), nan, nan, nan, nan,
                            float(H), float(U1 if end == "right" else U0), float(m.sum()))


def _measure_uturn(idx, m, sig, u_img, v_img, thick, table, noise, others):
    floor, H, a, b, U0, U1, end = _side_of(u_img[m], v_img[m], thick)
    sgn = 1 if end == "right" else -1
    # the hole's outline (ordered), its part above the join height, moved into the sheet
    cnts, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    P = max(cnts, key=len)[:, 0, :].astype(float)
    hP = table.height(P)
    join = floor + max(JOIN_FRACTION * H, 2 * thick + 1)
    keep = hP > join
    if keep.sum() < 10:
        return "the loop is too small to trace"
    # roll so the kept points are one run, then order it from the lift-off side
    start = int(np.flatnonzero(~keep)[0]) if (~keep).any() else 0
    P, keep = np.roll(P, -start, 0), np.roll(keep, -start)
    run = P[keep]
    nrm = _contour_normals(run)
    # outward: away from the hole's pixels
    probe = np.round(run + 2.0 * nrm).astype(int)
    probe[:, 0] = np.clip(probe[:, 0], 0, m.shape[1] - 1)
    probe[:, 1] = np.clip(probe[:, 1], 0, m.shape[0] - 1)
    if m[probe[:, 1], probe[:, 0]].mean() > 0.5:
        nrm = -nrm
    run = run + nrm * (0.5 + 0.5 * thick)
    run, mass = refine_along_normals(sig, run.astype(np.float64), half_width=thick + 2.0)
    run = run[mass > 0.2 * np.median(mass)]
    ur = table.along(run)
    # order from the lift-off end: the lift-off is on the nose side (its far u end)
    if sgn * (ur[0] - ur[-1]) < 0:
        run, ur = run[::-1], ur[::-1]
    vr = table.height(run)
    # one layer's signal: column integrals across the loop's top
    top = int(np.argmax(vr))
    tops = np.clip(np.arange(top - 4, top + 5), 0, len(run) - 1)
    Mt, I_top = _column_moments(sig, u_img, v_img, ur[tops], vr[top] - thick - 4,
                                vr[top] + thick + 4, table, noise)
    I1 = float(np.median(I_top))
    if not I1 > 0:
        return "no signal on the loop's top"
    # the moments are summed up to just above the join height: the rising sheet in every
    # window column, and nothing of the loop's upper parts
    cap = join + thick + 3
    t_true = I1 / max(float(np.percentile(sig[m_dil(m, thick)], 99)), 1e-9)
    t_true = float(np.clip(t_true, 0.3, thick))
    mid = 0.5 * (a + b)
    contacts = []
    for which, u_guess, u_join in (("lift", b if sgn > 0 else a, ur[0]),
                                   ("touch", a if sgn > 0 else b, ur[-1])):
        # the onset rises towards +sgn from both contacts (module docstring). Columns reach
        # back from the guess (the hole's floor stays within two thicknesses of the layer
        # well past the contact, so the guess lies inside the onset) by 1.2 loop heights,
        # over the flat layer; but never past the middle of the loop's floor (the other
        # contact) nor into another loop
        u_from = u_guess - sgn * 1.2 * H
        if which == "lift":
            u_from = max(u_from, mid) if sgn > 0 else min(u_from, mid)
        for lo_, hi_ in others:
            if sgn > 0 and hi_ < u_join and u_from < hi_ + 2 * thick:
                u_from = max(u_from, hi_ + 2 * thick)
            if sgn < 0 and lo_ > u_join and u_from > lo_ - 2 * thick:
                u_from = min(u_from, lo_ - 2 * thick)
        cols = np.arange(u_from, u_join, sgn * 1.0)
        if cols.size < 8:
            return f"too few columns by its {which} contact"
        M, I = _column_moments(sig, u_img, v_img, cols, -thick - 3, cap, table, noise)
        # the number of bands down a column is the same on both sides of a contact (the
        # sheet lifting off was the layer); a change in it (the free end of a layer, another
        # loop's foot) is not the onset: the window stops where the column's signal, from
        # the join backwards, departs from its value there by half a layer's
        ref = float(np.median(I[-max(5, I.size // 6):]))
        off_run = np.flatnonzero(np.abs(I[::-1] - ref) > 0.5 * I1)
        if off_run.size:
            keep_from = I.size - off_run[0]
            cols, M, I = cols[keep_from:], M[keep_from:], I[keep_from:]
        if cols.size < 8:
            return f"too few columns by its {which} contact"
        hgt = M / I1
        ok = I > 0.3 * np.median(I)
        # the moment heights end at the join; the traced branch beyond it, up to 0.35 H
        # (the nose turns vertical at 0.51 H), constrains how the onset grows. Both as
        # heights above the layer's centreline: the moments less their flat level far from
        # the contact, the trace less the floor's centreline
        flat = float(np.median(hgt[ok][: max(5, ok.sum() // 5)]))
        layer_c = floor - 0.5 * t_true if which == "lift" else floor + 0.5 * t_true
        seq = np.arange(len(ur)) if which == "lift" else np.arange(len(ur))[::-1]
        ext_u, ext_v = [], []
        last = u_join
        for j in seq:
            if vr[j] - floor > 0.35 * H:
                break
            if sgn * (ur[j] - last) > 0:          # single-valued in u, moving away
                ext_u.append(ur[j])
                ext_v.append(vr[j] - layer_c)
                last = ur[j]
        ext_v = np.asarray(ext_v, float)
        if ext_v.size and ok[-3:].all():
            # the trace's heights are tied to the moments' at the join column (both see the
            # same sheet there; the floor's level from the hole's pixels is only good to a
            # fraction of a pixel, which would bend the onset)
            ext_v = ext_v - (ext_v[0] - (float(np.median(hgt[-3:])) - flat))
        uu = np.concatenate([cols[ok], ext_u])
        vv = np.concatenate([hgt[ok] - flat, ext_v])
        on = fit_onset(uu, vv, sgn)
        contacts.append(_inflate(on, uu, vv))
    lift, touch = contacts
    for which, on in (("lift-off", lift), ("touch-down", touch)):
        if not (np.isfinite(on.u0) and np.isfinite(on.u0_err)):
            return f"its {which} was not located (the onset fit has no minimum)"

    def onset_piece(on, u_join, v_join, u0=None):
        u0 = on.u0 if u0 is None else u0
        us = np.linspace(u0, u_join, max(4, int(abs(u_join - u0))))
        vs = on.height(us)
        # the onset's top and the traced point do not meet exactly: a straight link
        return float(np.sum(np.hypot(np.diff(us), np.diff(vs)))) + abs(v_join - vs[-1]), \
            abs(v_join - vs[-1])

    if len(run) > 8:
        _, s_sm, _, _ = smooth_centreline(run, lam=max(3.0, thick) ** 4)
        d_run = float(s_sm[-1])
    else:
        d_run = float(np.sum(np.hypot(*np.diff(run, axis=0).T)))
    v_lift = vr[0] - (floor - 0.5 * t_true)      # above the layer it lifts off
    v_touch = vr[-1] - (floor + 0.5 * t_true)    # above the layer it lands on
    p_l, mis_l = onset_piece(lift, ur[0], v_lift)
    p_t, mis_t = onset_piece(touch, ur[-1], v_touch)
    b_px = d_run + p_l + p_t
    gap = abs(lift.u0 - touch.u0)
    # moving a tangential contact along its flat layer trades gap for b: the length
    # changes only through the onset's slope; its sensitivity, by moving each contact by
    # its uncertainty, plus the links' mismatch
    sens = []
    for on, uj, vj, other in ((lift, ur[0], v_lift, touch.u0), (touch, ur[-1], v_touch, lift.u0)):
        for dd in (-1.0, 1.0):
            u0 = on.u0 + dd * on.u0_err
            pl, _ = onset_piece(on, uj, vj, u0)
            base_p, _ = onset_piece(on, uj, vj)
            sens.append(abs((pl - base_p) + (abs(u0 - other) - gap)))
    err = float(math.sqrt(max(sens[0], sens[1]) ** 2 + max(sens[2], sens[3]) ** 2
                          + mis_l ** 2 + mis_t ** 2) + 0.5)
    return UTurnMeasurement(
        index=idx, end=end, liftoff_u=float(lift.u0), liftoff_err=float(lift.u0_err),
        touchdown_u=float(touch.u0), touchdown_err=float(touch.u0_err),
        base_v=float(floor - 0.5 * t_true), gap_px=float(gap), b_px=float(b_px),
        length_px=float(gap + b_px), length_err=err, height_px=float(H + t_true),
        nose_u=float(U1 if sgn > 0 else U0), area_px2=float(m.sum()))
