"""The order of a sheet's pixels: a Zhang-Suen skeleton of its mask and the longest
foot-to-foot path through it.

Only the order comes from here (which pixel follows which, where the feet are); positions
are refined from the intensity profile in :mod:`foldvision.centerline`. Loose fibres and
dust only ever make side branches or separate specks, never the longest path between two
feet, which is why they do not become branches of the centreline.
"""
from __future__ import annotations

import sys

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

# Zhang-Suen, vectorised with a neighbourhood code and lookup tables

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


_NEIGHBOURS = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))  # P2..P9
#: the 8 neighbours in row-major order, and the step to each
_DY = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
_DX = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
_STEP = np.hypot(_DY, _DX)


#: multiplying eight 0/1 bytes (one little-endian uint64) by this gathers byte k into bit
#: 56 + k (no two products share a bit of the top byte, and nothing carries into it)
_PACK = np.uint64(0x0102040810204080)
_WEIGHTS = (1 << np.arange(8)).astype(np.int32)


def _codes(nb: np.ndarray) -> np.ndarray:
    """Neighbourhood codes of 0/1 uint8 rows (n, 8): bit i of a code is column i."""
    if sys.byteorder == "little":
        return ((np.ascontiguousarray(nb).view(np.uint64)[:, 0] * _PACK) >> np.uint64(56)).astype(np.intp)
    return nb.astype(np.int32) @ _WEIGHTS


def thin(mask: np.ndarray, max_iter: int = 200) -> np.ndarray:
    """Zhang-Suen skeleton of a boolean mask (see :func:`thin_pixels`)."""
    return thin_pixels(mask, max_iter)[0].copy()


def thin_pixels(mask: np.ndarray, max_iter: int = 200):
    """Zhang-Suen skeleton of a boolean mask, with its pixels' rows and columns in
    row-major order (np.nonzero's), which the path search needs: the thinning's own
    pixel list, instead of a scan of the box (np.nonzero on a 2-D image costs ~7 times a
    flat scan of a boolean view, measured 300 against 43 us on a 180 x 485 box).

    Works on the list of set pixels only (each sub-iteration gathers their eight
    neighbours from the flat padded image), so its cost follows the sheet's area, not its
    bounding box's: a thin sheet's loop fills a few percent of its box.
    """
    img = np.pad(np.asarray(mask, bool).astype(np.uint8), 1)
    w = img.shape[1]
    flat = img.ravel()
    offs = np.array([dy * w + dx for dy, dx in _NEIGHBOURS])
    idx = np.flatnonzero(flat.view(bool))    # (a boolean view: ~5 times faster than uint8)
    for _ in range(max_iter):
        changed = False
        for table in (_T1, _T2):
            code = _codes(flat[idx[:, None] + offs[None, :]])
            kill = table[code]
            if kill.any():
                flat[idx[kill]] = 0          # all decided on the codes before any removal
                idx = idx[~kill]
                changed = True
        if not changed:
            break
    rows, cols = np.divmod(idx, w)
    return img[1:-1, 1:-1].view(bool), rows - 1, cols - 1


def skeleton_path(skel: np.ndarray, feet_score: np.ndarray, *, pixels=None,
                  _opened: bool = False) -> np.ndarray | None:
    """Longest geodesic path between skeleton end points, preferring ends near the layer.

    ``feet_score`` is a per-pixel value (height above the table): an image, or anything
    that ``feet_score[rows, cols]`` reads at index arrays (it is read only at the end
    points, and at the pixels of a ring); candidate ends are the skeleton's end points in
    the lowest band of heights. ``pixels``: the skeleton's rows
    and columns in row-major order, when known (:func:`thin_pixels`).
    """
    if pixels is None:
        ys, xs = np.divmod(np.flatnonzero(np.asarray(skel, bool).ravel()), skel.shape[1])
    else:
        ys, xs = pixels
    n = ys.size
    if n < 10:
        return None
    # the 8-neighbour graph straight in CSR form: neighbours in row-major order are the
    # rows' sorted column indices (what coo -> csr built, at a fraction of its overhead)
    h, wd = skel.shape
    # (int32 indices, as csgraph wants them: no conversion copies in csr_matrix or dijkstra)
    # (flat positions in the padded box: one gather, not a 2-D fancy index)
    index = np.full((h + 2) * (wd + 2), -1, np.int32)
    pos = (ys + 1) * (wd + 2) + (xs + 1)
    index[pos] = np.arange(n, dtype=np.int32)
    nbr = index[pos[:, None] + (_DY * (wd + 2) + _DX)[None, :]]                      # (n, 8)
    has = nbr >= 0
    degree = has.sum(axis=1)
    indptr = np.zeros(n + 1, np.int32)
    np.cumsum(degree, out=indptr[1:])
    # the edges in row-major order by their flat positions: (n, 8) boolean indexing costs
    # ~5 times a flat scan and a take (measured 2 x 122 us against 19 + 8 + 12 us)
    edge = np.flatnonzero(has)
    graph = csr_matrix((_STEP[edge & 7], nbr.ravel()[edge], indptr), shape=(n, n))
    ends = np.flatnonzero(degree == 1)
    if ends.size < 2:
        # no two ends: the mask closed into a ring (a tip whose mask merged with the layer's
        # or the rising sheet's). Shortest paths between points of a ring take its short
        # arc, so the ring is cut open at its lowest pixel, where it closed, and the path
        # runs the long way round between the two new ends
        if _opened:
            return None
        k = int(np.argmin(feet_score[ys, xs]))
        cut = skel.copy()
        cut[max(0, ys[k] - 1): ys[k] + 2, max(0, xs[k] - 1): xs[k] + 2] = False
        return skeleton_path(cut, feet_score, _opened=True)
    heights = feet_score[ys[ends], xs[ends]]
    low = ends[heights <= np.min(heights) + max(3.0, 0.15 * (np.max(heights) - np.min(heights)))]
    cand = low if low.size >= 2 else ends
    # the two candidate feet farthest apart along the skeleton, by a double sweep: the
    # skeleton is a tree (up to the odd pinhole), and in a tree the candidate farthest
    # from any candidate is an end of the farthest pair. Three Dijkstra runs instead of
    # one per candidate (a thin sheet's noisy feet give 15-25 of them)
    d0 = dijkstra(graph, indices=int(cand[0]))[cand]
    d0[~np.isfinite(d0)] = -1
    a = int(cand[int(np.argmax(d0))])
    da, pa = dijkstra(graph, indices=a, return_predecessors=True)
    far = da[cand]
    far[~np.isfinite(far)] = -1
    if far.max() <= 0:
        return None
    b = int(cand[int(np.argmax(far))])
    db, pb = dijkstra(graph, indices=b, return_predecessors=True)
    # walked from the end whose run gives the pair's (floating) distance first, as the
    # scan of all candidates' runs did: the same pixels where the skeleton has ties
    if db[a] > da[b] or (db[a] == da[b] and b < a):
        a, b, pa = b, a, pb
    back = pa.tolist()               # walked in Python on a list: numpy scalars are slow
    path = [b]
    node = b
    while node != a:
        node = back[node]
        if node < 0:
            return None
        path.append(node)
    path = np.array(path[::-1])
    return np.stack([xs[path], ys[path]], 1).astype(float)
