"""The free end: where the strip stops along its last straight stretch, and the tip across it.

Along the end's straight last stretch (the line fitted to the band's middle over the last
30 px, refitted up to the end once found), the residual integrated across the band's core
every 0.25 px, m(t); the end is where m crosses halfway between the strip's own level (the
stations just before the end) and what follows (background, or a fibre carrying on past the
end), by linear interpolation: for a square end blurred by any symmetric PSF, exactly the
end. Its error adds the noise and the difference between the two halves of the window (a
slanted or ragged end). Profiles within a half-width of the end are cut by it and are left
out; the tip's position across the line comes from the last 15% of the strip fitted with
c0 + c1 a + c4 a^4 in the distance a from the end (a free end carries no moment and no
shear: curvature and its derivative vanish there).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .centerline import MARGIN, Line
from .result import NAN, FrameFailure
from .robust import robust_lstsq
from .sampling import H_STEP, offsets, residual_along
from .segment import Detection


@dataclass(frozen=True)
class FreeEnd:
    tip: np.ndarray            # (x, y) px in the work image
    t_err: float               # one-sigma along the end tangent, px
    t_end: float               # straight piece from the spline's last station to the tip, px
    s_e: float                 # arc length (station frame) of that last station


def align_end_line(img, grid, cell, polarity, e_xy, t_hat, t_lo, t_hi, half):
    """Put the end-search line on the strip: the middle of the band across the line (the
    centroid above half the peak, every 0.5 px of t in [t_lo, t_hi]) fitted with a straight
    line, which the free end's last stretch is. Returns the corrected (point, direction)."""
    t = np.arange(t_lo, t_hi + 1e-9, 0.5)
    if len(t) < 6:
        return e_xy, t_hat
    u = offsets(half)
    n_hat = np.array([-t_hat[1], t_hat[0]])
    X = e_xy[0] + t[:, None] * t_hat[0] + u[None, :] * n_hat[0]
    Y = e_xy[1] + t[:, None] * t_hat[1] + u[None, :] * n_hat[1]
    P = residual_along(img, grid, cell, polarity, X, Y)
    peak = P.max(axis=1)
    w = np.maximum(P - 0.5 * peak[:, None], 0.0)
    uc = (w * u[None, :]).sum(axis=1) / np.maximum(w.sum(axis=1), 1e-300)
    keep = peak > 0.5 * np.median(peak)
    for _ in range(3):
        if keep.sum() < 6:
            return e_xy, t_hat
        b, a = np.polyfit(t[keep], uc[keep], 1)
        r = uc - (a + b * t)
        sig = 1.4826 * float(np.median(np.abs(r[keep])))
        new = keep & (np.abs(r) <= max(3.0 * sig, 0.05))
        if np.array_equal(new, keep):
            break
        keep = new
    d = t_hat + b * n_hat
    return e_xy + a * n_hat, d / math.hypot(*d)


