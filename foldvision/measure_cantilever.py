"""One side-view frame of a Peirce cantilever -> centreline, overhang, Peirce and elastica l_eg.

A strip leaves a clamp at one side of the image (its tangent at ``clamp_angle_deg`` to the
horizontal, positive up) and overhangs under its own weight. :func:`measure_cantilever_frame`
finds it, traces a sub-pixel centreline from the clamp to the free end, and measures:

- the overhang L (arc length, clamp to free end) and the chord angle theta = atan(-y_end /
  x_end) (droop of the clamp-to-tip line);
- Peirce's bending length c = L (cos(theta/2) / (8 tan theta))^(1/3) and, given the areal
  weight W, the rigidity per width G = W c^3 (ASTM D1388, the reference tool's formula);
- the heavy elastica fitted to the whole centreline (:func:`~foldvision.theory.fit_cantilever`
  with the known clamp angle and the measured L): l_eg, its uncertainty, the RMS
  point-to-curve residual, and the rigidity per width W l_eg^3.

Which line is the centreline
----------------------------
A strip photographed from the side shows its *edge* (the cut side, the strip's thickness seen
edge-on: here the bright band) and, when the camera is a little off the strip's plane, part of
its broad *face* in perspective (a dimmer band beside the edge, widening where the strip is
farther from the camera's axis). The elastica is the shape of every material line across the
width; the edge nearest the camera is one such line, lying in one plane, the plane in which
the camera's mm-per-pixel calibration holds. The face is the same curve swept across the
width and foreshortened by perspective: its apparent width, its far boundary and its middle
all depend on the viewing geometry, not on the bending. So the centreline measured here is the
middle of the edge band (the middle of the thickness at the near edge), and the face is
excluded on purpose: its level is far below the edge's (here 30-45 against 255), so the
hysteresis thresholds leave it out of the mask, and the sub-pixel position across the line is
the centroid of the profile's part above half its peak, in which a face below half the
edge's level has no weight at all. The same holds for the reference tool, whose Otsu
threshold keeps only the bright edge.

Method (all in pixels; x = column, y = row, origin at the centre of pixel (0, 0))
--------------------------------------------------------------------------------------
1. Work image: grey float; a strip clamped on the right is handled by mirroring the image,
   so both sides run the identical computation (results are mirrored back exactly).
2. Detection on a block-averaged copy (one working pixel per ``k`` x ``k``, ``k`` from the
   image size): background = 3 x 3 median of 32 x 32 block medians (robust to the strip,
   follows shadows and illumination), residual = image - background, noise from its MAD.
   For each polarity (strip brighter, or darker, than the background): Otsu over the
   residuals above 4 sigma gives the high threshold, half of it the low one; hysteresis
   keeps the connected low-threshold regions that hold a high pixel. The strip is the
   elongated component (bbox diagonal^2 / area > 8) touching the clamp side (or passing the
   given clamp point) with the longest extent; the polarity whose strip is longer and
   stronger wins. Dust, blobs, the clamp's shadow and loose fibres are other components.
3. The path: Dijkstra through the component's pixels from the clamp, first by plain length
   to find the far end (the farthest pixel deep inside the band, so never a fibre's tip),
   then back from it with a medial cost (step / distance-to-edge^2), so the path keeps to the
   middle: fibres are side branches it has no reason to enter.
4. Sub-pixel centreline, in two passes (from the path, then from the first pass's spline):
   a profile along the normal every pixel of arc, sampled every 0.5 px (bilinear) from the
   full-resolution residual; the point is the centroid of the profile's part above half its
   peak, over the run around the peak (a symmetric profile gives its centre whatever the
   threshold; what lies below half the peak - a fibre's foot, the face, the background -
   has no weight). Dropped: profiles much wider or narrower than their neighbours' running
   median (a fibre joining the edge), profiles leaving the image, and profiles that are not
   a ridge in the raw image (darker, for a bright strip, by most of its contrast on both
   sides; the rim of a large blob or a shading edge is not), and a component with few ridge
   profiles is not a strip. Least-squares cubic splines x(s), y(s) in arc length (knots every
   L/40, 8 to 40 px) with rejection of points beyond 4 sigma of the measured scatter across
   the line. A sharp turn (> 15 deg within about two widths) in the outer half is the path
   running into a fibre at the end (a cantilever's |curvature| falls monotonically to zero at
   its free end): the line is cut before it.
5. Free end: along the end's straight last stretch (the line fitted to the band's middle
   over the last 30 px, refitted up to the end once found), the residual integrated across
   the band's core every 0.25 px, m(t); the end is where m crosses halfway between the
   strip's own level (the stations just before the end) and what follows (background, or a
   fibre carrying on past the end), by linear interpolation: for a square end blurred by
   any symmetric PSF, exactly the end. Its error adds the noise and the difference between
   the two halves of the window (a slanted or ragged end). Profiles within a half-width of
   the end are cut by it and are left out; the tip's position across the line comes from
   the last 15% of the strip fitted with c0 + c1 a + c4 a^4 in the distance a from the end
   (a free end carries no moment and no shear: curvature and its derivative vanish there).
6. Clamp: on the image edge (x = -0.5 for a left clamp), where the line from the points near
   it, fitted with the known clamp tangent (c2 a^2 + c3 a^3 across the clamp's direction,
   within a fraction of the clamp's boundary layer ~ l_eg (l_eg / L)^(1/2)), crosses the
   edge; or the given clamp point, the centreline then starting at its foot.
7. L = the spline's arc length (densely sampled) plus the two short straight pieces to the
   clamp and to the tip; Peirce with the reference formula; the elastica fitted with the
   known clamp angle and the measured L (:func:`_fit_uncertainty` gives its error bar).

Failures (no strip, strip not at the clamp side, free end outside the image, a frame that is
not an image) return a result with ``status`` saying why and NaNs; the kernel never raises on
a bad frame (argument errors, such as a negative ``mm_per_px``, do raise ``ValueError``).

Measured here (1 core; ``tests/test_measure_cantilever.py`` and random sweeps of 200 frames):
on synthetic strips 2-10 px thick, L / l_eg 1 to 5, clamp angles -10 to 30 deg, 1-3 % noise,
fibres, dust, a shadow, either side, either polarity: centreline 0.02-0.1 px RMS, tip median
0.04 px (worst 1.4 px, a fibre lying along the end), l_eg within 0.2 %, the error bar's pulls
of RMS ~0.8. ~120 ms on the 2193 x 1294 real photograph (40-80 ms of it the elastica fit).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

NAN = float("nan")

__all__ = ["CantileverFrameResult", "measure_cantilever_frame"]

#: working-image long side (px) above which detection runs on k x k block averages
_COARSE_TARGET = 700
_BLOCK = 32            # background block, working px
_H = 0.5               # sampling step across the line, px
_MARGIN = 2.0          # px beyond the half-maximum run counted in a profile's mass
_ELONGATION = 8.0      # bbox diagonal^2 / area of an acceptable strip
_MAX_FIT_POINTS = 400
_CLAMP_WINDOW = 0.5    # of the clamp's boundary layer, for the clamp-point fit


@dataclass(frozen=True)
class CantileverFrameResult:
    """One cantilever frame, measured. Pixel quantities in px of the input image (x = column,
    y = row); ``*_mm`` the same in millimetres; the clamp frame (``tip_mm``, ``centerline_mm``)
    has x along the overhang (away from the clamp) and y up, origin at the clamp.

    ``status`` is "ok" when the centreline, L and the tip were measured; Peirce needs a chord
    angle in (0, 90) degrees and the elastica fit has its own ``fit_status`` (0 ok, see
    :class:`~foldvision.theory.CantileverFit`; -1 not run). Rigidities are per width, N m
    (N m^2 per m), and need ``areal_weight`` (N/m^2).
    """

    status: str
    message: str
    clamp_side: str = "left"
    polarity: int = 0                     # +1 strip brighter than the background, -1 darker
    centerline: np.ndarray | None = None  # (n, 2) px, clamp -> free end, sub-pixel
    s_px: np.ndarray | None = None        # arc length along it from the clamp
    clamp_xy: tuple = (NAN, NAN)          # px, where the strip leaves the clamp
    tip_xy: tuple = (NAN, NAN)            # px, the free end
    tip_err_px: float = NAN               # one-sigma, along the end tangent
    clamp_err_px: float = NAN             # one-sigma, across the clamp's direction
    thickness_px: float = NAN             # FWHM of the edge band across the line (median)
    scatter_px: float = NAN               # the centreline points' own scatter across the line
    length_px: float = NAN                # overhang L (arc length)
    chord_angle_deg: float = NAN          # theta = atan(-y_end / x_end)
    peirce_bending_length_px: float = NAN
    l_eg_px: float = NAN                  # elastica fit
    l_eg_stderr_px: float = NAN
    fit_rms_residual_px: float = NAN
    fit_status: int = -1
    fit_message: str = ""
    mm_per_px: float = NAN
    centerline_mm: np.ndarray | None = None   # (n, 2) in the clamp frame
    tip_mm: tuple = (NAN, NAN)            # (x_end, y_end) in the clamp frame
    length_mm: float = NAN
    peirce_bending_length_mm: float = NAN
    peirce_rigidity_N_m: float = NAN      # W L^3 cos(theta/2) / (8 tan theta)
    l_eg_mm: float = NAN
    l_eg_stderr_mm: float = NAN
    fit_rms_residual_mm: float = NAN
    rigidity_N_m: float = NAN             # W l_eg^3 from the elastica fit
    rigidity_stderr_N_m: float = NAN
    extras: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


# --- small helpers ---------------------------------------------------------------------------

def _otsu(values: np.ndarray, bins: int = 256) -> float:
    lo, hi = float(values.min()), float(values.max())
    if not hi > lo:
        return lo
    hist, edges = np.histogram(values, bins=bins, range=(lo, hi))
    centres = 0.5 * (edges[1:] + edges[:-1])
    w0 = np.cumsum(hist).astype(float)
    w1 = w0[-1] - w0
    m0 = np.cumsum(hist * centres)
    mu0 = m0 / np.maximum(w0, 1)
    mu1 = (m0[-1] - m0) / np.maximum(w1, 1)
    between = w0 * w1 * (mu0 - mu1) ** 2
    return float(edges[1:][np.argmax(between[:-1])])


def _block_background(img: np.ndarray, block: int) -> np.ndarray:
    """Median of each block x block tile, then a 3 x 3 median over the tiles."""
    h, w = img.shape
    nby, nbx = -(-h // block), -(-w // block)
    pad = cv2.copyMakeBorder(img, 0, nby * block - h, 0, nbx * block - w, cv2.BORDER_REFLECT)
    tiles = pad.reshape(nby, block, nbx, block).transpose(0, 2, 1, 3).reshape(nby, nbx, -1)
    grid = np.median(tiles, axis=2).astype(np.float32)
    if min(nby, nbx) >= 3:
        grid = cv2.medianBlur(grid, 3)
    return grid


def _grid_sample(grid: np.ndarray, x: np.ndarray, y: np.ndarray, cell: float) -> np.ndarray:
    """Bilinear sample of a tile grid whose tile (i, j) is centred at ((j + 0.5) cell - 0.5,
    (i + 0.5) cell - 0.5) in image px."""
    gx = ((x + 0.5) / cell - 0.5).astype(np.float32)
    gy = ((y + 0.5) / cell - 0.5).astype(np.float32)
    return cv2.remap(grid, gx, gy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _sample(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return cv2.remap(img, x.astype(np.float32), y.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


def _arc(xy: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])


def _gauss_smooth(xy: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0 or len(xy) < 3:
        return xy.copy()
    r = int(math.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    out = np.empty_like(xy)
    for j in range(2):
        # reflect about the end points (odd reflection keeps the ends' tangents)
        v = xy[:, j]
        lo = 2 * v[0] - v[1:r + 1][::-1]
        hi = 2 * v[-1] - v[-r - 1:-1][::-1]
        if len(lo) < r or len(hi) < r:
            return xy.copy()
        out[:, j] = np.convolve(np.concatenate([lo, v, hi]), k, mode="valid")
    return out


def _resample(xy: np.ndarray, step: float) -> np.ndarray:
    s = _arc(xy)
    n = max(int(s[-1] / step) + 1, 2)
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, xy[:, 0]), np.interp(t, s, xy[:, 1])])


class _Spline:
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


# --- the measurement -------------------------------------------------------------------------

def _fail(status: str, message: str, **kw) -> CantileverFrameResult:
    return CantileverFrameResult(status=status, message=message, **kw)


def _to_gray(gray) -> np.ndarray:
    arr = np.asarray(gray)
    if arr.dtype == np.float32 and arr.ndim == 2:
        if not np.all(np.isfinite(arr)):
            raise ValueError("image holds NaN or infinite values")
        return arr
    from .io.convert import to_gray_float

    return to_gray_float(arr)


def _segment(rc: np.ndarray, sigma: float, polarity: int, clamp_c, edge_tol: int):
    """Hysteresis mask of polarity * residual; returns (score, component mask in bbox,
    bbox (x0, y0), thresholds) of the best strip component, or None."""
    q = rc * polarity
    cand = q > 4.0 * sigma
    if int(cand.sum()) < 10:
        return None
    t_high = max(_otsu(q[cand]), 5.0 * sigma)
    t_low = max(0.5 * t_high, 3.0 * sigma)
    low = (q > t_low).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(low, connectivity=8)
    strong = np.unique(labels[q > t_high])
    best = None
    for lab in strong:
        if lab == 0:
            continue
        x0, y0, w, h, area = (int(v) for v in stats[lab])
        if area < 5:
            continue
        diag2 = float(w * w + h * h)
        if diag2 / area < _ELONGATION:
            continue
        if clamp_c is None:
            if x0 > edge_tol:
                continue
        else:
            cx, cy = clamp_c
            sub = labels[y0:y0 + h, x0:x0 + w] == lab
            ys, xs = np.nonzero(sub)
            if np.min(np.hypot(xs + x0 - cx, ys + y0 - cy)) > edge_tol:
                continue
        score = math.sqrt(diag2) * t_high      # longer and stronger
        if best is None or score > best[0]:
            best = (score, lab, (x0, y0, w, h))
    if best is None:
        return None
    score, lab, (x0, y0, w, h) = best
    comp = labels[y0:y0 + h, x0:x0 + w] == lab
    return score, comp, (x0, y0), (t_high, t_low)


def _coarse_path(comp: np.ndarray, origin, clamp_c, edge_tol: int):
    """Medial path through the component from the clamp to its far end (working px)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    x0, y0 = origin
    u8 = np.pad(comp, 1).astype(np.uint8)
    # the strip continues into the clamp: do not let the image edge count as background
    u8[:, 0] = u8[:, 1]
    dt = cv2.distanceTransform(u8, cv2.DIST_L2, 5)[1:-1, 1:-1]
    ys, xs = np.nonzero(comp)
    n = len(ys)
    index = -np.ones(comp.shape, np.int64)
    index[ys, xs] = np.arange(n)
    rows, cols, lens = [], [], []
    H, W = comp.shape
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        yy, xx = ys + dy, xs + dx
        ok = (yy < H) & (xx >= 0) & (xx < W)
        a = np.nonzero(ok)[0]
        b = index[yy[ok], xx[ok]]
        good = b >= 0
        rows.append(a[good])
        cols.append(b[good])
        lens.append(np.full(int(good.sum()), math.hypot(dx, dy)))
    rows, cols, lens = np.concatenate(rows), np.concatenate(cols), np.concatenate(lens)
    d = dt[ys, xs]
    gx, gy = xs + x0, ys + y0
    if clamp_c is None:
        sources = np.nonzero(gx <= gx.min())[0]
    else:
        dd = np.hypot(gx - clamp_c[0], gy - clamp_c[1])
        sources = np.array([int(np.argmin(dd))])
    g_len = coo_matrix((lens, (rows, cols)), shape=(n, n)).tocsr()
    dist = dijkstra(g_len, directed=False, indices=sources, min_only=True)
    dist = np.where(np.isfinite(dist), dist, -1.0)
    # the far end: the farthest pixel deep inside the band, so that the path cannot end on a
    # fibre or a corner of the end face (the free end is found from the image later)
    free = gx > (clamp_c[0] if clamp_c is not None else -1.0)   # not the clamp's side
    if not np.any(free & (dist > 0)):
        return None
    deep = d >= 0.75 * np.percentile(d[free], 95)
    dist = np.where(deep & free, dist, -1.0)
    end = int(np.argmax(dist))
    cost = lens / np.maximum(0.5 * (d[rows] + d[cols]), 0.5) ** 2
    g_med = coo_matrix((cost, (rows, cols)), shape=(n, n)).tocsr()
    _, pred, _ = dijkstra(g_med, directed=False, indices=sources, min_only=True,
                          return_predecessors=True)
    path = [end]
    while pred[path[-1]] >= 0:
        path.append(int(pred[path[-1]]))
    path = np.array(path[::-1])
    return np.column_stack([gx[path], gy[path]]).astype(float), d[path]


