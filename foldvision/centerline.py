"""Frame + substrate -> the loop's ordered, sub-pixel centreline (pixels in, pixels out).

Order and position are found separately, because they need different things:

* order (which pixel follows which, where the ends are) comes from a coarse mask of the
  sheet above the lower layer, thinned to a skeleton; the skeleton's longest foot-to-foot
  path is the loop, so loose fibres and dust, which only ever make side branches or
  separate specks, never enter it;
* position comes from the intensity profile across the sheet: each point moves to the
  centroid of the background-subtracted profile along its normal. That centroid is exact
  for any symmetric profile, from a sub-pixel ridge to a 40 px band, which is why no
  binary skeleton or edge pair is used for it. Arc length then comes from a smoothing
  spline through the refined points, never from counting pixels.

Near the lower layer the sheet's profile merges with the layer's, so points there are left
to the contact models of :mod:`foldvision.measure`.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.interpolate import make_smoothing_spline
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .kernels import Table
from .smoothing import smooth_curve


@dataclass(frozen=True)
class LoopTrace:
    """The loop above the lower layer: refined centreline points in frame order."""

    xy: np.ndarray          # (n, 2) x, y sub-pixel, ordered from one foot to the other
    residual: np.ndarray    # the sheet signal image used (polarity-corrected, background removed)
    cut_height: float       # points below this height above the table line were not refined
    noise: float            # noise of the signal image (robust sigma)


def sheet_signal(gray: np.ndarray, table: Table) -> tuple[np.ndarray, float]:
    """Polarity-corrected sheet signal: the image minus its local background (a grey
    closing or opening wider than the sheet removes the sheet and keeps the light)."""
    k = int(2 * np.ceil(table.thickness_px + 4 * table.blur_px) + 5) | 1
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    if table.polarity < 0:
        bg = cv2.morphologyEx(gray, cv2.MORPH_CLOSE, kernel)
        sig = bg - gray
    else:
        bg = cv2.morphologyEx(gray, cv2.MORPH_OPEN, kernel)
        sig = gray - bg
    sub = sig[::5, ::5]
    noise = 1.4826 * float(np.median(np.abs(sub - np.median(sub)))) + 1e-6
    return sig, noise


# --- thinning (Zhang-Suen, vectorised with a neighbourhood code and lookup tables) ----------

_W = np.array([[128, 1, 2], [64, 0, 4], [32, 16, 8]], np.float32)   # P9 P2 P3 / P8 . P4 / P7 P6 P5


def _zs_tables() -> tuple[np.ndarray, np.ndarray]:
    t1 = np.zeros(256, bool)
    t2 = np.zeros(256, bool)
    for code in range(256):
        p = [(code >> i) & 1 for i in range(8)]        # P2..P9 in order
        b = sum(p)
        a = sum(p[i] == 0 and p[(i + 1) % 8] == 1 for i in range(8))
        p2, p3, p4, p5, p6, p7, p8, p9 = p
        if 2 <= b <= 6 and a == 1:
            t1[code] = p2 * p4 * p6 == 0 and p4 * p6 * p8 == 0
            t2[code] = p2 * p4 * p8 == 0 and p2 * p6 * p8 == 0
    return t1, t2


_T1, _T2 = _zs_tables()


def thin(mask: np.ndarray, max_iter: int = 200) -> np.ndarray:
    """Zhang-Suen skeleton of a boolean mask."""
    img = mask.astype(np.uint8).copy()
    for _ in range(max_iter):
        changed = False
        for table in (_T1, _T2):
            code = cv2.filter2D(img, cv2.CV_32F, _W, borderType=cv2.BORDER_CONSTANT).astype(np.int32)
            kill = (img == 1) & table[code]
            if kill.any():
                img[kill] = 0
                changed = True
        if not changed:
            break
    return img.astype(bool)


# --- the loop ----------------------------------------------------------------------------------

def _skeleton_path(skel: np.ndarray, feet_score: np.ndarray) -> np.ndarray | None:
    """Longest geodesic path between skeleton end points, preferring ends near the layer.

    ``feet_score`` is a per-pixel value (height above the table); candidate ends are the
    skeleton's end points in the lowest band of heights.
    """
    ys, xs = np.nonzero(skel)
    n = ys.size
    if n < 10:
        return None
    index = -np.ones(skel.shape, np.int64)
    index[ys, xs] = np.arange(n)
    rows, cols, w = [], [], []
    h, wd = skel.shape
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        y2, x2 = ys + dy, xs + dx
        ok = (y2 >= 0) & (y2 < h) & (x2 >= 0) & (x2 < wd)
        j = np.full(n, -1)
        j[ok] = index[y2[ok], x2[ok]]
        good = j >= 0
        rows.append(np.arange(n)[good])
        cols.append(j[good])
        w.append(np.full(good.sum(), np.hypot(dy, dx)))
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    graph = coo_matrix((np.concatenate([ww, ww]), (np.concatenate([r, c]), np.concatenate([c, r]))),
                       shape=(n, n)).tocsr()
    degree = np.diff(graph.indptr)
    ends = np.flatnonzero(degree == 1)
    if ends.size < 2:
        ends = np.arange(n)
    heights = feet_score[ys[ends], xs[ends]]
    low = ends[heights <= np.min(heights) + max(3.0, 0.15 * (np.max(heights) - np.min(heights)))]
    cand = low if low.size >= 2 else ends
    dist, pred = dijkstra(graph, indices=cand, return_predecessors=True)
    sub = dist[:, cand]
    sub[~np.isfinite(sub)] = -1
    i, j = np.unravel_index(int(np.argmax(sub)), sub.shape)
    if sub[i, j] <= 0:
        return None
    path = [cand[j]]
    while path[-1] != cand[i]:
        path.append(pred[i, path[-1]])
        if path[-1] < 0:
            return None
    path = np.array(path[::-1])
    return np.stack([xs[path], ys[path]], 1).astype(float)


def _resample(xy: np.ndarray, step: float) -> np.ndarray:
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    s = np.arange(0.0, d[-1] + 1e-9, step)
    return np.stack([np.interp(s, d, xy[:, 0]), np.interp(s, d, xy[:, 1])], 1)


def _normals(xy: np.ndarray, window: int) -> np.ndarray:
    k = max(3, window | 1)
    pad = np.pad(xy, ((k // 2, k // 2), (0, 0)), mode="edge")
    kern = np.ones(k) / k
    smooth = np.stack([np.convolve(pad[:, 0], kern, "valid"), np.convolve(pad[:, 1], kern, "valid")], 1)
    t = np.gradient(smooth, axis=0)
    t /= np.maximum(np.hypot(t[:, 0], t[:, 1])[:, None], 1e-12)
    return np.stack([-t[:, 1], t[:, 0]], 1)


def _trim_ends(xy: np.ndarray, table: Table, cut: float, trim: float) -> np.ndarray:
    """Drop what the skeleton gets wrong at the feet: the stretch that runs along the cut
    line (a fibre or the layer's own edge), then ``trim`` px more (a band's square end
    thins into a fork towards its corners). The contact models take over from there."""
    hgt = table.height(xy)
    near = hgt < cut + 2.0
    lo = 0
    while lo < len(xy) and near[lo]:
        lo += 1
    hi = len(xy)
    while hi > lo and near[hi - 1]:
        hi -= 1
    k = int(np.ceil(trim))
    return xy[lo + k: hi - k] if hi - lo > 2 * k + 10 else xy[lo:hi]


def _cut_end_kinks(xy: np.ndarray, chord: float, reach: float, max_turn_deg: float = 30.0):
    """Cut a fibre off either end of the path: the sheet's end is nearly straight (zero
    curvature at a contact), so a sharp turn between two chords near an end is where a
    fibre or a speck joins, and what lies beyond it is dropped."""
    if len(xy) < 4 * chord:
        return xy
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])

    def turn_at(i, direction):
        j = np.searchsorted(d, d[i] + direction * chord)
        k = np.searchsorted(d, d[i] - direction * chord)
        if not (0 <= j < len(xy) and 0 <= k < len(xy)):
            return 0.0
        a, b = xy[i] - xy[k], xy[j] - xy[i]
        c = np.dot(a, b) / max(np.hypot(*a) * np.hypot(*b), 1e-12)
        return np.degrees(np.arccos(np.clip(c, -1, 1)))

    lo, hi = 0, len(xy)
    for i in range(len(xy)):
        if d[i] > reach:
            break
        if turn_at(i, +1) > max_turn_deg:
            lo = i
    for i in range(len(xy) - 1, -1, -1):
        if d[-1] - d[i] > reach:
            break
        if turn_at(i, +1) > max_turn_deg:
            hi = i + 1
    return xy[lo:hi]


def refine_along_normals(sig: np.ndarray, xy: np.ndarray, *, half_width: float,
                         iterations: int = 3, window: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """Move points to the centroid of the (clipped) signal along their normals.

    Returns the refined points and the signal mass under each profile (a point with no
    sheet under it has mass ~ 0 and is dropped by the caller).
    """
    offs = np.arange(-half_width, half_width + 1e-9, 0.5, dtype=np.float32)
    mass = np.zeros(len(xy))
    for _ in range(iterations):
        nrm = _normals(xy, window)
        px = (xy[:, 0:1] + nrm[:, 0:1] * offs[None, :]).astype(np.float32)
        py = (xy[:, 1:2] + nrm[:, 1:2] * offs[None, :]).astype(np.float32)
        prof = cv2.remap(sig, px, py, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        prof = np.clip(prof - 0.1 * prof.max(axis=1, keepdims=True), 0, None)
        mass = prof.sum(axis=1)
        shift = (prof @ offs) / np.maximum(mass, 1e-12)
        xy = xy + nrm * np.clip(shift, -half_width, half_width)[:, None]
    return xy, mass


def trace_loop(gray: np.ndarray, table: Table) -> tuple[LoopTrace | None, str]:
    """The loop's centreline above the lower layer, ordered, sub-pixel; or (None, reason)."""
    sig, noise = sheet_signal(gray, table)
    h, w = gray.shape
    yy, xx = np.mgrid[0:h, 0:w]
    height = table.height(np.stack([xx, yy], -1).astype(np.float32))
    t, sg = table.thickness_px, table.blur_px
    cut = t + 2.5 * sg + 1.0          # above this the loop is clear of the lower layer
    above = height > cut
    peak = np.quantile(sig[above][sig[above] > 6 * noise], 0.9) if np.any(sig[above] > 6 * noise) else 0
    if peak <= 0:
        return None, "no_sheet: nothing above the lower layer stands out of the noise"
    hi = (sig > max(0.5 * peak, 6 * noise)) & above
    lo = (sig > max(0.25 * peak, 3 * noise)) & above
    n, lab, stats, _ = cv2.connectedComponentsWithStats(lo.astype(np.uint8), connectivity=8)
    if n <= 1:
        return None, "no_sheet: no component above the lower layer"
    strong = np.bincount(lab[hi], minlength=n)
    strong[0] = 0
    # the loop: the component with most strong pixels that reaches down to the layer
    lowest = np.full(n, np.inf)
    np.minimum.at(lowest, lab[above & lo], height[above & lo])
    reach = lowest <= cut + 3 * sg + 3
    score = np.where(reach, strong, 0)
    k = int(np.argmax(score))
    if score[k] < 20:
        return None, "no_sheet: no sheet-like component reaches the lower layer"
    x0, y0, bw, bh = stats[k, :4]
    pad = 2
    sl = (slice(max(0, y0 - pad), y0 + bh + pad), slice(max(0, x0 - pad), x0 + bw + pad))
    comp = lab[sl] == k
    skel = thin(comp)
    path = _skeleton_path(skel, height[sl])
    if path is None or len(path) < 10:
        return None, "no_sheet: the loop's skeleton has no path between two feet"
    path[:, 0] += sl[1].start
    path[:, 1] += sl[0].start
    coarse = _trim_ends(_resample(path, 1.0), table, cut, trim=0.6 * t + 2 * sg + 2)
    if len(coarse) < 10:
        return None, "no_sheet: the loop's path is too short once its ends are trimmed"
    half = 0.5 * t + 3.0 * sg + 2.0
    xy, mass = refine_along_normals(sig, coarse, half_width=half, window=int(max(7, 2 * t)))
    # a point over noise carries less signal than the sheet: keep points with a sheet's
    # mass under their profile, then the longest contiguous run of them
    keep = (mass > 0.45 * np.median(mass)) & (table.height(xy) > cut)
    idx = np.flatnonzero(keep)
    if idx.size:
        breaks = np.flatnonzero(np.diff(idx) > 4)
        starts = np.concatenate([[0], breaks + 1])
        ends = np.concatenate([breaks, [idx.size - 1]])
        j = int(np.argmax(idx[ends] - idx[starts]))
        keep[:] = False
        keep[idx[starts[j]]: idx[ends[j]] + 1] = True
        keep &= mass > 0.45 * np.median(mass)
    xy = _cut_end_kinks(xy[keep], chord=max(5.0, 2.0 * t), reach=40.0 + 2 * t)
    if len(xy) < 10:
        return None, "no_sheet: too few refined centreline points"
    return LoopTrace(xy=xy, residual=sig, cut_height=cut, noise=noise), "ok"


