"""Exact distance from pixel centres to a polyline, computed only in a band around it.

Coordinates: x = column, y = row, origin at the centre of pixel (0, 0) (see
:mod:`foldvision.synth.render`).

Method: scatter by segment. The band of half-width R around a polyline is cut into one
quadrilateral *slab* per segment, bounded by the bisectors of the turning angles at its two
vertices and by the lines at distance R on either side. Within a slab the nearest point of
the polyline lies on the slab's segment (between bisectors, a point is nearer the segment on
its side), so each pixel centre inside a slab, enumerated exactly by row spans, needs one
point-to-segment distance (we take the segments either side too, which costs little and
covers the slab boundaries). Where slabs overlap because the curve comes back near itself,
a pixel is emitted once per pass and the least distance wins.

A slab is valid only if its bisectors do not cross within R (the curve's radius of curvature
there exceeds R, and no turn is sharper than 90 degrees). Pixels within R of an invalid slab's
segment are measured instead against the whole polyline with a k-d tree
(:func:`nearest_on_polyline`), which is exact but ~20x slower per pixel. Per-pixel k-d
queries were the first design; at ~1 us per query they alone exceeded the frame budget,
hence the scatter.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

#: the k-d route inserts vertices so that no segment is longer than this (px), which keeps
#: its k-nearest proposal sufficient almost everywhere
MAX_SEGMENT_PX = 1.0
_K_FIRST, _K_SECOND = 6, 32
_COS_HALF_MAX_TURN = np.cos(np.radians(45.0))   # sharper turns than 90 degrees: k-d route
_EPS = 1e-9                                      # slab spans are widened by this (px)


@dataclass(frozen=True, eq=False)
class Nearest:
    """Nearest point on a polyline for each query pixel."""

    rows: np.ndarray      # pixel rows (empty arrays if no pixel is within the band)
    cols: np.ndarray
    dist: np.ndarray      # exact Euclidean distance, px
    seg: np.ndarray       # index of the segment holding the foot point
    arc: np.ndarray       # arc length of the foot point from the polyline's start, px
    tangent: np.ndarray   # (n, 2) unit tangent of that segment


def densify(xy: np.ndarray, max_len: float) -> np.ndarray:
    """Insert collinear vertices so no segment exceeds ``max_len``; the curve is unchanged."""
    seg = np.diff(xy, axis=0)
    lens = np.hypot(seg[:, 0], seg[:, 1])
    counts = np.maximum(np.ceil(lens / max_len).astype(np.int64), 1)
    if np.all(counts == 1):
        return xy
    idx = np.repeat(np.arange(len(seg)), counts)
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    frac = (np.arange(idx.size) - starts) / np.repeat(counts, counts)
    return np.vstack([xy[idx] + frac[:, None] * seg[idx], xy[-1:]])


def extend_ends(xy: np.ndarray, length: float) -> np.ndarray:
    """Prolong both ends straight along their end tangents by ``length``."""
    t0 = xy[0] - xy[1]
    t1 = xy[-1] - xy[-2]
    return np.vstack([xy[0] + length * t0 / np.hypot(*t0), xy,
                      xy[-1] + length * t1 / np.hypot(*t1)])


def _point_segment(px, py, ax, ay, dx, dy, len2):
    """Distance from points to segments [a, a + d] (broadcasting), and the foot parameter."""
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / len2, 0.0, 1.0)
    return np.hypot(px - ax - t * dx, py - ay - t * dy), t


class Polyline:
    """Segment arrays of a polyline, shared by the two search routes."""

    def __init__(self, xy: np.ndarray):
        self.xy = xy
        d = np.diff(xy, axis=0)
        self.ax, self.ay = xy[:-1, 0], xy[:-1, 1]
        self.dx, self.dy = d[:, 0], d[:, 1]
        self.len2 = self.dx ** 2 + self.dy ** 2
        self.lens = np.sqrt(self.len2)
        self.cum = np.concatenate([[0.0], np.cumsum(self.lens)])
        self.nseg = len(d)

    def measure(self, px, py, cand):
        """Best of the candidate segments ``cand`` ((n, c) ints) for each point."""
        d, t = _point_segment(px[:, None], py[:, None], self.ax[cand], self.ay[cand],
                              self.dx[cand], self.dy[cand], self.len2[cand])
        j = np.argmin(d, axis=1)
        r = np.arange(len(px))
        return d[r, j], cand[r, j], t[r, j]


def _slabs(line: Polyline, radius: float):
    """Corners (n, 4, 2) of every segment's slab, and which slabs are valid."""
    xy = line.xy
    tx, ty = line.dx / line.lens, line.dy / line.lens
    nx, ny = -ty, tx
    mx = np.concatenate([[nx[0]], nx[:-1] + nx[1:], [nx[-1]]])
    my = np.concatenate([[ny[0]], ny[:-1] + ny[1:], [ny[-1]]])
    norm = np.hypot(mx, my)
    cos_half = norm / np.concatenate([[1.0], np.full(len(norm) - 2, 2.0), [1.0]])
    sharp = cos_half < _COS_HALF_MAX_TURN
    # corners on the offset lines of both adjacent segments: R / cos(half the turn) out
    reach = radius / np.maximum(cos_half, _COS_HALF_MAX_TURN) / np.where(norm > 0, norm, 1.0)
    ox, oy = mx * reach, my * reach
    a = np.stack([xy[:-1, 0] + ox[:-1], xy[:-1, 1] + oy[:-1]], -1)
    b = np.stack([xy[1:, 0] + ox[1:], xy[1:, 1] + oy[1:]], -1)
    c = np.stack([xy[1:, 0] - ox[1:], xy[1:, 1] - oy[1:]], -1)
    d = np.stack([xy[:-1, 0] - ox[:-1], xy[:-1, 1] - oy[:-1]], -1)
    # valid if the bisectors have not crossed by distance R on either side
    valid = ((b - a)[:, 0] * tx + (b - a)[:, 1] * ty > 0) \
        & ((c - d)[:, 0] * tx + (c - d)[:, 1] * ty > 0) & ~sharp[:-1] & ~sharp[1:]
    return np.stack([a, b, c, d], axis=1), valid


