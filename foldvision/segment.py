"""Frame -> the substrate line (the lower layer's centreline), its tilt, the sheet's polarity,
thickness and edge blur. No files here; images in, arrays out.

Why a profile model and not a threshold: the lower layer lies on the table's edge, so its
intensity profile is a band sitting on a step (background above, table below). The centroid
or a threshold of that profile is pulled towards the table by the step; this is what leaves
a textbook pipeline's baseline 0.2 to 1 px off. Here each sampled column's profile is fitted
with the exact picture, a blurred band on a blurred step:

    I(r) = B + (S - B) Phi((r - r_t) / sigma) + (T - S) Phi((r - r_b) / sigma),

(B background, S sheet, T table; r_t, r_b the band's top and bottom edges, the bottom one
being the table's surface), batched Levenberg-Marquardt over all columns at once. The lower
layer's centre in a column is (r_t + r_b) / 2; a robust straight-line fit through the centres
of the columns where a band is present gives the substrate line and its tilt.

Status (work in progress, not yet used by the pipeline): on 1280 x 1024 synthetic folds,
rendering folds with `foldvision.synth` and comparing with their truth gives the baseline within 0.02-0.2 px for
0.8-9 px sheets in most cases, but 0.5-1.5 px off for some thin dark sheets and tilts (the
loop's feet contaminate the column fits) and 5 px off for a 40 px bright band (the
one-band model then fits the band's lower half); 90-150 ms per frame. Next: reject columns
near the loop's feet explicitly (they are known once the loop is found), seed r_t/r_b
from the two edge lines of the coarse vote, and fit B/S/T linearly inside LM.
"""
from __future__ import annotations

import logging

import cv2
import numpy as np
from scipy.special import erf

from .kernels import Table

log = logging.getLogger(__name__)

SQRT2 = np.sqrt(2.0)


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


def _model(p: np.ndarray, r: np.ndarray):
    """Band-on-step profile and its Jacobian; p is (n_cols, 6): B, S, T, r_t, r_b, sigma."""
    B, S, T, rt, rb, sg = (p[:, i : i + 1] for i in range(6))
    zt, zb = (r - rt) / sg, (r - rb) / sg
    Pt, Pb = 0.5 * (1 + erf(zt / SQRT2)), 0.5 * (1 + erf(zb / SQRT2))
    gt, gb = np.exp(-0.5 * zt * zt) / (np.sqrt(2 * np.pi) * sg), np.exp(-0.5 * zb * zb) / (np.sqrt(2 * np.pi) * sg)
    I = B + (S - B) * Pt + (T - S) * Pb
    J = np.stack([1 - Pt, Pt - Pb, Pb, -(S - B) * gt, -(T - S) * gb,
                  -(S - B) * gt * zt - (T - S) * gb * zb], axis=-1)
    return I, J


def _fit_columns(Y: np.ndarray, r: np.ndarray, p0: np.ndarray, iters: int = 20):
    """Batched Levenberg-Marquardt of the band-on-step model, one column per row of Y."""
    p = p0.copy()
    lam = np.full(p.shape[0], 1e-2)
    I, J = _model(p, r)
    cost = np.sum((Y - I) ** 2, axis=1)
    eye = np.eye(6)
    for _ in range(iters):
        res = Y - I
        A = np.einsum("cri,crj->cij", J, J)
        g = np.einsum("cri,cr->ci", J, res)
        diag = np.einsum("cii->ci", A)
        step = np.linalg.solve(A + lam[:, None, None] * (diag[:, :, None] * eye + 1e-12 * eye),
                               g[..., None])[..., 0]
        trial = p + step
        trial[:, 5] = np.clip(trial[:, 5], 0.3, 20.0)
        lo = np.minimum(trial[:, 3], trial[:, 4])
        hi = np.maximum(trial[:, 3], trial[:, 4])
        trial[:, 3], trial[:, 4] = lo, hi
        It, Jt = _model(trial, r)
        ct = np.sum((Y - It) ** 2, axis=1)
        better = ct < cost
        p[better], I[better], J[better], cost[better] = trial[better], It[better], Jt[better], ct[better]
        lam = np.where(better, lam * 0.3, lam * 10.0)
    return p, cost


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


