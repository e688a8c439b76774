"""The sub-pixel centreline, from the medial path to a spline clamp -> free end.

Two passes (from the path, then from the first pass's spline): a profile along the normal
every pixel of arc, sampled every 0.5 px (bilinear) from the full-resolution residual; the
point is the centroid of the profile's part above half its peak, over the run around the
peak (a symmetric profile gives its centre whatever the threshold; what lies below half the
peak - a fibre's foot, the strip's face in perspective, the background - has no weight).
Dropped: profiles much wider or narrower than their neighbours' running median (a fibre
joining the edge), profiles leaving the image, and profiles that are not a ridge in the raw
image (darker, for a bright strip, by most of its contrast on both sides; the rim of a large
blob or a shading edge is not), and a component with few ridge profiles is not a strip.
Least-squares cubic splines x(s), y(s) in arc length (knots every L/40, 8 to 40 px) with
rejection of points beyond 4 sigma of the measured scatter across the line. A sharp turn
(> 15 deg within about two widths) in the outer half is the path running into a fibre at the
end (a cantilever's |curvature| falls monotonically to zero at its free end): the line is
cut before it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .result import FrameFailure
from .sampling import (H_STEP, arc, gauss_smooth, grid_sample, offsets, resample, sample,
                       unit_tangents)
from .segment import Detection

MARGIN = 2.0           # px beyond the half-maximum run counted in a profile's mass
#: turn (deg) over a window of about twice the width that marks a fibre at the end
KINK_DEG = 15.0


def profiles(img, grid, cell, polarity, pts, normals, half: float, peak_half: float,
             clip_half=None, fixed_half: float = 0.0):
    """Sub-pixel offsets along the normals: centroid of the residual above half its peak
    (sought within ``peak_half`` of the station) over the run around the peak, never beyond
    ``clip_half`` (scalar or per station) from the station. Also the FWHM, the mass (the run
    plus a margin), the mass over a fixed +-``fixed_half`` window, and an ok flag."""
    u = offsets(half)
    X = pts[:, :1] + u[None, :] * normals[:, :1]
    Y = pts[:, 1:] + u[None, :] * normals[:, 1:]
    raw = polarity * sample(img, X, Y).astype(float)
    P = raw - polarity * grid_sample(grid, X, Y, cell)
    m = len(u)
    rr = np.arange(len(P))
    j = np.arange(m)[None, :]
    near = np.abs(u)[None, :] <= peak_half
    pk = np.argmax(np.where(near, P, -np.inf), axis=1)
    peak = P[rr, pk]
    halfv = 0.5 * peak
    below = P < halfv[:, None]
    left = np.where(below & (j < pk[:, None]), j, -1).max(axis=1)
    right = np.where(below & (j > pk[:, None]), j, m).min(axis=1)
    # sub-sample half-maximum crossings -> FWHM
    li = np.clip(left, 0, m - 2)
    ri = np.clip(right, 1, m - 1)
    fl = li + (halfv - P[rr, li]) / np.maximum(P[rr, li + 1] - P[rr, li], 1e-12)
    fr = ri - (halfv - P[rr, ri]) / np.maximum(P[rr, ri - 1] - P[rr, ri], 1e-12)
    fwhm = (fr - fl) * H_STEP
    run = (j > left[:, None]) & (j < right[:, None])
    if clip_half is not None:
        run &= np.abs(u)[None, :] <= np.broadcast_to(np.asarray(clip_half, float),
                                                     (len(P),))[:, None]
    # centroid of the part of the profile above half its peak: what lies below half the
    # peak (a fibre's foot, the strip's face in perspective, the background) has no weight;
    # a symmetric profile gives its centre whatever the threshold
    wts = np.where(run, np.maximum(P - halfv[:, None], 0.0), 0.0)
    wsum = wts.sum(axis=1)
    off = (wts * u[None, :]).sum(axis=1) / np.maximum(wsum, 1e-300)
    # integrated profile over the run and a margin (for trimming the end)
    mg = int(round(MARGIN / H_STEP))
    win = (j >= np.maximum(left + 1 - mg, 0)[:, None]) & \
          (j <= np.minimum(right - 1 + mg, m - 1)[:, None])
    mass = np.where(win, P, 0.0).sum(axis=1) * H_STEP
    # profiles that leave the image are not measured (a tilted strip at the clamp edge)
    H, W = img.shape
    Xr, Yr = np.where(run, X, 0.0), np.where(run, Y, 0.0)
    inside = (np.where(run, X, np.inf).min(axis=1) >= 0) & (Xr.max(axis=1) <= W - 1) & \
             (np.where(run, Y, np.inf).min(axis=1) >= 0) & (Yr.max(axis=1) <= H - 1)
    # a line is a ridge: the raw image 2 px past each half-maximum crossing is darker (for a
    # bright line) than at the peak by most of the line's contrast, on both sides; the rim of
    # a blob or a shading edge, which only the background estimate makes look like a line,
    # has the background's own level on one side
    flank = np.maximum(raw[rr, np.maximum(left - mg, 0)], raw[rr, np.minimum(right + mg, m - 1)])
    ridge = raw[rr, pk] - flank > 0.5 * peak
    ok = (peak > 0) & (left >= 0) & (right < m) & (wsum > 0) & inside & ridge
    # integrated over a fixed window +-fixed_half (the free end's measure, for its plateau)
    mfix = np.where(np.abs(u)[None, :] <= fixed_half, P, 0.0).sum(axis=1) * H_STEP
    return off, fwhm, mass, mfix, ok


def noise_across(pts, normals) -> float:
    """Scatter of the points across the line from second differences 3 stations apart."""
    if len(pts) < 10:
        return 0.3
    d = pts[6:] - 2 * pts[3:-3] + pts[:-6]
    dn = d[:, 0] * normals[3:-3, 0] + d[:, 1] * normals[3:-3, 1]
    mad = np.median(np.abs(dn - np.median(dn))) * 1.4826
    return float(max(mad / math.sqrt(6.0), 0.02))


def _local_median(v: np.ndarray, ok: np.ndarray, size: int) -> np.ndarray:
    """Running median of v over the ``ok`` entries (window ``size``), back on all entries."""
    from scipy.ndimage import median_filter

    idx = np.nonzero(ok)[0]
    if len(idx) == 0:
        return np.full(len(v), np.nan)
    med = median_filter(v[idx], size=min(size, len(idx)) | 1, mode="nearest")
    return np.interp(np.arange(len(v)), idx, med)


def refine(img, grid, cell, polarity, stations, tangents, half, peak_half, clip_half=None,
           fixed_half: float = 0.0):
    """One pass across the line: points, normals, FWHM, mass and an ok flag that also drops
    profiles much wider or narrower than their neighbours (a fibre joining the edge, a gap)."""
    normals = np.column_stack([-tangents[:, 1], tangents[:, 0]])
    off, fwhm, mass, mfix, ok = profiles(img, grid, cell, polarity, stations, normals, half,
                                         peak_half, clip_half, fixed_half)
    w_loc = _local_median(fwhm, ok, 41)
    dev = fwhm - w_loc
    spread = 1.4826 * float(np.median(np.abs(dev[ok]))) if ok.any() else 0.0
    ok &= np.abs(dev) <= max(0.5, 4.0 * spread)
    pts = stations + off[:, None] * normals
    return pts, normals, fwhm, w_loc, mass, mfix, ok


def knot_step(length: float, width: float) -> float:
    return float(np.clip(length / 40.0, max(8.0, 1.5 * width), 40.0))


class Spline:
    """x(s), y(s) least-squares cubic splines in the stations' arc length ``s`` (knots every
    ``knot_step`` px), refitted without the points that lie more than 4 sigma (or 0.3 px)
    across the line from it."""

    def __init__(self, s: np.ndarray, pts: np.ndarray, normals: np.ndarray, sigma: float,
                 keep: np.ndarray, knot_step: float):
        from scipy.interpolate import LSQUnivariateSpline

        self.s = s
        self.ok = keep.copy()
        for _ in range(5):
            si = s[self.ok]
            span = si[-1] - si[0]
            nk = max(int(span / knot_step), 0)
            knots = np.linspace(si[0], si[-1], nk + 2)[1:-1]
            # every knot interval needs data (Schoenberg-Whitney): drop knots in gaps
            if nk:
                cnt = np.histogram(si, bins=np.concatenate([[si[0]], knots, [si[-1]]]))[0]
                knots = knots[(cnt[:-1] >= 2) & (cnt[1:] >= 2)]
            self.fx = LSQUnivariateSpline(si, pts[self.ok, 0], knots, k=3)
            self.fy = LSQUnivariateSpline(si, pts[self.ok, 1], knots, k=3)
            fit = self(s)
            res = (pts[:, 0] - fit[:, 0]) * normals[:, 0] + (pts[:, 1] - fit[:, 1]) * normals[:, 1]
            new = keep & (np.abs(res) <= max(4.0 * sigma, 0.3))
            if np.array_equal(new, self.ok) or new.sum() < 8:
                break
            self.ok = new
        self.res = res

    def __call__(self, s, nu: int = 0) -> np.ndarray:
        s = np.asarray(s, float)
        return np.column_stack([self.fx(s, nu), self.fy(s, nu)])


def first_kink(sp, s0: float, s1: float, win: float):
    """Arc length of the first sharp turn in the outer half of the centreline, or None."""
    if s1 - s0 < 4 * win:
        return None
    s = np.arange(0.5 * (s0 + s1), s1 + 1e-9, 1.0)
    d = sp(s, 1)
    th = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    k = int(round(win))
    if len(th) <= k:
        return None
    turn = np.degrees(np.abs(th[k:] - th[:-k]))
    hit = np.nonzero(turn > KINK_DEG)[0]
    return float(s[hit[0]]) if len(hit) else None


@dataclass
class Line:
    """The second pass's stations and spline. The end stages refit ``sp`` and narrow
    ``good``, ``i_first`` and ``i_last`` (the first and last station in use) in place."""

    s: np.ndarray              # stations' arc length (``sp.s``)
    pts: np.ndarray            # sub-pixel points, one per station
    normals: np.ndarray
    fwhm: np.ndarray
    mfix: np.ndarray           # residual over the free end's fixed window, per station
    ok: np.ndarray             # the pass's own ok flags (before the spline's rejection)
    sigma: float               # the points' scatter across the line
    width: float               # median FWHM of the band
    half_end: float            # half-window of the free end's measure (the band's core)
    sp: Spline
    good: np.ndarray
    i_first: int
    i_last: int

    def refit(self, keep: np.ndarray) -> None:
        self.sp = Spline(self.s, self.pts, self.normals, self.sigma, keep,
                         knot_step(self.s[-1], self.width))
        self.good = self.sp.ok


def trace_centerline(img: np.ndarray, det: Detection) -> Line:
    """Both passes, the trim of the end and the cut before a fibre; raises
    :class:`FrameFailure` ("no_strip") when the component is not a line that can be traced."""
    k, grid, cell, polarity = det.k, det.grid, det.cell, det.polarity
    # --- pass 1 from the path
    path = (det.path_c + 0.5) * k - 0.5
    w_est = max(2.0 * float(np.median(det.dt_path)) * k, 1.0)
    path = gauss_smooth(path, max(2.0, 0.5 * w_est / k + 1.0))
    stations = resample(path, 1.0)
    if len(stations) < 8:
        raise FrameFailure("no_strip", "the strip is shorter than 8 px", polarity=polarity)
    tang = unit_tangents(stations, 3.0)
    s_st = arc(stations)
    peak_half = 0.5 * w_est + 1.5 * k + 1.0
    half = peak_half + 0.5 * w_est + MARGIN + 1.0
    pts, normals, fwhm, w_loc, mass, _, ok = refine(img, grid, cell, polarity, stations, tang,
                                                    half, peak_half)
    if ok.sum() < max(8, 0.3 * len(ok)):
        raise FrameFailure("no_strip", f"the component at the clamp side is not a thin line "
                           f"(only {ok.sum()} of {len(ok)} profiles across it are ridges): an "
                           f"edge, a blob or a shadow, not a strip", polarity=polarity)
    sig = noise_across(pts[ok], normals[ok])
    w_med = float(np.median(fwhm[ok]))
    sp = Spline(s_st, pts, normals, max(sig, 0.1), ok, knot_step(s_st[-1], w_med))

    # --- pass 2 from the spline, every px of arc, windows held to the band's local width
    s0, s1 = s_st[sp.ok][0], s_st[sp.ok][-1]
    dense = sp(np.linspace(s0, s1, max(int(s1 - s0) * 2, 16)))
    st2 = resample(dense, 1.0)
    s_2 = arc(st2)
    d2 = unit_tangents(st2, 2.0)
    w2 = np.interp(s_2 + s0, s_st, w_loc)
    peak_half2 = 0.5 * w2.max() + 1.5
    half2 = peak_half2 + 0.5 * w2.max() + MARGIN + 1.0
    half_e = max(0.5 * w_med - 0.5, 1.0)       # the free end's window: the band's core
    pts2, normals2, fwhm2, w_loc2, mass2, mfix2, ok2 = refine(
        img, grid, cell, polarity, st2, d2, max(half2, half_e + 0.5), peak_half2,
        0.5 * w2 + MARGIN + 1.0, half_e)
    if ok2.sum() < 8:
        raise FrameFailure("no_strip", "no line profile across the strip could be measured",
                           polarity=polarity)
    sig2 = noise_across(pts2[ok2], normals2[ok2])
    w_med = float(np.median(fwhm2[ok2]))
    sp2 = Spline(s_2, pts2, normals2, sig2, ok2, knot_step(s_2[-1], w_med))
    good = sp2.ok
    plateau = float(np.median(mass2[good]))
    # trim the end: trailing stations that are outliers or carry less than half the mass
    strong = good & (mass2 > 0.5 * plateau)
    idx = np.nonzero(strong)[0]
    if len(idx) < 8:
        raise FrameFailure("no_strip", "too few consistent line profiles across the strip",
                           polarity=polarity)
    i_first, i_last = int(idx[0]), int(idx[-1])
    line = Line(s=s_2, pts=pts2, normals=normals2, fwhm=fwhm2, mfix=mfix2, ok=ok2, sigma=sig2,
                width=w_med, half_end=half_e, sp=sp2, good=good, i_first=i_first,
                i_last=i_last)
    # a strip's |curvature| falls monotonically to zero at its free end: a sharp turn in the
    # outer half is the path running into a fibre at the end; cut before it
    kink = first_kink(sp2, s_2[i_first], s_2[i_last], max(2.0 * w_med, 10.0))
    if kink is not None:
        cut = kink - (0.5 * w_med + 2.0)
        keep = strong & (s_2 <= cut)
        if keep.sum() >= 8:
            line.refit(keep)
            line.i_last = int(np.nonzero(line.good)[0][-1])
    return line