def end_search(img, grid, cell, polarity, e_xy, t_hat, back, ahead, half, plateau_from,
               plateau):
    """The free end along the line through ``e_xy`` in direction ``t_hat``.

    m(t) is the residual integrated across a window of +-``half`` at each t (0.25 px steps,
    smoothed over 0.75 px), from -``back`` to +``ahead``; ``plateau`` is the strip's own m
    (the median over the stations near the end). The end is the first fall below half the
    plateau after ``plateau_from``, unless an earlier step leads from the strip's level
    (> 0.75 plateau) to a level below 0.65 of it: then a fibre carries on past the end, and
    the step is the end. Either way the end is where m crosses the mean of its levels just
    before and just after the step, by linear interpolation (for a square end blurred by any
    symmetric PSF, exactly the end). Returns (t_end, t_err) or (nan, nan) if the end is not
    inside the image."""
    H, W = img.shape
    dt = 0.25
    t = np.arange(-back, ahead + 1e-9, dt)
    u = offsets(half)
    n_hat = np.array([-t_hat[1], t_hat[0]])
    X = e_xy[0] + t[:, None] * t_hat[0] + u[None, :] * n_hat[0]
    Y = e_xy[1] + t[:, None] * t_hat[1] + u[None, :] * n_hat[1]
    P = residual_along(img, grid, cell, polarity, X, Y)
    m = np.convolve(np.pad(P.sum(axis=1) * H_STEP, 1, mode="edge"), np.ones(3) / 3,
                    mode="valid")
    cx = e_xy[0] + t * t_hat[0]
    cy = e_xy[1] + t * t_hat[1]
    centre_in = (cx >= -0.5) & (cx <= W - 0.5) & (cy >= -0.5) & (cy <= H - 0.5)
    if not plateau > 0:
        return NAN, NAN
    after = np.nonzero((t > plateau_from) & (m < 0.5 * plateau))[0]
    if len(after) == 0:
        return NAN, NAN
    j_half = int(after[0])
    na = 6                                     # 1.5 px either side of a step
    j0 = max(int(np.searchsorted(t, plateau_from)), na)
    j_end = j_half
    js = np.arange(j0, min(j_half + na, len(m) - na))
    if len(js):
        before, aft = m[js - na], m[js + na]
        step = (before >= 0.75 * plateau) & (aft <= 0.65 * plateau)
        if step.any():
            drop = np.where(step, before - aft, -np.inf)
            j_end = int(js[np.argmax(drop)])
    n2 = 8                                     # 2 px of level
    # before the step: the strip's own level (fibres crossing the window near the end
    # would inflate a local one); after it (from 3 px on): what is there (background, or a
    # fibre)
    hi_lev = m[min(j_end + 2 * na, len(m) - 1):min(j_end + 2 * na + n2, len(m))]
    level = 0.5 * (plateau + float(np.median(hi_lev)))
    # the crossing of that level nearest the step
    js = np.arange(max(j_end - 2 * na, 1), min(j_end + 2 * na, len(m) - 1))
    cross = js[(m[js - 1] >= level) & (m[js] < level)]
    if len(cross) == 0:
        cross = np.array([j_end])
    i = int(cross[np.argmin(np.abs(cross - j_end))])
    if not centre_in[i]:
        return NAN, NAN
    t0, t1, m0, m1 = t[i - 1], t[i], m[i - 1], m[i]
    te = t0 + (m0 - level) / (m0 - m1) * (t1 - t0) if m0 != m1 else t1
    # noise of the smoothed m (its scatter about a running median where it is flat), over
    # the edge's slope
    slope = max(abs(m[min(i + 2, len(m) - 1)] - m[max(i - 3, 0)]) / (5 * dt), 1e-12)
    flat = m[t <= plateau_from]
    if len(flat) > 12:
        sig_m = 1.4826 * float(np.median(np.abs(np.diff(flat[::4])))) / math.sqrt(2.0)
    else:
        sig_m = 0.0
    # the end's own definition: the two halves of the window (either side of the line) put
    # it where they put it; a slanted or ragged end shows as a difference
    halves = []
    for side in (u < 0, u > 0):
        mh = np.convolve(np.pad(P[:, side].sum(axis=1) * H_STEP, 1, mode="edge"),
                         np.ones(3) / 3, mode="valid")
        lev = 0.5 * (float(np.median(mh[t <= plateau_from])) +
                     float(np.median(mh[min(j_end + 2 * na, len(mh) - 1):
                                        min(j_end + 2 * na + n2, len(mh))])))
        c = js[(mh[js - 1] >= lev) & (mh[js] < lev)]
        if len(c):
            k = int(c[np.argmin(np.abs(c - j_end))])
            halves.append(t[k - 1] + (mh[k - 1] - lev) / (mh[k - 1] - mh[k]) * dt
                          if mh[k - 1] != mh[k] else t[k])
    spread = abs(halves[0] - halves[1]) if len(halves) == 2 else 0.0
    terr = math.sqrt((sig_m / slope) ** 2 + (0.5 * spread) ** 2 + 0.05 ** 2)
    return float(te), float(terr)