def _offsets(half: float) -> np.ndarray:
    """Sample offsets across the line, symmetric about 0 and on the same 0.5 px grid
    everywhere (so windowed sums agree between the stations and the end search)."""
    n = int(math.floor(half / _H + 1e-9))
    return (np.arange(2 * n + 1) - n) * _H


def _profiles(img, grid, cell, polarity, pts, normals, half: float, peak_half: float,
              clip_half=None, fixed_half: float = 0.0):
    """Sub-pixel offsets along the normals: centroid of the residual above half its peak
    (sought within ``peak_half`` of the station) over the run around the peak, never beyond
    ``clip_half`` (scalar or per station) from the station. Also the FWHM, the mass (the run
    plus a margin), the mass over a fixed +-``fixed_half`` window, and an ok flag."""
    u = _offsets(half)
    X = pts[:, :1] + u[None, :] * normals[:, :1]
    Y = pts[:, 1:] + u[None, :] * normals[:, 1:]
    raw = polarity * _sample(img, X, Y).astype(float)
    P = raw - polarity * _grid_sample(grid, X, Y, cell)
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
    fwhm = (fr - fl) * _H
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
    mg = int(round(_MARGIN / _H))
    win = (j >= np.maximum(left + 1 - mg, 0)[:, None]) & \
          (j <= np.minimum(right - 1 + mg, m - 1)[:, None])
    mass = np.where(win, P, 0.0).sum(axis=1) * _H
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
    mfix = np.where(np.abs(u)[None, :] <= fixed_half, P, 0.0).sum(axis=1) * _H
    return off, fwhm, mass, mfix, ok


