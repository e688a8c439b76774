"""Top view of a folded disc: the sector's apex, radius and angle -> the fold count.

Folding a disc halves its sector each time, so after n folds the sector angle is
alpha = pi / 2^(n-1) (theory.stacking), i.e. n = log2(2 pi / alpha). The kernel:

1. segments the sheet against the plate: a smooth (cubic) plate fitted without the sheet,
   the sheet where the frame departs from it by half the sheet's contrast, of either sign
   (the polarity is found); the largest region inside the frame, holes filled;
2. moves every boundary pixel to the sub-pixel crossing of the grey level halfway between
   the sheet's and the plate's medians, along the local gradient (unbiased for a
   symmetric blur);
3. finds the apex as the centre of the arc: the apex is a boundary point and the whole arc
   lies at one distance R from it, so the boundary point with most boundary at its largest
   distance is the apex candidate, refined by a geometric circle fit to those arc points;
   a boundary that is one circle is the unfolded disc (n = 0);
4. fits the two straight edges as free lines to the boundary points between the apex and
   the arc (each side of the arc's bisector): the angle between them is alpha, with an
   uncertainty from each line's residuals. A second, independent estimate, 2 A / R^2 from
   the area inside the sub-pixel outline (shoelace), checks that the shape is a sector.

The count is round(log2(2 pi / alpha)); it is ``ok`` only if alpha lies within
:data:`POWER_TOL` (in log2) of pi / 2^(n-1), else ``not_power_of_two``: a sector that is not a
power-of-two fraction of the disc was not folded in halves (or the edges were misread),
and its rounded count is reported but not trusted. Angles are in image coordinates
(atan2(dy, dx), y down).
"""
from __future__ import annotations

import math

import cv2
import numpy as np
from scipy.optimize import least_squares

from .result import StackFrameResult

#: largest |log2(2 pi / alpha) - n| accepted as n folds (2^0.15 = 1.11: the angle within 11%
#: of the power-of-two fraction; neighbouring counts differ by 1, i.e. a factor 2 in angle)
POWER_TOL = 0.15
#: largest relative difference between the edge angle and the area angle 2 A / R^2
AREA_TOL = 0.06
METHOD = "top view: apex = centre of the arc, angle between the two edge lines"


def _plate(sm4: np.ndarray, exclude4: np.ndarray | None) -> np.ndarray:
    """A cubic surface through the plate's pixels of a 4x-decimated frame (``exclude4``
    left out), evaluated on that grid."""
    h, w = sm4.shape
    Y, X = np.mgrid[0:h, 0:w]
    X, Y = X / w - 0.5, Y / h - 0.5
    B = np.stack([X ** i * Y ** j for i in range(4) for j in range(4 - i)], -1)
    sel = np.ones(sm4.shape, bool) if exclude4 is None else ~exclude4
    coef, *_ = np.linalg.lstsq(B[sel], sm4[sel], rcond=None)
    return B @ coef