def sheet_polarity_and_width(gray: np.ndarray, above_row) -> tuple[int, float]:
    """Polarity (+1 brighter, -1 darker than the background) and a rough thickness (px) of
    the sheet, from the part of the frame above the table where the sheet is an isolated
    band: the sign of the large residuals after removing a heavily blurred background, and
    twice the median distance-transform value along the mask's ridge."""
    h, w = gray.shape
    rows = np.arange(h)[:, None]
    region = rows < np.asarray(above_row)[None, :]
    # background by normalised convolution with the table masked out (a plain blur would
    # drag the table's level into the background just above it), at quarter resolution
    m = region.astype(np.float32)
    size = (max(1, w // 4), max(1, h // 4))
    gs = cv2.resize(gray * m, size, interpolation=cv2.INTER_AREA)
    ms = cv2.resize(m, size, interpolation=cv2.INTER_AREA)
    bg = cv2.GaussianBlur(gs, (0, 0), 6.0) / np.maximum(cv2.GaussianBlur(ms, (0, 0), 6.0), 1e-3)
    bg = cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR)
    r = (gray - bg)[region]
    if r.size < 100:
        return -1, 2.0
    sub = r[::7]
    mad = 1.4826 * np.median(np.abs(sub - np.median(sub))) + 1e-6
    strong = np.abs(r) > 5 * mad
    polarity = 1 if np.sum(r[strong]) > 0 else -1
    res = np.zeros_like(gray)
    res[region] = polarity * r
    peak = np.quantile(res[region][res[region] > 5 * mad], 0.9) if np.any(res[region] > 5 * mad) else 5 * mad
    mask = (res > 0.5 * peak).astype(np.uint8)
    if mask.sum() < 20:
        return polarity, 2.0
    dt = cv2.distanceTransform(mask, cv2.DIST_L2, 5)
    ridge = (dt >= cv2.dilate(dt, np.ones((3, 3), np.uint8))) & (dt > 0)
    return polarity, float(max(1.0, 2.0 * np.median(dt[ridge])))


def find_table(gray: np.ndarray, *, max_tilt_deg: float = 8.0, column_step: int = 10,
               half_window: int = 40) -> tuple[Table | None, str]:
    """The lower layer's centreline as a line, with thickness, blur and polarity.

    Returns ``(Table, "ok")`` or ``(None, reason)``; never raises on a bad frame.
    """
    h, w = gray.shape
    ang, r_mid, score = _coarse_line(gray, max_tilt_deg)
    if not np.isfinite(ang):
        return None, "no_table: no long near-horizontal edge in the frame"
    slope = np.tan(np.radians(ang))
    cm = 0.5 * (w - 1)
    cols = np.arange(column_step // 2, w, column_step)
    line_rows = r_mid + slope * (np.arange(w) - cm)
    polarity, width = sheet_polarity_and_width(gray, line_rows - 3)
    # pass 1: a wide window finds the thickness; pass 2: a window fitted to it (less of the
    # loop's feet and of the table's texture inside)
    hw = int(max(half_window, 60))
    for pass_ in range(2):
        centre_rows = r_mid + slope * (cols - cm)
        offs = np.arange(-hw, hw + 1, dtype=np.float32)
        rr = centre_rows[:, None] + offs[None, :]
        ok_cols = (rr[:, 0] >= 0) & (rr[:, -1] <= h - 1)
        if ok_cols.sum() < 8:
            return None, "no_table: the table line runs out of the frame"
        c_ok, rr = cols[ok_cols], rr[ok_cols]
        Y = cv2.remap(gray, np.repeat(c_ok[:, None], rr.shape[1], 1).astype(np.float32),
                      rr.astype(np.float32), cv2.INTER_LINEAR)
        # initial guess: levels from the window's ends; the band is the excursion beyond
        # both levels (its sign, over all columns, is the polarity)
        n4 = max(3, rr.shape[1] // 5)
        B0 = np.median(Y[:, :n4], axis=1)
        T0 = np.median(Y[:, -n4:], axis=1)
        mid = Y[:, n4:-n4]
        k = (np.argmin(mid, 1) if polarity < 0 else np.argmax(mid, 1)) + n4
        S0 = Y[np.arange(Y.shape[0]), k]
        r0 = offs[k].astype(float)
        half = 0.5 * max(width, 1.0)
        p0 = np.stack([B0, S0, T0, r0 - half, r0 + half, np.full_like(B0, 0.8)], 1)
        p, cost = _fit_columns(Y.astype(float), offs.astype(float)[None, :], p0)
        B, S, T, rt, rb, sg = p.T
        noise = np.sqrt(cost / max(1, rr.shape[1] - 6))
        # a band is an excursion beyond both neighbours in the sheet's direction; a bare
        # table edge fits with S somewhere between B and T and is rejected here
        band = ((rb - rt) > 0.2) & (polarity * (S - B) > 4 * noise) & (polarity * (S - T) > 2 * noise)
        if band.sum() < 6:
            return None, "no_table: no column shows the lower layer lying on the table"
        # columns with something else in the window (the loop's feet, a fibre, dust) fit
        # worse than the clean ones: keep those within twice the median residual
        band &= noise < 2.0 * np.median(noise[band])
        centre = centre_rows[ok_cols] + 0.5 * (rt + rb)
        a, b, res, inl = _robust_line(c_ok[band].astype(float), centre[band])
        r_mid, slope = a + b * cm, b
        t_med = float(np.median((rb - rt)[band][inl]))
        width = t_med
        hw = int(np.ceil(t_med + 6 * np.median(sg[band][inl]) + 6))
    cos_a = 1.0 / np.hypot(1.0, slope)
    table = Table(row0=float(a), slope=float(b), thickness_px=t_med * cos_a,
                  blur_px=float(np.median(sg[band][inl])) * cos_a, polarity=polarity,
                  rms_px=float(np.sqrt(np.mean(res[inl] ** 2))))
    return table, "ok"