def _spans(quads: np.ndarray, n_lines: int, n_across: int):
    """Pixel centres inside convex quadrilaterals, scanned along lines v = const.

    ``quads`` is (n, 4, 2) in (u, v) coordinates. Each quadrilateral is an intersection of
    four half-planes ``n . p >= c``; on a line v the constraints bound u from below or above
    (well conditioned unless an edge is nearly parallel to the line, in which case its bound
    lands far outside the quadrilateral and does not matter). Every half-plane is pushed out
    by _EPS so a centre exactly on the bisector two slabs share is inside both.
    Returns (quad index, v, u).
    """
    nxt = np.roll(quads, -1, axis=1)
    e = nxt - quads
    elen = np.hypot(e[..., 0], e[..., 1])
    nu, nv = -e[..., 1], e[..., 0]
    centre = quads.mean(axis=1, keepdims=True)
    flip = np.sign(nu * (centre[..., 0] - quads[..., 0]) + nv * (centre[..., 1] - quads[..., 1]))
    with np.errstate(divide="ignore", invalid="ignore"):
        nu, nv = nu * flip / elen, nv * flip / elen
    degenerate = ~(elen > 1e-12) | (flip == 0)
    nu, nv = np.where(degenerate, 0.0, nu), np.where(degenerate, 0.0, nv)
    c = np.where(degenerate, -np.inf, nu * quads[..., 0] + nv * quads[..., 1] - _EPS)

    v = quads[..., 1]
    v0 = np.maximum(np.ceil(v.min(axis=1) - _EPS), 0).astype(np.int64)
    v1 = np.minimum(np.floor(v.max(axis=1) + _EPS), n_lines - 1).astype(np.int64)
    nline = np.maximum(v1 - v0 + 1, 0)
    q = np.repeat(np.arange(len(quads)), nline)
    line = (np.arange(q.size) - np.repeat(np.cumsum(nline) - nline, nline) + v0[q]).astype(float)
    lo = np.full(q.size, -np.inf)
    hi = np.full(q.size, np.inf)
    blocked = np.zeros(q.size, bool)
    # column by column: numpy's reductions along a short axis are slow
    for k in range(4):
        qu, num = nu[q, k], c[q, k] - nv[q, k] * line
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = num / qu
        np.maximum(lo, np.where(qu > 0, bound, -np.inf), out=lo)
        np.minimum(hi, np.where(qu < 0, bound, np.inf), out=hi)
        blocked |= (qu == 0) & (num > 0)
    u0 = np.maximum(np.ceil(lo), 0)
    u1 = np.minimum(np.floor(hi), n_across - 1)
    count = np.where(blocked, 0, np.maximum(u1 - u0 + 1, 0)).astype(np.int64)
    idx = np.repeat(np.arange(q.size), count)
    u = np.arange(idx.size) - np.repeat(np.cumsum(count) - count, count) + u0[idx].astype(np.int64)
    return q[idx], line[idx].astype(np.int64), u