def _noise_across(pts, normals) -> float:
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


def _refine(img, grid, cell, polarity, stations, tangents, half, peak_half, clip_half=None,
            fixed_half: float = 0.0):
    """One pass across the line: points, normals, FWHM, mass and an ok flag that also drops
    profiles much wider or narrower than their neighbours (a fibre joining the edge, a gap)."""
    normals = np.column_stack([-tangents[:, 1], tangents[:, 0]])
    off, fwhm, mass, mfix, ok = _profiles(img, grid, cell, polarity, stations, normals, half,
                                          peak_half, clip_half, fixed_half)
    w_loc = _local_median(fwhm, ok, 41)
    dev = fwhm - w_loc
    spread = 1.4826 * float(np.median(np.abs(dev[ok]))) if ok.any() else 0.0
    ok &= np.abs(dev) <= max(0.5, 4.0 * spread)
    pts = stations + off[:, None] * normals
    return pts, normals, fwhm, w_loc, mass, mfix, ok


def _knot_step(length: float, width: float) -> float:
    return float(np.clip(length / 40.0, max(8.0, 1.5 * width), 40.0))


def _align_end_line(img, grid, cell, polarity, e_xy, t_hat, t_lo, t_hi, half):
    """Put the end-search line on the strip: the middle of the band across the line (the
    centroid above half the peak, every 0.5 px of t in [t_lo, t_hi]) fitted with a straight
    line, which the free end's last stretch is. Returns the corrected (point, direction)."""
    t = np.arange(t_lo, t_hi + 1e-9, 0.5)
    if len(t) < 6:
        return e_xy, t_hat
    u = _offsets(half)
    n_hat = np.array([-t_hat[1], t_hat[0]])
    X = e_xy[0] + t[:, None] * t_hat[0] + u[None, :] * n_hat[0]
    Y = e_xy[1] + t[:, None] * t_hat[1] + u[None, :] * n_hat[1]
    P = polarity * (_sample(img, X, Y) - _grid_sample(grid, X, Y, cell)).astype(float)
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