def tip_across(pts: np.ndarray, tip: np.ndarray, t_hat: np.ndarray, ell: float):
    """The tip's position across the line from the points within ``ell`` px behind it: a free
    end carries no moment and no shear, so curvature and its derivative vanish there and the
    line is c0 + c1 a + c4 a^4 in the distance a back from the end. ``tip`` keeps its place
    along the line. Returns (tip, one-sigma error across) or None if too few points."""
    t = np.asarray(t_hat, float) / math.hypot(*t_hat)
    tip = np.asarray(tip, float).copy()
    for _ in range(3):
        n = np.array([-t[1], t[0]])
        d = pts - tip
        a = -(d @ t)
        sel = (a > 0) & (a <= ell)
        if sel.sum() < 8:
            return None
        a, b = a[sel], (d @ n)[sel]
        X = np.column_stack([np.ones(a.size), a, (a / ell) ** 4])
        coef, cov = robust_lstsq(X, b)
        tip = tip + coef[0] * n
        t = t - coef[1] * n
        t /= math.hypot(*t)
        if abs(coef[0]) < 1e-6 and abs(coef[1]) < 1e-9:
            break
    return tip, math.sqrt(max(float(cov[0, 0]), 0.0))


def find_free_end(img: np.ndarray, det: Detection, line: Line) -> FreeEnd:
    """The free end of ``line`` (refitted in place without the profiles the end cuts);
    raises :class:`FrameFailure` ("tip_outside") when the end is not inside the image."""
    grid, cell, polarity = det.grid, det.cell, det.polarity
    sp2, s_2, w_med, half_e = line.sp, line.s, line.width, line.half_end
    good = line.good
    # --- free end along the end tangent
    s_e = sp2.s[line.i_last]
    e_xy = sp2(np.array([s_e]))[0]
    back = min(max(2.0 * w_med + 6.0, 30.0), 0.5 * (s_e - sp2.s[line.i_first]))
    tb = sp2(np.array([max(s_e - back, sp2.s[line.i_first])]), 1)[0]
    te_ = sp2(np.array([s_e]), 1)[0]
    t_hat = tb + te_
    t_hat /= math.hypot(*t_hat)
    # the strip's own level of m: the stations just before the end, same window (the level
    # drifts along a strip with the lighting, a shadow, or a fabric's thickness)
    near_end = good & (s_2 >= s_e - max(40.0, 6.0 * w_med)) & (s_2 <= s_e)
    plateau_e = float(np.median(line.mfix[near_end] if near_end.any() else line.mfix[good]))
    wide = 0.5 * w_med + MARGIN + 1.0
    e_xy, t_hat = align_end_line(img, grid, cell, polarity, e_xy, t_hat, -back, 0.0, wide)
    t_end, t_err = end_search(img, grid, cell, polarity, e_xy, t_hat, back,
                              3.0 * w_med + 40.0, half_e, -0.5 * w_med - 2.0, plateau_e)
    if math.isfinite(t_end):
        # again, with the line fitted up to the end just found
        e_xy, t_hat = align_end_line(img, grid, cell, polarity, e_xy, t_hat, -back,
                                     t_end - (0.5 * w_med + 2.0), wide)
        t_end, t_err = end_search(img, grid, cell, polarity, e_xy, t_hat, back,
                                  3.0 * w_med + 40.0, half_e, -0.5 * w_med - 2.0, plateau_e)
    if not math.isfinite(t_end):
        raise FrameFailure("tip_outside", "the free end was not found inside the image (the "
                           "strip runs out of the frame, or its end is hidden)",
                           polarity=polarity)
    tip = e_xy + t_end * t_hat
    # profiles within a half-width (and the blur) of the end are cut by it and lean with the
    # end's small asymmetries: refit without them, and carry the tip across onto the refit
    s_tip = s_e + t_end
    s_cut = s_tip - (0.5 * w_med + 2.0)
    end_zone = good & (s_2 > s_cut)
    if end_zone.any() and (good & (s_2 <= s_cut)).sum() >= 8:
        line.refit(good & (s_2 <= s_cut))
        line.i_last = int(np.nonzero(line.good)[0][-1])
        s_e = s_2[line.i_last]
        e_new = line.sp(np.array([s_e]))[0]
        t_new = line.sp(np.array([s_e]), 1)[0]
        t_new /= math.hypot(*t_new)
        tip = e_new + float((tip - e_new) @ t_new) * t_new
    # across the line, the tip from the points before it and the free end's mechanics
    est = tip_across(line.pts[line.good], tip, t_hat, float(np.clip(0.15 * s_2[-1], 15.0, 100.0)))
    if est is not None:
        tip = est[0]
    e_xy = line.sp(np.array([s_2[line.i_last]]))[0]
    t_end = float(math.hypot(*(tip - e_xy)))
    return FreeEnd(tip=tip, t_err=t_err, t_end=t_end, s_e=float(s_e))