def smooth_centreline(xy: np.ndarray, *, lam: float | None = None, step: float = 1.0,
                      smoother: str = "whittaker"):
    """Smooth x(s), y(s) through ordered points; resampled every ``step`` px and at the end.

    Returns (xy, s, theta, kappa) with theta the tangent angle in image axes (x right,
    y down) and kappa its derivative; arc length from the smooth curve, not the point count.
    ``smoother``: "whittaker" (banded penalised least squares, O(n), the default) or
    "spline" (scipy's cubic smoothing spline with the same ``lam``; the same curve to a few
    hundredths of a pixel, 10-20 times slower, kept for the benchmark's comparison).
    """
    # a fixed smoothing (bandwidth ~ lam^(1/4) px) instead of generalised cross-validation,
    # which costs seconds per frame and is no better for a smooth sheet
    lam = 6.0**4 if lam is None else lam
    if smoother == "whittaker":
        return smooth_curve(xy, lam=lam, step=step)
    if smoother != "spline":
        raise ValueError(f"smooth_centreline: smoother must be 'whittaker' or 'spline', got {smoother!r}")
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    keep = np.concatenate([[True], np.diff(d) > 1e-6])
    xy, d = xy[keep], d[keep]
    sx = make_smoothing_spline(d, xy[:, 0], lam=lam)
    sy = make_smoothing_spline(d, xy[:, 1], lam=lam)
    fine = np.linspace(0, d[-1], max(20, int(4 * d[-1])))
    pts = np.stack([sx(fine), sy(fine)], 1)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s_f = np.concatenate([[0.0], np.cumsum(seg)])
    s_out = np.arange(0, s_f[-1], step)
    if s_f[-1] - s_out[-1] > 1e-6 * step:
        s_out = np.append(s_out, s_f[-1])
    u = np.interp(s_out, s_f, fine)
    out = np.stack([sx(u), sy(u)], 1)
    dx, dy = sx(u, 1), sy(u, 1)
    ddx, ddy = sx(u, 2), sy(u, 2)
    speed = np.hypot(dx, dy)
    theta = np.unwrap(np.arctan2(dy, dx))
    kappa = (dx * ddy - dy * ddx) / np.maximum(speed, 1e-12) ** 3
    return out, s_out, theta, kappa