def _sheet_mask(gray: np.ndarray) -> tuple[np.ndarray | None, str]:
    """The sheet: where the frame departs from a smooth plate by more than half the
    sheet's contrast (the plate refitted without the sheet; polarity from the larger
    excursion), largest component inside the frame, holes filled."""
    sm = cv2.GaussianBlur(gray.astype(np.float32), (0, 0), 1.5).astype(float)
    sm4 = sm[::4, ::4]
    exclude = None
    for _ in range(3):
        res4 = sm4 - _plate(sm4, exclude)
        lo, hi = np.percentile(res4, [0.1, 99.9])
        pol = 1.0 if abs(hi) > abs(lo) else -1.0
        peak = max(abs(hi), abs(lo))
        exclude = cv2.dilate((pol * res4 > 0.25 * peak).astype(np.uint8), np.ones((5, 5))) > 0
    plate = res4[~exclude] if (~exclude).sum() > 100 else res4.ravel()
    h, w = gray.shape
    # the plate back at full resolution (a cubic is smooth: linear interpolation is exact
    # to far below the noise); decimated pixel k sits at full-resolution 4 k
    base = _plate(sm4, exclude).astype(np.float32)
    full = cv2.resize(base, (base.shape[1] * 4, base.shape[0] * 4), interpolation=cv2.INTER_LINEAR)
    shift = np.float32([[1, 0, 1.5], [0, 1, 1.5]])   # resize puts sample k at 4 k + 1.5
    full = cv2.warpAffine(full, shift, (w, h), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE, dst=None)
    res = sm - full
    sd = 1.4826 * float(np.median(np.abs(plate - np.median(plate)))) + 1e-9
    if not peak > 6 * sd:
        return None, "no_sheet: nothing stands out from the plate"
    # the sheet's own level: the median of the clearly-sheet pixels (the peak percentile
    # is noise-high), the mask at half of it
    level = float(np.median(pol * res[pol * res > 0.5 * peak]))
    bw = (pol * res > 0.5 * level).astype(np.uint8)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(bw, connectivity=8)
    best, best_area = None, 0
    for k in range(1, n):
        x, y, ww, hh, area = stats[k]
        if x == 0 or y == 0 or x + ww >= w or y + hh >= h:
            continue            # cut by the frame: not a whole sheet
        if area > best_area:
            best, best_area = (lab == k), area
    if best is None or best_area < 200:
        return None, "no_sheet: no region inside the frame stands out from the plate"
    cnts, _ = cv2.findContours(best.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    out = np.zeros(gray.shape, np.uint8)
    cv2.drawContours(out, cnts, -1, 1, thickness=cv2.FILLED)
    return out.astype(bool), "ok"


def _subpixel_boundary(gray: np.ndarray, mask: np.ndarray, sign: float):
    """Boundary pixels moved along the gradient to where the grey level crosses halfway
    between the plate and the sheet *there* (levels read 4-7 px out on each side, so a
    gradient of the illumination across the frame does not tilt the edges)."""
    cnts, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    P = max(cnts, key=len)[:, 0, :].astype(np.float64)
    sm = cv2.GaussianBlur(gray.astype(np.float32), (0, 0), 1.0)
    gx = cv2.Sobel(sm, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(sm, cv2.CV_32F, 0, 1, ksize=3)
    iy, ix = P[:, 1].astype(int), P[:, 0].astype(int)
    g = np.stack([gx[iy, ix], gy[iy, ix]], 1).astype(float)
    nrm = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12) * sign
    steps = np.arange(-7.0, 7.01, 0.25)
    X = (P[:, 0:1] + steps[None] * nrm[:, 0:1]).astype(np.float32)
    Y = (P[:, 1:2] + steps[None] * nrm[:, 1:2]).astype(np.float32)
    prof = cv2.remap(sm, X, Y, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE).astype(float) * sign
    outer = np.median(prof[:, steps <= -4], axis=1)
    inner = np.median(prof[:, steps >= 4], axis=1)
    # the crossing on the lightly smoothed copy too: noise moves a raw crossing by
    # noise / slope, and a symmetric blur does not move a straight edge's mid-level crossing
    # (on the arc, by sigma^2 / 2R: under 0.01 px here)
    prof -= 0.5 * (outer + inner)[:, None]
    # prof rises through 0 along +normal (towards the sheet); take the crossing nearest 0
    s = np.sign(prof)
    cross = (s[:, :-1] <= 0) & (s[:, 1:] > 0) & (np.abs(steps[:-1]) <= 3)[None]
    centre = np.abs(steps[:-1] + 0.125)
    cost = np.where(cross, centre[None], np.inf)
    j = np.argmin(cost, axis=1)
    k = np.arange(len(P))
    good = np.isfinite(cost[k, j]) & (inner - outer > 0)
    a, b = prof[k, j], prof[k, j + 1]
    f = np.where(b - a > 0, -a / np.where(b - a > 0, b - a, 1), 0.5)
    off = steps[j] + 0.25 * np.clip(f, 0, 1)
    return (P + off[:, None] * nrm)[good], P


def _circle_fit(P: np.ndarray, c0, r0):
    def res(p):
        return np.hypot(P[:, 0] - p[0], P[:, 1] - p[1]) - p[2]

    sol = least_squares(res, [c0[0], c0[1], r0])
    J = sol.jac
    dof = max(len(P) - 3, 1)
    s2 = float(sol.fun @ sol.fun) / dof
    try:
        cov = np.linalg.inv(J.T @ J) * s2
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.nan)
    return sol.x, np.sqrt(np.clip(np.diag(cov), 0, None)), float(np.sqrt(s2))


def _kasa(P: np.ndarray):
    A = np.c_[2 * P, np.ones(len(P))]
    bb = (P ** 2).sum(1)
    (cx, cy, k), *_ = np.linalg.lstsq(A, bb, rcond=None)
    return (cx, cy), math.sqrt(max(k + cx * cx + cy * cy, 0.0))