def _enumerate(quads: np.ndarray, shape) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pixel centre inside each convex quadrilateral: (quad index, row, col).

    Each quadrilateral is scanned along its thinner axis (a slab of a near-horizontal
    segment is tall and narrow: one column holds its whole run of rows), which keeps the
    number of scan lines near the number of segments rather than segments x band width.
    """
    height, width = shape
    ext = quads.max(axis=1) - quads.min(axis=1)
    by_col = ext[:, 0] < ext[:, 1]
    out_q, out_r, out_c = [], [], []
    for sel, swap in ((np.flatnonzero(~by_col), False), (np.flatnonzero(by_col), True)):
        if sel.size == 0:
            continue
        if swap:     # scan columns: u = row, v = column
            q, col, row = _spans(quads[sel][..., ::-1], width, height)
        else:        # scan rows: u = column, v = row
            q, row, col = _spans(quads[sel], height, width)
        out_q.append(sel[q])
        out_r.append(row)
        out_c.append(col)
    if not out_q:
        e = np.empty(0, np.int64)
        return e, e, e
    return np.concatenate(out_q), np.concatenate(out_r), np.concatenate(out_c)


def band_nearest(xy: np.ndarray, radius: float, shape, *, round_ends: bool = True) -> Nearest:
    """Exact nearest point on ``xy`` for every pixel centre within ``radius`` of it.

    Slabs end on the normals at the two end vertices; with ``round_ends`` the half-discs
    beyond them (whose nearest point is the end vertex) are added, giving the full band.

    Examples
    --------
    >>> import numpy as np
    >>> near = band_nearest(np.array([[0.0, 5.0], [9.0, 5.0]]), 1.5, (12, 10))
    >>> sorted(set(near.rows.tolist())), float(near.dist.max())
    ([4, 5, 6], 1.0)
    """
    line = Polyline(xy)
    quads, valid = _slabs(line, radius)
    # skip slabs wholly outside the image before enumerating
    lo, hi = quads.min(axis=1), quads.max(axis=1)
    seen = (hi[:, 0] >= -0.5) & (lo[:, 0] <= shape[1] - 0.5) & (hi[:, 1] >= -0.5) \
        & (lo[:, 1] <= shape[0] - 0.5)
    use = np.flatnonzero(valid & seen)
    q, rows, cols = _enumerate(quads[use], shape)
    seg = use[q]
    # inside a valid slab its own segment holds the nearest point; a centre on a shared
    # bisector is emitted by both slabs (they are widened by _EPS)
    dist, t = _point_segment(cols.astype(float), rows.astype(float), line.ax[seg],
                             line.ay[seg], line.dx[seg], line.dy[seg], line.len2[seg])
    parts = [(rows, cols, dist, seg, t)]
    if round_ends:
        r2, c2, s2 = _end_discs(line, radius, shape)
        d2, s2, t2 = line.measure(c2.astype(float), r2.astype(float), s2[:, None])
        parts.append((r2, c2, d2, s2, t2))
    bad = np.flatnonzero(~valid & seen)
    if bad.size:
        r2, c2 = _pixels_near(line, bad, radius, shape)
        d2, s2, t2 = nearest_on_polyline(np.c_[c2, r2].astype(float), line)
        parts.append((r2, c2, d2, s2, t2))
    rows, cols, dist, seg, t = (np.concatenate(a) for a in zip(*parts))
    keep = np.flatnonzero(dist < radius)
    keep = keep[_least_per_pixel(rows[keep] * shape[1] + cols[keep], dist[keep])]
    rows, cols, dist, seg, t = rows[keep], cols[keep], dist[keep], seg[keep], t[keep]
    tangent = np.stack([line.dx[seg], line.dy[seg]], -1) / line.lens[seg, None]
    return Nearest(rows=rows, cols=cols, dist=dist, seg=seg,
                   arc=line.cum[seg] + t * line.lens[seg], tangent=tangent)


def _least_per_pixel(flat: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Indices keeping one entry per pixel, the one with the least distance."""
    if flat.size == 0:
        return np.arange(0)
    base = flat.min()
    counts = np.bincount(flat - base)
    dup = counts[flat - base] > 1
    if not dup.any():
        return np.arange(flat.size)
    di = np.flatnonzero(dup)
    order = di[np.lexsort((dist[di], flat[di]))]
    first = np.concatenate([[True], np.diff(flat[order]) != 0])
    return np.sort(np.concatenate([np.flatnonzero(~dup), order[first]]))


