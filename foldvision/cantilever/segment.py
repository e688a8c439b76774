"""Finding the strip: background, noise, the strip's component and a medial path through it.

Detection runs on a block-averaged copy (one working pixel per ``k`` x ``k``, ``k`` from the
image size): background = 3 x 3 median of 32 x 32 block medians (robust to the strip, follows
shadows and illumination), residual = image - background, noise from its MAD. For each
polarity (strip brighter, or darker, than the background): Otsu over the residuals above
4 sigma gives the high threshold, half of it the low one; hysteresis keeps the connected
low-threshold regions that hold a high pixel. The strip is the elongated component (bbox
diagonal^2 / area > 8) touching the clamp side (or passing the given clamp point) with the
longest extent; the polarity whose strip is longer and stronger wins. Dust, blobs, the
clamp's shadow and loose fibres are other components.

The path: Dijkstra through the component's pixels from the clamp, first by plain length to
find the far end (the farthest pixel deep inside the band, so never a fibre's tip), then back
from it with a medial cost (step / distance-to-edge^2), so the path keeps to the middle:
fibres are side branches it has no reason to enter.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import cv2
import numpy as np

from .result import FrameFailure
from .sampling import block_background, grid_sample, otsu

#: working-image long side (px) above which detection runs on k x k block averages
COARSE_TARGET = 700
BLOCK = 32             # background block, working px
ELONGATION = 8.0       # bbox diagonal^2 / area of an acceptable strip


@dataclass(frozen=True)
class Detection:
    """The strip as found on the working image, and the background for the later stages."""

    k: int                     # working px per image px, each way
    grid: np.ndarray           # background tile grid (image px tiles of ``cell``)
    cell: float
    sigma: float               # noise of the residual
    polarity: int
    thresholds: tuple          # (high, low) of the hysteresis
    path_c: np.ndarray         # (n, 2) medial path, working px, clamp -> far end
    dt_path: np.ndarray        # distance to the component's edge along it, working px


def segment_strip(rc: np.ndarray, sigma: float, polarity: int, clamp_c, edge_tol: int):
    """Hysteresis mask of polarity * residual; returns (score, component mask in bbox,
    bbox (x0, y0), thresholds) of the best strip component, or None."""
    q = rc * polarity
    cand = q > 4.0 * sigma
    if int(cand.sum()) < 10:
        return None
    t_high = max(otsu(q[cand]), 5.0 * sigma)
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
        if diag2 / area < ELONGATION:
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


def medial_path(comp: np.ndarray, origin, clamp_c, edge_tol: int):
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


def detect(img: np.ndarray, clamp_given, clamp_shown, timing: dict,
           t_start: float) -> Detection:
    """Background, noise, the strip's polarity and component, and its medial path.

    ``img`` is the work image (a right clamp already mirrored to the left), ``clamp_given``
    the clamp point in it or None; ``clamp_shown`` is that point as the caller gave it (for
    messages). Adds ``background_ms``, ``segment_ms`` and ``path_ms`` to ``timing``. Raises
    :class:`FrameFailure` ("no_strip") when there is no strip to trace.
    """
    H, W = img.shape
    k = max(1, int(max(H, W) // COARSE_TARGET))
    Hc, Wc = H // k, W // k
    coarse = img[:Hc * k, :Wc * k]
    if k > 1:
        coarse = cv2.resize(coarse, (Wc, Hc), interpolation=cv2.INTER_AREA)
    block = min(BLOCK, max(4, min(Hc, Wc) // 2))
    grid = block_background(coarse, block)
    cell = block * k                       # tile size in full-resolution px
    bg_c = grid_sample(grid, *np.meshgrid(np.arange(Wc, dtype=np.float32) * k + (k - 1) / 2,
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
        seg = segment_strip(rc, sigma, pol, clamp_c, edge_tol)
        if seg is not None:
            found[pol] = seg
    t1 = time.perf_counter()
    timing["segment_ms"] = 1e3 * (t1 - t_start) - timing["background_ms"]
    if not found:
        where = ("at the clamp side" if clamp_given is None else
                 f"near the clamp point {clamp_shown}")
        raise FrameFailure("no_strip", f"no elongated strip found starting {where} "
                           f"(noise {sigma:.2g}, image {W} x {H} px)")
    polarity = max(found, key=lambda p: found[p][0])
    _, comp, origin, thresholds = found[polarity]
    traced = medial_path(comp, origin, clamp_c, edge_tol)
    if traced is None or len(traced[0]) < 5:
        raise FrameFailure("no_strip", "the strip component is too short to trace",
                           polarity=polarity)
    path_c, dt_path = traced
    timing["path_ms"] = 1e3 * (time.perf_counter() - t1)
    return Detection(k=k, grid=grid, cell=cell, sigma=sigma, polarity=polarity,
                     thresholds=thresholds, path_c=path_c, dt_path=dt_path)