def _find_apex(P: np.ndarray, tol_px: float):
    """Boundary point with the most boundary at its largest distance (the arc)."""
    step = max(1, len(P) // 400)
    cand = P[::step]
    d = np.hypot(cand[:, None, 0] - P[None, :, 0], cand[:, None, 1] - P[None, :, 1])
    R = np.percentile(d, 99.5, axis=1)
    tol = tol_px + 0.005 * R
    score = (np.abs(d - R[:, None]) < tol[:, None]).sum(1)
    i = int(np.argmax(score))
    return cand[i], float(R[i]), np.abs(d[i] - R[i]) < tol[i]


def _edge_line(Q: np.ndarray):
    """Free line through points Q: centroid, unit direction, and the direction's sigma."""
    m = Q.mean(0)
    U, S, Vt = np.linalg.svd(Q - m, full_matrices=False)
    u = Vt[0]
    t = (Q - m) @ u
    perp = (Q - m) @ np.array([-u[1], u[0]])
    # neighbouring boundary points share pixels, blur and the plate's texture: the
    # residuals along the edge are correlated. With their lag-1 autocorrelation rho (an
    # AR(1) picture), N points count as N (1 - rho) / (1 + rho) independent ones (and
    # never more than one in three)
    order = np.argsort(t)
    r = perp[order] - perp.mean()
    rho = float(np.clip((r[:-1] @ r[1:]) / max(r @ r, 1e-12), 0.0, 0.98)) if len(r) > 3 else 0.0
    n_eff = max(min(len(Q) * (1 - rho) / (1 + rho), len(Q) / 3.0), 3.0)
    sd = float(np.std(perp, ddof=2)) if len(Q) > 2 else float("nan")
    return m, u, sd / math.sqrt(max(float(t @ t) * n_eff / len(Q), 1e-12))


def measure_sector(gray: np.ndarray, *, power_tol: float = POWER_TOL,
                   area_tol: float = AREA_TOL) -> StackFrameResult:
    """Fold count of a folded disc seen from above (module docstring); pixels in, pixels out.

    Examples
    --------
    >>> from foldvision.synth._sector import sector_coverage
    >>> img = 0.3 + 0.5 * sector_coverage((200, 260), (60.0, 100.0), 150.0, -0.4, np.pi / 4)
    >>> r = measure_sector(img)
    >>> r.status, r.n_folds, round(math.degrees(r.sector_angle_rad))
    ('ok', 3, 45)
    """
    gray = np.asarray(gray, dtype=np.float64)
    if gray.ndim != 2 or min(gray.shape) < 16:
        return StackFrameResult("bad_image", f"expected a 2-D grey image of at least 16 x 16 px, "
                                f"got shape {gray.shape}", view="top", method=METHOD)
    mask, msg = _sheet_mask(gray)
    if mask is None:
        return StackFrameResult(msg.split(":")[0], msg, view="top", method=METHOD)
    ring = cv2.dilate(mask.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool) & ~mask
    core = cv2.erode(mask.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    if core.sum() < 20:
        return StackFrameResult("no_sheet", "no_sheet: the region is too thin to be a folded "
                                "disc", view="top", method=METHOD)
    S, B = float(np.median(gray[core])), float(np.median(gray[ring]))
    sign = 1.0 if S > B else -1.0
    # the sub-pixel outline; where the sheet is too narrow for levels on both sides (near
    # a sharp apex) points are dropped, so the apex is sought on the pixel outline Q
    P, Q = _subpixel_boundary(gray, mask, sign)
    # area inside the sub-pixel outline (the points are in contour order): shoelace
    area = 0.5 * abs(float(np.dot(P[:, 0], np.roll(P[:, 1], -1))
                           - np.dot(P[:, 1], np.roll(P[:, 0], -1))))
    base = dict(view="top", method=METHOD, area_px2=area)
    if len(P) < 40:
        return StackFrameResult("no_sheet", "no_sheet: the boundary is too short", **base)
    (cx, cy), r0 = _kasa(P)
    p, perr, rms = _circle_fit(P, (cx, cy), r0)
    # the whole boundary is one circle enclosing the area of a disc: an unfolded disc (a thin
    # sliver's two long edges also fit a huge circle, but not its area)
    if rms < 0.5 + 0.003 * p[2] and abs(area / (math.pi * p[2] ** 2) - 1) < area_tol:
        alpha = 2 * math.pi
        alpha_area = area / p[2] ** 2 * 2
        return StackFrameResult(
            "ok", "a whole disc: no fold", n_folds=0, sector_angle_rad=alpha,
            sector_angle_err_rad=0.0, sector_angle_area_rad=alpha_area, n_continuous=0.0,
            n_continuous_err=0.0, apex_xy=(float(p[0]), float(p[1])), radius_px=float(p[2]),
            radius_err_px=float(perr[2]), **base)
    c, R, _ = _find_apex(Q, 1.5)
    r_in = max(5.0, 0.08 * R)
    arc = np.abs(np.hypot(P[:, 0] - c[0], P[:, 1] - c[1]) - R) < 1.5 + 0.005 * R
    for _ in range(4):
        # the arc fixes R given the apex; the edges fix the apex (their intersection) and the
        # angle. A circle fitted to a short arc alone trades its centre against its radius
        # along the bisector, so the apex is taken from the edges once they are found.
        r = np.hypot(P[:, 0] - c[0], P[:, 1] - c[1])
        R = float(np.median(r[arc]))
        tol = 1.0 + 0.005 * R
        arc = np.abs(r - R) < tol
        edge = (r < R - 3 * tol) & (r > r_in)
        ang = np.arctan2(P[:, 1] - c[1], P[:, 0] - c[0])
        bis = math.atan2(np.sin(ang[arc]).mean(), np.cos(ang[arc]).mean())
        side = np.sin(ang - bis) > 0
        groups = [P[edge & side], P[edge & ~side]]
        if min(len(g) for g in groups) < 10:
            return StackFrameResult("no_edges", "no_edges: the boundary has no two straight "
                                    "edges between the arc and its centre (not a folded disc?)",
                                    apex_xy=tuple(map(float, c)), radius_px=R, **base)
        lines = [_edge_line(g) for g in groups]
        (m1, u1, _), (m2, u2, _) = lines
        # the grey levels each side of an edge are read up to 7 px out (_subpixel_boundary):
        # where the sector is narrower than twice that plus margin, the far edge's level
        # leaks in; those points are left out once the angle is known roughly
        wedge = math.acos(float(np.clip(abs(u1 @ u2), -1.0, 1.0)))
        if wedge > 1e-3:
            r_in = max(5.0, 0.08 * R, min(16.0 / wedge, 0.6 * R))
        u1 = u1 if (m1 - c) @ u1 > 0 else -u1
        u2 = u2 if (m2 - c) @ u2 > 0 else -u2
        M = np.array([u1, -u2]).T
        if u1 @ u2 > -math.cos(math.radians(15.0)):     # not the two halves of one line
            t1 = np.linalg.solve(M, m2 - m1)[0]
            c = m1 + t1 * u1
        else:
            # (nearly) one straight edge, a half disc: the intersection is ill-conditioned;
            # the apex is the arc's centre moved onto the line through both halves
            mb, ub, _ = _edge_line(np.vstack(groups))
            c = mb + ((c - mb) @ ub) * ub
    dirs, errs = [], []
    for m, u, e in lines:
        if (m - c) @ u < 0:
            u = -u                        # point away from the apex, towards the edge's points
        dirs.append(u)
        errs.append(e)
    rr = r[arc]
    perr = [0, 0, float(np.std(rr) / math.sqrt(max(len(rr) / 3.0, 1.0)))]
    alpha = float(np.arccos(np.clip(dirs[0] @ dirs[1], -1.0, 1.0)))
    a_err = float(math.hypot(*errs))
    alpha_area = 2.0 * area / R ** 2
    n_cont = math.log2(2 * math.pi / alpha)
    n_err = a_err / (alpha * math.log(2))
    n = max(1, int(round(n_cont)))
    fields = dict(n_folds=n, sector_angle_rad=alpha, sector_angle_err_rad=a_err,
                  sector_angle_area_rad=alpha_area, n_continuous=n_cont, n_continuous_err=n_err,
                  apex_xy=(float(c[0]), float(c[1])), radius_px=R,
                  radius_err_px=float(perr[2]), **base)
    expect = math.pi / 2 ** (n - 1)
    if abs(alpha_area / alpha - 1) > area_tol:
        return StackFrameResult(
            "not_a_sector", f"the edges make {math.degrees(alpha):.2f} deg but the area gives "
            f"2 A / R^2 = {math.degrees(alpha_area):.2f} deg (more than {100 * area_tol:.0f}% "
            f"apart): the outline is not a circular sector", **fields)
    if abs(n_cont - n) > max(power_tol, 3 * n_err):
        return StackFrameResult(
            "not_power_of_two", f"the sector's angle {math.degrees(alpha):.2f} +- "
            f"{math.degrees(a_err):.2f} deg is not near pi / 2^(n-1) for any n (nearest: "
            f"{math.degrees(expect):.2f} deg for n = {n}; log2(2 pi / angle) = {n_cont:.3f}): "
            f"not folded in halves, or its edges misread", **fields)
    return StackFrameResult("ok", f"{n} fold(s): {math.degrees(alpha):.2f} +- "
                            f"{math.degrees(a_err):.2f} deg against {math.degrees(expect):.2f}",
                            **fields)