def _end_discs(line: Polyline, radius: float, shape):
    """Pixels within ``radius`` of the two end vertices, with the end segment of each."""
    out = []
    for v, s in ((line.xy[0], 0), (line.xy[-1], line.nseg - 1)):
        r0 = max(int(np.ceil(v[1] - radius)), 0)
        r1 = min(int(np.floor(v[1] + radius)), shape[0] - 1)
        c0 = max(int(np.ceil(v[0] - radius)), 0)
        c1 = min(int(np.floor(v[0] + radius)), shape[1] - 1)
        if r1 < r0 or c1 < c0:
            continue
        rr, cc = np.mgrid[r0:r1 + 1, c0:c1 + 1]
        inside = np.hypot(cc - v[0], rr - v[1]) < radius
        out.append((rr[inside], cc[inside], np.full(int(inside.sum()), s)))
    if not out:
        e = np.empty(0, np.int64)
        return e, e, e
    return tuple(np.concatenate(a) for a in zip(*out))


def _pixels_near(line: Polyline, segs: np.ndarray, radius: float, shape):
    """Pixels whose centres may lie within ``radius`` of the given segments (bbox union)."""
    height, width = shape
    x0 = np.minimum(line.ax[segs], line.ax[segs] + line.dx[segs]) - radius
    x1 = np.maximum(line.ax[segs], line.ax[segs] + line.dx[segs]) + radius
    y0 = np.minimum(line.ay[segs], line.ay[segs] + line.dy[segs]) - radius
    y1 = np.maximum(line.ay[segs], line.ay[segs] + line.dy[segs]) + radius
    r0 = np.clip(np.ceil(y0), 0, height).astype(int)
    r1 = np.clip(np.floor(y1) + 1, 0, height).astype(int)
    c0 = np.clip(np.ceil(x0), 0, width).astype(int)
    c1 = np.clip(np.floor(x1) + 1, 0, width).astype(int)
    R0, C0 = r0.min(), c0.min()
    mask = np.zeros((max(r1.max() - R0, 0), max(c1.max() - C0, 0)), bool)
    for a, b, c, d in zip(r0 - R0, r1 - R0, c0 - C0, c1 - C0):
        mask[a:b, c:d] = True
    rows, cols = np.nonzero(mask)
    return rows + R0, cols + C0


def nearest_on_polyline(points: np.ndarray, line: Polyline):
    """Exact nearest segment for arbitrary points, by k-d tree: (dist, seg, foot t).

    The tree holds the vertices of a densified copy (segments <= MAX_SEGMENT_PX; the curve
    is the same). Why the k-nearest-vertex proposal is exact when accepted: let the true
    nearest point q lie on segment S at distance d <= d_found. If q is inside S, p - q is
    normal to S, so S's endpoint nearer q is within sqrt(d^2 + h^2 / 4) of p (h the longest
    segment); if q is an endpoint it is within d. So if the k-th nearest vertex is farther
    than ``sqrt(d_found^2 + h^2 / 4)``, that endpoint is among the k and S was measured.
    Points that fail are re-proposed with more neighbours, then measured against all.
    """
    dense = densify(line.xy, min(MAX_SEGMENT_PX, float(line.lens.max())))
    dl = Polyline(dense)
    # map dense segments back to the original ones (and their foot parameter)
    owner = np.searchsorted(line.cum, 0.5 * (dl.cum[:-1] + dl.cum[1:])) - 1
    h2 = float(dl.lens.max()) ** 2 / 4.0
    tree = cKDTree(dense)
    n = len(points)
    best_d, best_s, best_t = np.full(n, np.inf), np.zeros(n, np.intp), np.zeros(n)
    px, py = points[:, 0], points[:, 1]
    todo = np.arange(n)
    for k in (_K_FIRST, _K_SECOND):
        if todo.size == 0:
            break
        k = min(k, len(dense))
        dv, iv = tree.query(points[todo], k=k)
        dv, iv = dv.reshape(len(todo), k), iv.reshape(len(todo), k)
        cand = np.concatenate([iv - 1, iv], axis=1).clip(0, dl.nseg - 1)
        best_d[todo], best_s[todo], best_t[todo] = dl.measure(px[todo], py[todo], cand)
        if k == len(dense):           # every vertex was proposed: exact by exhaustion
            todo = todo[:0]
            break
        todo = todo[~(dv[:, -1] ** 2 > best_d[todo] ** 2 + h2 + 1e-9)]
    all_segs = np.arange(dl.nseg)
    for chunk in np.array_split(todo, todo.size * dl.nseg // 2_000_000 + 1):
        if chunk.size:
            cand = np.broadcast_to(all_segs, (chunk.size, dl.nseg))
            best_d[chunk], best_s[chunk], best_t[chunk] = dl.measure(px[chunk], py[chunk], cand)
    # back to the original segment and its foot parameter
    arc = dl.cum[best_s] + best_t * dl.lens[best_s]
    seg = owner[best_s]
    t = np.clip((arc - line.cum[seg]) / line.lens[seg], 0.0, 1.0)
    return best_d, seg, t