def _end_search(img, grid, cell, polarity, e_xy, t_hat, back, ahead, half, plateau_from,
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
    u = _offsets(half)
    n_hat = np.array([-t_hat[1], t_hat[0]])
    X = e_xy[0] + t[:, None] * t_hat[0] + u[None, :] * n_hat[0]
    Y = e_xy[1] + t[:, None] * t_hat[1] + u[None, :] * n_hat[1]
    P = polarity * (_sample(img, X, Y) - _grid_sample(grid, X, Y, cell)).astype(float)
    m = np.convolve(np.pad(P.sum(axis=1) * _H, 1, mode="edge"), np.ones(3) / 3, mode="valid")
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
        mh = np.convolve(np.pad(P[:, side].sum(axis=1) * _H, 1, mode="edge"),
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


def _corr_lags(r: np.ndarray, floor: float = 0.2) -> int:
    """Lags (in samples) over which ordered residuals stay correlated above ``floor``."""
    rc = r - r.mean()
    v = float(rc @ rc)
    lag_max = 0
    if v > 0:
        for lag in range(1, len(r) // 2):
            if float(rc[lag:] @ rc[:-lag]) / v < floor:
                break
            lag_max = lag
    return lag_max


def _robust_lstsq(X: np.ndarray, b: np.ndarray):
    """Least squares with two rounds of rejecting residuals beyond 3.5 robust sigma; returns
    (coef, covariance) with a Bartlett (HAC) covariance over the correlated lags, so that
    neighbouring stations that share pixels, or a fibre's foot, are not counted as
    independent."""
    keep = np.ones(len(b), bool)
    for _ in range(3):
        coef, *_ = np.linalg.lstsq(X[keep], b[keep], rcond=None)
        r = b - X @ coef
        sig = 1.4826 * float(np.median(np.abs(r[keep] - np.median(r[keep]))))
        new = np.abs(r) <= max(3.5 * sig, 1e-3)
        if np.array_equal(new, keep) or new.sum() < X.shape[1] + 5:
            break
        keep = new
    Xk, rk = X[keep], (b - X @ coef)[keep]
    A = np.linalg.inv(Xk.T @ Xk)
    g = Xk * rk[:, None]
    S = g.T @ g
    lags = _corr_lags(rk)
    for lag in range(1, lags + 1):
        w = 1.0 - lag / (lags + 1.0)
        c = g[lag:].T @ g[:-lag]
        S += w * (c + c.T)
    dof = max(len(rk) - X.shape[1], 1)
    cov = A @ S @ A * len(rk) / dof
    return coef, cov


#: turn (deg) over a window of about twice the width that marks a fibre at the end
_KINK_DEG = 15.0


def _first_kink(sp, s0: float, s1: float, win: float):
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
    hit = np.nonzero(turn > _KINK_DEG)[0]
    return float(s[hit[0]]) if len(hit) else None


def _tip_across(pts: np.ndarray, tip: np.ndarray, t_hat: np.ndarray, ell: float):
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
        coef, cov = _robust_lstsq(X, b)
        tip = tip + coef[0] * n
        t = t - coef[1] * n
        t /= math.hypot(*t)
        if abs(coef[0]) < 1e-6 and abs(coef[1]) < 1e-9:
            break
    return tip, math.sqrt(max(float(cov[0, 0]), 0.0))


def _clamp_on_edge(pts: np.ndarray, y0: float, alpha: float, ell: float):
    """Where the strip crosses the clamp edge x = -0.5, from the points within ``ell`` px of
    it and the known clamp angle: across the clamp's direction the strip leaves as
    c2 a^2 + c3 a^3 (no constant once the crossing is right, no linear term: the tangent is the
    clamp's). Returns (y, one-sigma error) or None if too few points."""
    tc = np.array([math.cos(alpha), -math.sin(alpha)])   # image rows grow down
    nc = np.array([-tc[1], tc[0]])
    y = y0
    for _ in range(3):
        d = pts - np.array([-0.5, y])
        a = d @ tc
        sel = (a > 0) & (a <= ell)
        if sel.sum() < 12:
            return None
        a, b = a[sel], (d @ nc)[sel]
        X = np.column_stack([np.full(a.size, nc[1]), a * a, a ** 3])
        coef, cov = _robust_lstsq(X, b)
        y += coef[0]
        if abs(coef[0]) < 1e-6:
            break
    return y, math.sqrt(max(float(cov[0, 0]), 0.0))


#: floor on a systematic error of the centreline across the line (px): the centroid's own
#: sampling bias on an exactly rendered band is ~0.01 px; twice that bounds it
_SIGMA_SYS_PX = 0.02


def _fit_uncertainty(fit, pts: np.ndarray, L: float, sig_L: float, sig_clamp: float,
                     alpha: float) -> dict:
    """One-sigma error of the fitted l_eg from three sources, added in quadrature.

    With D(s) the model's normal displacement per unit ln(L/l_eg) at each point's foot and
    r the residuals (in point order along the strip):

    - scatter, correlated along the strip: a heteroscedastic-and-autocorrelation-consistent
      (Bartlett) variance of sum(D r) / sum(D^2), lags up to where the residuals' correlation
      falls below 0.2 (white scatter gives the usual least-squares error; a systematic misfit,
      as a non-linear fabric leaves, inflates it instead of being averaged away);
    - a systematic error of up to ``_SIGMA_SYS_PX`` across the line, of the worst pattern:
      sigma_sys sum|D| / sum(D^2);
    - the overhang's own error ``sig_L`` (tip and clamp), through d ln l_eg / d ln L at the
      fit (the model rescaled at fixed shape has displacement C(s).n per unit ln L);
    - the clamp point's error ``sig_clamp`` across the clamp's direction: a rigid shift of
      the model by n_c, displacement n_c . n at each point.
    """
    from .theory import solve_cantilever

    sol = fit.solution
    lam = sol.L_over_l
    n_dense = 2001
    sh = sol.sample(n_dense, unit="L")
    eps = 1e-3
    sp_ = solve_cantilever(lam * math.exp(eps), clamp_angle=sol.clamp_angle, guess=sol)
    sm_ = solve_cantilever(lam * math.exp(-eps), clamp_angle=sol.clamp_angle, guess=sol)
    if not (sp_.success and sm_.success):
        return {"l_eg_err": fit.l_eg_stderr}
    a, b = sp_.sample(n_dense, unit="L"), sm_.sample(n_dense, unit="L")
    u = np.clip(fit.foot_s / L, 0.0, 1.0)
    grid = sh["s"]

    def at(d, key):
        return np.interp(u, grid, d[key])

    th = at(sh, "theta")
    nx, ny = -np.sin(th), np.cos(th)
    D = L * ((at(a, "x") - at(b, "x")) * nx + (at(a, "y") - at(b, "y")) * ny) / (2 * eps)
    DL = L * (at(sh, "x") * nx + at(sh, "y") * ny)
    r = np.asarray(fit.residuals, float)
    DD = float(D @ D)
    if not DD > 0:
        return {"l_eg_err": fit.l_eg_stderr}
    g = D * r
    lag_max = _corr_lags(r)
    S = float(g @ g)
    for lag in range(1, lag_max + 1):
        S += 2.0 * (1.0 - lag / (lag_max + 1.0)) * float(g[lag:] @ g[:-lag])
    var_scatter = max(S, 0.0) / DD ** 2
    sys_b = _SIGMA_SYS_PX * float(np.abs(D).sum()) / DD
    dlnl_dlnL = 1.0 + float(D @ DL) / DD
    var_L = (dlnl_dlnL * sig_L / L) ** 2
    # clamp normal in the fit's frame (x along the overhang, y up)
    Dc = -math.sin(alpha) * nx + math.cos(alpha) * ny
    var_c = (sig_clamp * float(D @ Dc) / DD) ** 2
    rel = math.sqrt(var_scatter + sys_b ** 2 + var_L + var_c)
    return {"l_eg_err": fit.l_eg * rel, "rel_scatter": math.sqrt(var_scatter),
            "rel_systematic": sys_b, "rel_length": math.sqrt(var_L),
            "rel_clamp": math.sqrt(var_c),
            "residual_corr_lags": lag_max, "dln_leg_dln_L": dlnl_dlnL,
            "l_eg_stderr_fit": fit.l_eg_stderr}


def measure_cantilever_frame(gray, *, mm_per_px: float, clamp_side: str = "left",
                             clamp_angle_deg: float = 0.0, clamp_xy_px=None,
                             areal_weight: float | None = None) -> CantileverFrameResult:
    """Measure one side view of a cantilevered strip (see the module docstring for the method).

    Parameters
    ----------
    gray : array
        The frame: grey (H, W) float32 in [0, 1] (``io.to_gray_float``), or anything that
        function takes (uint8/uint16, grey or RGB).
    mm_per_px : float
        Calibration, in the plane of the strip's near edge.
    clamp_side : "left" or "right"
        The image side the strip is clamped at; it overhangs toward the other side.
    clamp_angle_deg : float
        The clamp's angle to the horizontal, positive when the strip leaves it pointing up.
    clamp_xy_px : (x, y) or None
        Where the strip leaves the clamp, in image px; default: where the strip meets the
        image edge on ``clamp_side``.
    areal_weight : float or None
        Areal weight of the sheet, N/m^2 (rho g h): gives the rigidities per width.

    Returns
    -------
    CantileverFrameResult
    """
    # argument errors are the caller's: they raise
    mm = float(mm_per_px)
    if not (math.isfinite(mm) and mm > 0):
        raise ValueError(f"mm_per_px must be a positive number, got {mm_per_px!r}")
    if clamp_side not in ("left", "right"):
        raise ValueError(f"clamp_side must be 'left' or 'right', got {clamp_side!r}")
    alpha_deg = float(clamp_angle_deg)
    if not (math.isfinite(alpha_deg) and -90.0 < alpha_deg <= 90.0):
        raise ValueError(f"clamp_angle_deg must lie in (-90, 90], got {clamp_angle_deg!r}")
    W_a = None
    if areal_weight is not None:
        W_a = float(areal_weight)
        if not (math.isfinite(W_a) and W_a > 0):
            raise ValueError(f"areal_weight must be a positive number (N/m^2), got "
                             f"{areal_weight!r}")
    clamp_given = None
    if clamp_xy_px is not None:
        try:
            clamp_given = (float(clamp_xy_px[0]), float(clamp_xy_px[1]))
        except (TypeError, ValueError, IndexError):
            raise ValueError(f"clamp_xy_px must be an (x, y) pair, got {clamp_xy_px!r}") from None
        if not all(map(math.isfinite, clamp_given)):
            raise ValueError(f"clamp_xy_px must be finite, got {clamp_xy_px!r}")
    base = dict(clamp_side=clamp_side, mm_per_px=mm)
    try:
        return _measure(gray, mm, clamp_side, alpha_deg, clamp_given, W_a, base)
    except Exception as exc:   # a kernel never raises on a bad frame
        return _fail("error", f"measurement failed: {type(exc).__name__}: {exc}", **base)


def _measure(gray, mm, side, alpha_deg, clamp_given, W_a, base):
    timing = {}
    t_start = time.perf_counter()
    try:
        img = _to_gray(gray)
    except ValueError as exc:
        return _fail("bad_input", f"not an image this kernel can read: {exc}", **base)
    H, W = img.shape
    if min(H, W) < 16:
        return _fail("bad_input", f"image is {H} x {W} px; need at least 16 x 16", **base)
    right = side == "right"
    if right:
        img = np.ascontiguousarray(img[:, ::-1])
        if clamp_given is not None:
            clamp_given = (W - 1.0 - clamp_given[0], clamp_given[1])

    def unflip(xy):
        xy = np.array(xy, float)
        if right:
            xy[..., 0] = W - 1.0 - xy[..., 0]
        return xy

    # --- detection on the working (block-averaged) image
    k = max(1, int(max(H, W) // _COARSE_TARGET))
    Hc, Wc = H // k, W // k
    coarse = img[:Hc * k, :Wc * k]
    if k > 1:
        coarse = cv2.resize(coarse, (Wc, Hc), interpolation=cv2.INTER_AREA)
    block = min(_BLOCK, max(4, min(Hc, Wc) // 2))
    grid = _block_background(coarse, block)
    cell = block * k                       # tile size in full-resolution px
    bg_c = _grid_sample(grid, *np.meshgrid(np.arange(Wc, dtype=np.float32) * k + (k - 1) / 2,
                                           np.arange(Hc, dtype=np.float32) * k + (k - 1) / 2),
                        cell)
    rc = coarse - bg_c
    sub = rc[::2, ::2]
    sigma = float(np.median(np.abs(sub - np.median(sub)))) * 1.4826
    sigma = max(sigma, 0.25 / 255.0)
    timing["background_ms"] = 1e3 * (time.perf_counter() - t_start)

    clamp_c = None
    if clamp_given is not None:
        clamp_c = ((clamp_given[0] + 0.5) / k - 0.5, (clamp_given[1] + 0.5) / k - 0.5)
    edge_tol = max(2, int(round(6 / k))) if clamp_c is None else max(3, int(round(30 / k)))
    found = {}
    for pol in (+1, -1):
        seg = _segment(rc, sigma, pol, clamp_c, edge_tol)
        if seg is not None:
            found[pol] = seg
    t1 = time.perf_counter()
    timing["segment_ms"] = 1e3 * (t1 - t_start) - timing["background_ms"]
    if not found:
        where = ("at the clamp side" if clamp_given is None else
                 f"near the clamp point {tuple(unflip(clamp_given))}")
        return _fail("no_strip", f"no elongated strip found starting {where} "
                     f"(noise {sigma:.2g}, image {W} x {H} px)", **base)
    polarity = max(found, key=lambda p: found[p][0])
    _, comp, origin, (t_high, t_low) = found[polarity]
    traced = _coarse_path(comp, origin, clamp_c, edge_tol)
    if traced is None or len(traced[0]) < 5:
        return _fail("no_strip", "the strip component is too short to trace", polarity=polarity,
                     **base)
    path_c, dt_path = traced
    t2 = time.perf_counter()
    timing["path_ms"] = 1e3 * (t2 - t1)

    # --- sub-pixel centreline, pass 1 from the path
    path = (path_c + 0.5) * k - 0.5
    w_est = max(2.0 * float(np.median(dt_path)) * k, 1.0)
    path = _gauss_smooth(path, max(2.0, 0.5 * w_est / k + 1.0))
    stations = _resample(path, 1.0)
    if len(stations) < 8:
        return _fail("no_strip", "the strip is shorter than 8 px", polarity=polarity, **base)
    tang = np.gradient(_gauss_smooth(stations, 3.0), axis=0)
    tang /= np.hypot(tang[:, 0], tang[:, 1])[:, None]
    s_st = _arc(stations)
    peak_half = 0.5 * w_est + 1.5 * k + 1.0
    half = peak_half + 0.5 * w_est + _MARGIN + 1.0
    pts, normals, fwhm, w_loc, mass, _, ok = _refine(img, grid, cell, polarity, stations, tang,
                                                     half, peak_half)
    if ok.sum() < max(8, 0.3 * len(ok)):
        return _fail("no_strip", f"the component at the clamp side is not a thin line (only "
                     f"{ok.sum()} of {len(ok)} profiles across it are ridges): an edge, a "
                     f"blob or a shadow, not a strip", polarity=polarity, **base)
    sig = _noise_across(pts[ok], normals[ok])
    w_med = float(np.median(fwhm[ok]))
    sp = _Spline(s_st, pts, normals, max(sig, 0.1), ok, _knot_step(s_st[-1], w_med))

    # --- pass 2 from the spline, every px of arc, windows held to the band's local width
    s0, s1 = s_st[sp.ok][0], s_st[sp.ok][-1]
    dense = sp(np.linspace(s0, s1, max(int(s1 - s0) * 2, 16)))
    st2 = _resample(dense, 1.0)
    s_2 = _arc(st2)
    d2 = np.gradient(_gauss_smooth(st2, 2.0), axis=0)
    d2 /= np.hypot(d2[:, 0], d2[:, 1])[:, None]
    w2 = np.interp(s_2 + s0, s_st, w_loc)
    peak_half2 = 0.5 * w2.max() + 1.5
    half2 = peak_half2 + 0.5 * w2.max() + _MARGIN + 1.0
    half_e = max(0.5 * w_med - 0.5, 1.0)       # the free end's window: the band's core
    pts2, normals2, fwhm2, w_loc2, mass2, mfix2, ok2 = _refine(
        img, grid, cell, polarity, st2, d2, max(half2, half_e + 0.5), peak_half2,
        0.5 * w2 + _MARGIN + 1.0, half_e)
    if ok2.sum() < 8:
        return _fail("no_strip", "no line profile across the strip could be measured",
                     polarity=polarity, **base)
    sig2 = _noise_across(pts2[ok2], normals2[ok2])
    w_med = float(np.median(fwhm2[ok2]))
    sp2 = _Spline(s_2, pts2, normals2, sig2, ok2, _knot_step(s_2[-1], w_med))
    good = sp2.ok
    plateau = float(np.median(mass2[good]))
    # trim the end: trailing stations that are outliers or carry less than half the mass
    strong = good & (mass2 > 0.5 * plateau)
    idx = np.nonzero(strong)[0]
    if len(idx) < 8:
        return _fail("no_strip", "too few consistent line profiles across the strip",
                     polarity=polarity, **base)
    i_first, i_last = int(idx[0]), int(idx[-1])
    # a strip's |curvature| falls monotonically to zero at its free end: a sharp turn in the
    # outer half is the path running into a fibre at the end; cut before it
    kink = _first_kink(sp2, s_2[i_first], s_2[i_last], max(2.0 * w_med, 10.0))
    if kink is not None:
        cut = kink - (0.5 * w_med + 2.0)
        keep = strong & (s_2 <= cut)
        if keep.sum() >= 8:
            sp2 = _Spline(s_2, pts2, normals2, sig2, keep, _knot_step(s_2[-1], w_med))
            good = sp2.ok
            i_last = int(np.nonzero(good)[0][-1])
    t3 = time.perf_counter()
    timing["centreline_ms"] = 1e3 * (t3 - t2)

    # --- free end along the end tangent
    s_e = sp2.s[i_last]
    e_xy = sp2(np.array([s_e]))[0]
    back = min(max(2.0 * w_med + 6.0, 30.0), 0.5 * (s_e - sp2.s[i_first]))
    tb = sp2(np.array([max(s_e - back, sp2.s[i_first])]), 1)[0]
    te_ = sp2(np.array([s_e]), 1)[0]
    t_hat = tb + te_
    t_hat /= math.hypot(*t_hat)
    # the strip's own level of m: the stations just before the end, same window (the level
    # drifts along a strip with the lighting, a shadow, or a fabric's thickness)
    near_end = good & (s_2 >= s_e - max(40.0, 6.0 * w_med)) & (s_2 <= s_e)
    plateau_e = float(np.median(mfix2[near_end] if near_end.any() else mfix2[good]))
    wide = 0.5 * w_med + _MARGIN + 1.0
    e_xy, t_hat = _align_end_line(img, grid, cell, polarity, e_xy, t_hat, -back, 0.0, wide)
    t_end, t_err = _end_search(img, grid, cell, polarity, e_xy, t_hat, back,
                               3.0 * w_med + 40.0, half_e, -0.5 * w_med - 2.0, plateau_e)
    if math.isfinite(t_end):
        # again, with the line fitted up to the end just found
        e_xy, t_hat = _align_end_line(img, grid, cell, polarity, e_xy, t_hat, -back,
                                      t_end - (0.5 * w_med + 2.0), wide)
        t_end, t_err = _end_search(img, grid, cell, polarity, e_xy, t_hat, back,
                                   3.0 * w_med + 40.0, half_e, -0.5 * w_med - 2.0, plateau_e)
    if not math.isfinite(t_end):
        return _fail("tip_outside", "the free end was not found inside the image (the strip "
                     "runs out of the frame, or its end is hidden)", polarity=polarity, **base)
    tip = e_xy + t_end * t_hat
    # profiles within a half-width (and the blur) of the end are cut by it and lean with the
    # end's small asymmetries: refit without them, and carry the tip across onto the refit
    s_tip = s_e + t_end
    s_cut = s_tip - (0.5 * w_med + 2.0)
    end_zone = good & (s_2 > s_cut)
    if end_zone.any() and (good & (s_2 <= s_cut)).sum() >= 8:
        sp2 = _Spline(s_2, pts2, normals2, sig2, good & (s_2 <= s_cut),
                      _knot_step(s_2[-1], w_med))
        good = sp2.ok
        i_last = int(np.nonzero(good)[0][-1])
        s_e = s_2[i_last]
        e_new = sp2(np.array([s_e]))[0]
        t_new = sp2(np.array([s_e]), 1)[0]
        t_new /= math.hypot(*t_new)
        tip = e_new + float((tip - e_new) @ t_new) * t_new
    # across the line, the tip from the points before it and the free end's mechanics
    est = _tip_across(pts2[good], tip, t_hat, float(np.clip(0.15 * s_2[-1], 15.0, 100.0)))
    if est is not None:
        tip = est[0]
    e_xy = sp2(np.array([s_2[i_last]]))[0]
    t_end = float(math.hypot(*(tip - e_xy)))

    # --- clamp: along the first tangent to the image edge, or the given point
    s_b = sp2.s[i_first]
    b_xy = sp2(np.array([s_b]))[0]
    tb0 = sp2(np.array([s_b]), 1)[0]
    tb0 /= math.hypot(*tb0)
    clamp_err = 0.0
    if clamp_given is None:
        if tb0[0] <= 1e-3:
            return _fail("no_strip", "the strip does not leave the clamp side toward the "
                         "image", polarity=polarity, **base)
        lam = (b_xy[0] + 0.5) / tb0[0]
        if lam > max(10.0, 3.0 * w_med):
            return _fail("not_at_clamp", f"the strip starts {lam:.1f} px from the clamp side",
                         polarity=polarity, **base)
        clamp = b_xy - lam * tb0
        # the strip turns in a layer of ~ l_eg (l_eg / L)^(1/2) at the clamp: fit within
        # a fraction of it (l_eg from the chord, Peirce's rule, is good enough here)
        L0 = float(s_2[-1] - s_2[i_first] + t_end)
        ch0 = math.atan2(tip[1] - clamp[1], tip[0] - clamp[0])
        ell = 0.1 * L0
        if 0.0 < ch0 < math.pi / 2:
            c0 = L0 * (math.cos(ch0 / 2) / (8 * math.tan(ch0))) ** (1 / 3)
            ell = min(ell, _CLAMP_WINDOW * c0 * math.sqrt(c0 / L0))
        est = _clamp_on_edge(pts2[good], clamp[1], math.radians(alpha_deg),
                             float(np.clip(ell, 15.0, 60.0)))
        # the known tangent sharpens the crossing; it must not move it far from the line's
        # own extrapolation (too few points near the clamp, fibres there): then keep that
        extrap_err = 4.0 * sig2 * math.sqrt(2.0 / _knot_step(s_2[-1], w_med)) + 0.05 * lam
        if est is not None and est[1] < 0.5 and abs(est[0] - clamp[1]) < max(1.0, 4.0 * est[1]):
            clamp = np.array([-0.5, est[0]])
            clamp_err = est[1]
        else:
            clamp_err = extrap_err
    else:
        clamp = np.array(clamp_given)
        # cut the centreline at the foot of the perpendicular from the clamp point
        dense_s = np.linspace(sp2.s[i_first], sp2.s[i_last], max(4 * (i_last - i_first), 8))
        dense = sp2(dense_s)
        j = int(np.argmin(np.hypot(*(dense - clamp).T)))
        s_b = dense_s[j]
        b_xy = dense[j]
        good = good & (sp2.s >= s_b)
        if good.sum() < 8:
            return _fail("not_at_clamp", "the strip barely starts at the given clamp point",
                         polarity=polarity, **base)
        i_first = int(np.nonzero(good)[0][0])

    # --- centreline, arc length
    s_in = sp2.s[i_first:i_last + 1]
    s_in = s_in[s_in >= s_b]
    # arc length along the densely sampled spline, plus the straight pieces from the clamp
    # to its start and from its end to the tip
    dense_s = np.linspace(s_b, s_e, max(8 * len(s_in), 16))
    arc = _arc(sp2(dense_s))
    head = float(math.hypot(*(b_xy - clamp)))
    cl = np.vstack([clamp[None, :], sp2(s_in), tip[None, :]])
    s_px = np.concatenate([[0.0], head + np.interp(s_in, dense_s, arc),
                           [head + arc[-1] + t_end]])
    L = float(s_px[-1])
    t4 = time.perf_counter()
    timing["ends_ms"] = 1e3 * (t4 - t3)

    # --- clamp frame (x along the overhang, y up): mirrored images are already flipped
    def to_frame(xy):
        xy = np.asarray(xy, float)
        return np.column_stack([xy[..., 0] - clamp[0], clamp[1] - xy[..., 1]])

    tip_f = to_frame(tip[None, :])[0]
    chord = math.atan2(-tip_f[1], tip_f[0])
    msgs = []
    from .theory import fit_cantilever, peirce_bending_length, peirce_rigidity

    c_px = G = NAN
    if 0.0 < chord < math.pi / 2:
        c_px = peirce_bending_length(L, chord)
        if W_a is not None:
            G = peirce_rigidity(W_a, L * mm * 1e-3, chord)
    else:
        msgs.append(f"Peirce needs a chord angle in (0, 90) deg, got {math.degrees(chord):.2f}")
    if alpha_deg != 0.0:
        msgs.append("Peirce's formula assumes a horizontal clamp")

    # --- elastica fit, L as measured, clamp angle as given
    fit_pts = to_frame(pts2[i_first:i_last + 1])
    fit_ok = good[i_first:i_last + 1] & (sp2.s[i_first:i_last + 1] >= s_b)
    fit_pts = fit_pts[fit_ok]
    if len(fit_pts) > _MAX_FIT_POINTS:
        sel = np.linspace(0, len(fit_pts) - 1, _MAX_FIT_POINTS).round().astype(int)
        fit_pts = fit_pts[sel]
    l_eg = l_se = rms = NAN
    fst, fmsg = -1, "not run"
    unc = {}
    try:
        fit = fit_cantilever(fit_pts[:, 0], fit_pts[:, 1], clamp_angle=math.radians(alpha_deg),
                             clamp_xy=(0.0, 0.0), length=L, fit_length=False)
        fst, fmsg = fit.status, fit.message
        if fit.status == 0:
            l_eg, rms = fit.l_eg, fit.rms_residual
            unc = _fit_uncertainty(fit, fit_pts, L, t_err, clamp_err, math.radians(alpha_deg))
            l_se = unc["l_eg_err"]
    except (ValueError, RuntimeError) as exc:
        fst, fmsg = 3, f"fit not possible: {exc}"
    t5 = time.perf_counter()
    timing["fit_ms"] = 1e3 * (t5 - t4)
    timing["total_ms"] = 1e3 * (t5 - t_start)

    rig = rig_se = NAN
    if W_a is not None and math.isfinite(l_eg):
        lm = l_eg * mm * 1e-3
        rig = W_a * lm ** 3
        rig_se = 3.0 * rig * l_se / l_eg
    w_out = float(np.median(fwhm2[good]))
    if math.isfinite(rms) and rms > 5.0 * max(sig2, _SIGMA_SYS_PX):
        msgs.append(f"the elastica leaves an RMS residual of {rms:.3g} px, {rms / sig2:.0f} "
                    f"times the centreline's own scatter: the strip is not a linear-elastic "
                    f"heavy elastica (l_eg is the best such fit, its error bar includes the "
                    f"correlated misfit)")
    msg = "ok" + ("; " + "; ".join(msgs) if msgs else "")
    return CantileverFrameResult(
        status="ok", message=msg, clamp_side=side, polarity=int(polarity),
        centerline=unflip(cl), s_px=s_px, clamp_xy=tuple(map(float, unflip(clamp))),
        tip_xy=tuple(map(float, unflip(tip))), tip_err_px=t_err, clamp_err_px=clamp_err,
        thickness_px=w_out, scatter_px=sig2, length_px=L,
        chord_angle_deg=math.degrees(chord), peirce_bending_length_px=c_px, l_eg_px=l_eg,
        l_eg_stderr_px=l_se, fit_rms_residual_px=rms, fit_status=int(fst), fit_message=fmsg,
        mm_per_px=mm, centerline_mm=to_frame(cl) * mm, tip_mm=tuple(map(float, tip_f * mm)),
        length_mm=L * mm, peirce_bending_length_mm=c_px * mm, peirce_rigidity_N_m=G,
        l_eg_mm=l_eg * mm, l_eg_stderr_mm=l_se * mm, fit_rms_residual_mm=rms * mm,
        rigidity_N_m=rig, rigidity_stderr_N_m=rig_se,
        extras=dict(timing_ms=timing, noise=sigma, thresholds=(t_high, t_low), working_scale=k,
                    n_fit_points=len(fit_pts), n_outliers=int((~sp2.ok & ok2).sum()),
                    fit_uncertainty=unc))
