"""A band's edges in the frame: sub-pixel half-level crossings between the sheet and the
background, read across the table (columns) or across the edge (normals).

Shared by :mod:`foldvision.band_onset` (the lift-off from the upper edge) and
:mod:`foldvision.band_tip` (the end from the upper edge and the end face). Everything is
read in the frame itself, signed so that the sheet is brighter than its background; the
half level is half-way between the band's level and the background's next to the edge,
which puts a straight blurred edge exactly on the crossing whatever its angle.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .kernels import Table

#: the column tracker stops where the edge is steeper than this (radians): beyond it a
#: column crosses the edge so obliquely that its crossing carries little
BAND_THETA = 1.15
#: the tracker's tolerance for the edge rising towards the contact (px; noise on a single
#: crossing is ~0.1 px) and the columns it drops before such a rise (where a fibre lying on
#: the edge starts to lift the crossing)
RISE_TOL_PX = 0.75
FIBRE_BACKOFF_COLUMNS = 6


def median(a: np.ndarray):
    """``np.median`` of a 1-D array, the same number (the same order statistics; the middle
    two's mean as (a + b) / 2 in the array's precision; NaN where any value is NaN), without
    its generic set-up: ~5 us where it took ~15 us, on the few to a few hundred values the
    band readers and fits take medians of, a dozen and more a frame."""
    a = np.asarray(a)
    n = a.size
    if n == 0:
        return np.nan
    h = n // 2
    part = np.partition(a, [h - 1, h, n - 1] if n % 2 == 0 else [h, n - 1])
    if np.isnan(part[-1]):             # (NaN sorts last)
        return np.nan
    return part[h] if n % 2 else (part[h - 1] + part[h]) / 2


def _finite_median(a: np.ndarray):
    """``np.nanmedian`` of a 1-D array (the median of its non-NaN values; NaN where there
    are none, without the warning), by :func:`median`."""
    a = np.asarray(a)
    return median(a[~np.isnan(a)])


def _median3(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The middle of three arrays, elementwise: ``np.median(np.stack([a, b, c], 1), axis=1)``
    (an odd count's median is its middle value itself, no arithmetic), NaN wherever one is
    NaN (np.minimum and np.maximum carry it), without the partition's per-call set-up."""
    return np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))


def gradient_1d(f: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``np.gradient(f, x)`` of a 1-D ``f`` at coordinates ``x`` (first-order ends), the same
    arithmetic in the same order (bit for bit), without its generic n-D set-up (~2/3 of its
    cost on the few hundred edge points of a band fit; the band readers take a few a frame)."""
    dx = np.diff(x)
    out = np.empty_like(f)
    if (dx == dx[0]).all():
        d = dx[0]
        out[1:-1] = (f[2:] - f[:-2]) / (2.0 * d)
        out[0] = (f[1] - f[0]) / d
        out[-1] = (f[-1] - f[-2]) / d
        return out
    dx1, dx2 = dx[:-1], dx[1:]
    a = -dx2 / (dx1 * (dx1 + dx2))
    b = (dx2 - dx1) / (dx1 * dx2)
    c = dx1 / (dx2 * (dx1 + dx2))
    out[1:-1] = a * f[:-2] + b * f[1:-1] + c * f[2:]
    out[0] = (f[1] - f[0]) / dx[0]
    out[-1] = (f[-1] - f[-2]) / dx[-1]
    return out


def _image_points(table: Table, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Image x, y of points at position u along the table line and height v above it."""
    c = 1.0 / np.hypot(1.0, table.slope)
    # each array built in place: the tracker's (columns x heights) grids reach 100-200 kB,
    # where every freed temporary is handed back to the system (see _along)
    x = np.add(u, np.multiply(v, table.slope))
    x *= c
    y = np.subtract(np.multiply(u, table.slope), v)
    y *= c
    y += table.row0
    return x, y


def _first_crossings(p: np.ndarray, offs: np.ndarray, level: float, i: int, step: int) -> np.ndarray:
    """Sub-pixel offset, for each row of profiles ``p``, where the row first falls below
    ``level`` walking from sample ``i`` by ``step`` (+1 up, -1 down); NaN where it never
    does inside the profile (or the first sample below is outside the frame). One array
    pass over all rows: a Python walk per row cost ~20 ms a call on a 40 px band."""
    run = p[:, i + step::step] if step > 0 else p[:, i + step::-1] if i + step >= 0 else p[:, :0]
    o = offs[i + step::step] if step > 0 else offs[i + step::-1] if i + step >= 0 else offs[:0]
    out = np.full(len(p), np.nan)
    if run.shape[1] == 0:
        return out
    below = ~(run >= level)                     # NaN (outside the frame) counts as below
    has = below.any(axis=1)
    k = np.argmax(below, axis=1)                # first sample below the level
    rows = np.flatnonzero(has)
    kk = k[rows]
    pj = np.where(kk > 0, run[rows, np.maximum(kk - 1, 0)], p[rows, i])
    oj = np.where(kk > 0, o[np.maximum(kk - 1, 0)], offs[i])
    pk, ok = run[rows, kk], o[kk]
    out[rows] = oj + (pj - level) / (pj - pk) * (ok - oj)   # NaN where pk is outside the frame
    return out


@dataclass(frozen=True)
class SignedFrame:
    """The frame signed so that the sheet is brighter than its background, without a copy:
    :func:`sample` reads the frame and flips the samples' sign. Bit for bit what sampling a
    negated copy gives (the bilinear weights are the same and IEEE rounding is symmetric),
    without writing a frame-sized array twice a frame (0.75 ms each at 1280 x 1024)."""

    gray: np.ndarray       # float32, C-contiguous
    sign: float            # +1 or -1


def signed_image(gray: np.ndarray, table: Table) -> SignedFrame:
    """The frame as float32, signed so that the sheet is brighter than its background."""
    return SignedFrame(np.ascontiguousarray(gray, np.float32), float(np.sign(table.polarity) or 1.0))


def upper_normals(xy: np.ndarray, table: Table, start: int = 0, stop: int | None = None) -> np.ndarray:
    """Unit normals of an ordered trace, each on the side away from the table (the upper
    edge's side: near either contact the sheet runs at under 90 deg to the table); of the
    points ``start:stop`` only, the same numbers as the whole trace's (the differences
    there read one point either side)."""
    xy = np.asarray(xy, float)
    n = len(xy)
    stop = n if stop is None else min(stop, n)
    lo, hi = max(start - 1, 0), min(stop + 1, n)
    d = np.gradient(xy[lo:hi], axis=0)[start - lo:stop - lo]
    nrm = np.stack([-d[:, 1], d[:, 0]], 1) / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
    up = np.array([table.slope, -1.0]) / np.hypot(1.0, table.slope)
    nrm[nrm @ up < 0] *= -1
    return nrm


def grid_crossings(xy: np.ndarray, nrm: np.ndarray, every: int = 1, *, also_every: int | None = None):
    """Where the polyline ``xy`` crosses the frame's pixel columns and rows (x or y a
    multiple of ``every``), with the normals ``nrm`` interpolated there (unit length), in
    the trace's order. With ``also_every`` (a multiple of ``every``), a third array: which
    of them lie on a multiple of that too (the sparser grid's crossings, without a second
    pass).

    Why: the band's level and width are medians over profiles read at trace points. At
    the trace's own points every sub-pixel detail of the trace (where its first point
    lies, its spacing) moves every profile, and each then reads other pixel noise: the
    median moves by noise, and the contacts with it. The curve's crossings of the pixel
    grid depend only on the curve: a trace shifted along itself, resampled or cut short by
    a point reads the same profiles (shifted across, the same lines, moved along
    themselves)."""
    xy = np.asarray(xy, float)
    if len(xy) < 2:
        return (xy[:0], nrm[:0]) if also_every is None else (xy[:0], nrm[:0], np.zeros(0, bool))
    a, b = xy[:-1] / every, xy[1:] / every          # (segments, x and y)
    # the multiples k in (lo, hi] of each segment (its far end belongs to it, not the next)
    k0 = np.floor(np.minimum(a, b)) + 1.0
    cnt = np.floor(np.maximum(a, b)) - k0 + 1.0
    flat = np.flatnonzero(cnt > 0)
    reps = cnt.ravel()[flat].astype(int)
    if reps.size and reps.max() > 1:               # (a segment longer than the grid's step)
        flat = np.repeat(flat, reps)
        k = k0.ravel()[flat] + (np.arange(flat.size) - np.repeat(np.cumsum(reps) - reps, reps))
    else:
        k = k0.ravel()[flat]
    i = flat // 2
    av, bv = a.ravel()[flat], b.ravel()[flat]
    f = (k - av) / (bv - av)
    order = np.argsort(i + f, kind="stable")       # along the trace
    i, f = i[order], f[order][:, None]
    pts = xy[i] + f * (xy[i + 1] - xy[i])
    n = nrm[i] + f * (nrm[i + 1] - nrm[i])
    n /= np.maximum(np.hypot(n[:, 0], n[:, 1]), 1e-12)[:, None]
    if also_every is None:
        return pts, n
    return pts, n, (k[order] * every) % also_every == 0


def _along(start: np.ndarray, direction: np.ndarray, offs: np.ndarray) -> np.ndarray:
    """start[:, None] + offs[None, :] * direction[:, None], in place in one array: a freed
    temporary of this size (100-200 kB, past malloc's mmap threshold) is handed back to the
    system and faulted in again for the next one, which cost ~4x the arithmetic."""
    out = np.multiply(offs[None, :], direction[:, None])
    out += start[:, None]
    return out


def band_width(img, xy: np.ndarray, nrm: np.ndarray, level: float, reach: float,
               inner_reach: float | None = None) -> float:
    """The band's thickness (px): median distance between its two half-level crossings
    along the normals at the trace points ``xy``, where both edges face the background.
    The substrate reads the thickness from the flat layer, whose lower edge can vanish on
    a table of the sheet's own shade (a 40 px dark band on a dark table read as 26 px).

    The profiles run +- ``reach`` px on a 0.25 px grid. With ``inner_reach`` they are read
    over that shorter span first, and over the whole one only where a walk leaves it:
    the same crossings (the same samples, walked the same way) from half the samples
    when the band is about as thick as expected."""
    offs = np.arange(-reach, reach + 1e-9, 0.25)
    mid = len(offs) // 2
    k = mid if inner_reach is None else min(mid, int(np.ceil(inner_reach / 0.25)) + 1)
    part = offs[mid - k:mid + k + 1]
    p = sample_xy(img, _along(xy[:, 0], nrm[:, 0], part), _along(xy[:, 1], nrm[:, 1], part))
    inside = p[:, k] >= level
    p = p[inside]
    up, down = _first_crossings(p, part, level, k, +1), _first_crossings(p, part, level, k, -1)
    again = np.flatnonzero(np.isnan(up) | np.isnan(down))
    if k < mid and again.size:
        rows = np.flatnonzero(inside)[again]
        q = sample_xy(img, _along(xy[rows, 0], nrm[rows, 0], offs), _along(xy[rows, 1], nrm[rows, 1], offs))
        up[again] = _first_crossings(q, offs, level, mid, +1)
        down[again] = _first_crossings(q, offs, level, mid, -1)
    widths = up - down
    widths = widths[np.isfinite(widths)]
    return float(median(widths)) if len(widths) >= 5 else float("nan")


def sample(img, pts: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``img`` (an array or a :class:`SignedFrame`) at image points
    (..., 2) x, y; NaN outside the frame."""
    pts = np.asarray(pts)
    return sample_xy(img, pts[..., 0], pts[..., 1])


def sample_xy(img, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """:func:`sample` at image points given as arrays ``x`` and ``y`` of one shape. A 1- or
    2-D shape is remap's map as it stands (no stacking, casting and padding of a copy);
    others are laid out in rows of 512 (remap's maps must stay under 32767 rows)."""
    shape = np.shape(x)
    mx, my = np.asarray(x, np.float32), np.asarray(y, np.float32)
    if mx.ndim == 1 and 0 < mx.size < 32767:
        mx, my = mx.reshape(1, -1), my.reshape(1, -1)
    elif not (mx.ndim == 2 and 0 < max(shape) < 32767 and min(shape) > 0):
        n, w = mx.size, 512
        rows = max(-(-n // w), 1)
        fx, fy = np.zeros(rows * w, np.float32), np.zeros(rows * w, np.float32)
        fx[:n], fy[:n] = mx.ravel(), my.ravel()
        mx, my = fx.reshape(rows, w), fy.reshape(rows, w)
    src = img.gray if isinstance(img, SignedFrame) else img
    out = cv2.remap(src, np.ascontiguousarray(mx), np.ascontiguousarray(my), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
    if isinstance(img, SignedFrame) and img.sign < 0:
        np.negative(out, out=out)
    return out.ravel()[:np.size(x)].reshape(shape)


def band_level(img: np.ndarray, xy: np.ndarray, nrm: np.ndarray, reach: float) -> float:
    """Half-way between the band's level (at the trace points ``xy``) and the background's,
    ``reach`` px off the trace along ``nrm`` (the upper edge's side); NaN when the band does
    not stand out. Both are read next to the edge they serve, so slow illumination
    gradients along the frame cancel."""
    n = nrm
    # (the median of the samples inside the frame: np.nanmedian's number, which on a few
    # hundred samples goes through a masked array at ~0.2 ms a call)
    plateau = float(_finite_median(sample(img, xy)))
    background = float(_finite_median(sample(img, xy + reach * n)))
    return 0.5 * (plateau + background) if plateau > background else float("nan")


#: columns the tracker samples at once (one remap over all of them), and the height step of
#: its samples (px)
TRACK_CHUNK_COLUMNS = 32
TRACK_DV = 0.25


def _edge_crossings(img: np.ndarray, table: Table, u_cols: np.ndarray, v_lo: float, v_hi: float,
                    level: float) -> list[list[float]]:
    """For each column at ``u_cols`` (across the table line), the sub-pixel heights between
    ``v_lo`` and ``v_hi`` where the signed frame falls from band (>= ``level``, below) to
    background (above) (:func:`_column_crossings`, as a list per column)."""
    e, b = _column_crossings(img, table, u_cols, v_lo, v_hi, level)
    return [e[b[k]:b[k + 1]] for k in range(len(u_cols))]


def _column_crossings(img: np.ndarray, table: Table, u_cols: np.ndarray, v_lo: float, v_hi: float,
                      level: float) -> tuple[list[float], list[int]]:
    """For each column at ``u_cols`` (across the table line), the sub-pixel heights between
    ``v_lo`` and ``v_hi`` where the signed frame falls from band (>= ``level``, below) to
    background (above): one bilinear remap over all the columns' samples. Returned as all
    the crossings (columns in turn, heights rising) and each column's start in them (and
    the end's): column k's are ``e[b[k]:b[k + 1]]``, sliced only for the columns a walk
    reaches (it often stops or resamples within a chunk)."""
    # on a fixed grid of heights (multiples of TRACK_DV), not one from v_lo, which follows
    # the course: a column's crossing is then the same number whichever chunk reads it
    # (the linear interpolation between samples moves with their offsets by ~0.01 px,
    # enough to flip the tracker's flat-run and rise tests on a borderline column)
    v_lo = np.floor(v_lo / TRACK_DV) * TRACK_DV
    heights = v_lo + TRACK_DV * np.arange(int(np.ceil((v_hi - v_lo) / TRACK_DV)) + 1)
    x, y = _image_points(table, u_cols[:, None], heights[None, :])
    p = sample_xy(img, x, y)                                     # (columns, heights)
    # flat indices (np.nonzero's 2-D form cost as much as the remap)
    f = np.flatnonzero((p[:, :-1] >= level) & (p[:, 1:] < level))
    ci, hj = np.divmod(f, heights.size - 1)
    pf = p.ravel()
    a, b = pf[f + ci], pf[f + ci + 1]                            # p[ci, hj], p[ci, hj + 1]
    e = heights[hj] + (a - level) / (a - b) * TRACK_DV
    return e.tolist(), np.searchsorted(ci, np.arange(len(u_cols) + 1)).tolist()


def track_upper_edge(img: np.ndarray, table: Table, u_start: float, v_start: float, direction: int, *,
                     level: float, flat_columns: int, max_columns: int = 2000,
                     towards_rise: bool = False, chunk_columns: int = TRACK_CHUNK_COLUMNS
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The band's upper edge, column by column (columns across the table line, 1 px apart),
    from a point near it on the rising sheet (``u_start``, ``v_start``) towards the flat
    layer (``-direction``), until ``flat_columns`` columns of flat layer are read, the edge
    jumps off its course (the end's band or a speck merging with the layer), or it is lost.

    In each column the edge is the crossing from band (below) to background (above) nearest
    the course extrapolated from the previous columns, within 4 + 3 |step| px of it: a
    column near a steep part runs inside the band for many pixels, and can meet other parts
    of the loop higher up. ``img``: the frame, signed so that the sheet is brighter (sheet >
    ``level`` > the background above it); the table under the layer does not enter.
    Returns u and the edge's height above the table line. Each crossing is the profile's
    half-level crossing, exact for a straight blurred edge whatever its angle to the column
    (the point-spread function is symmetric).

    The columns' profiles are sampled TRACK_CHUNK_COLUMNS at a time over a height range
    that holds every window the course can reach in them (resampled from the column where
    it would leave it); only the choice of crossing walks column by column. (One remap per
    column cost ~11-13 ms a call on a 40 px band, most of the band contacts' time.)

    ``towards_rise``: start on the flat layer instead and walk towards ``+direction``, up
    the rise, until the edge is steeper than BAND_THETA (for a band whose trace starts past
    90 deg, with no rising upper edge next to it to start from).

    ``chunk_columns``: the columns sampled at once; a walk expected to be short up a steep
    edge takes fewer (each chunk's height range grows with the edge's step times its width)."""
    max_step = float(np.tan(BAND_THETA + 0.05))
    move = direction if towards_rise else -direction
    us: list[float] = []
    es: list[float] = []
    u, pred, step = float(u_start), float(v_start), 0.0
    lowest = np.inf
    flat_run, flat_level = 0, np.nan
    cands, bounds, k, n_cands, lo, hi = [], [], chunk_columns, 0, 0.0, 0.0
    n = 0                                     # (len(es), kept by hand: the loop is per column)
    for _ in range(max_columns):
        a_step = abs(step)
        half = 4.0 + 3.0 * a_step if n else 12.0
        if k >= n_cands or pred - half < lo or pred + half > hi:
            reach = half + chunk_columns * (a_step + TRACK_DV) + 4.0
            lo, hi = pred - reach, pred + reach
            cols = u + move * np.arange(chunk_columns, dtype=float)
            (cands, bounds), k = _column_crossings(img, table, cols, lo, hi, level), 0
            n_cands = chunk_columns
        col = cands[bounds[k]:bounds[k + 1]]
        k += 1
        # the crossing nearest the course (the first of equals), if it is within half of it
        if len(col) == 1:
            e = col[0]
        elif col:
            e = min(col, key=lambda c: abs(c - pred))
        else:
            break
        off = abs(e - pred)
        if off > half:
            break
        if n >= 3 and off > 1.5 + 0.5 * a_step:
            break          # off the edge's own course: another band joins this column
        if towards_rise:
            us.append(u)
            es.append(e)
            n += 1
            step = (es[-1] - es[max(0, n - 4)]) / max(min(n - 1, 3), 1)
            pred = e + (es[-1] - es[-2] if n >= 2 else 0.0)
            if step > max_step:
                break
            u += direction
            continue
        if n and e > lowest + RISE_TOL_PX:
            # towards the contact the edge only ever descends (the sheet's height is
            # monotone below theta = 90 deg): a rise is a fibre or a speck lying on it;
            # the columns where it began to lift the crossing are dropped as well
            j0 = int(np.argmin(es))
            back = max(0, j0 - FIBRE_BACKOFF_COLUMNS)
            return np.asarray(us[:back]), np.asarray(es[:back])
        step = e - es[-1] if n else 0.0
        us.append(u)
        es.append(e)
        n += 1
        if e < lowest:
            lowest = e
        pred = e + step
        # the flat layer: the edge stays within a pixel of its running level
        if abs(e - flat_level) < 1.0:              # (False while flat_level is NaN)
            flat_run += 1
        else:
            flat_run, flat_level = 0, e
        if flat_run >= flat_columns:
            break
        u -= direction
    return np.asarray(us), np.asarray(es)


def follow_edge(img: np.ndarray, start: np.ndarray, tangent: np.ndarray, level: float, *,
                stop: np.ndarray, max_steps: int, step: float = 1.0, stop_offset: float = 0.0,
                reach: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """Follow an edge across the frame from ``start`` (image x, y, on the edge) along
    ``tangent``: each step goes ``step`` px ahead and moves onto the half-level crossing
    nearest along the normal, the tangent turning with the last steps. Works at any angle
    (a column tracker cannot pass 90 deg). Stops when the point ``stop_offset`` px inside
    the band (against the normal: the centreline, for h) comes within 1.5 ``step`` of
    ``stop``, or when the crossing is lost. Returns the edge points and, at each, the unit normal that points to
    the background."""
    offs = np.arange(-reach, reach + 1e-9, 0.25)
    p = np.asarray(start, float)
    tvec = np.asarray(tangent, float) / np.hypot(*tangent)
    n = np.array([-tvec[1], tvec[0]])
    # the background's side: where the signed frame falls below the half level
    side = sample(img, np.stack([p + 2.0 * n, p - 2.0 * n]))
    if not side[0] < side[1]:
        n = -n
    sgn = float(np.sign(n[0] * -tvec[1] + n[1] * tvec[0])) or 1.0   # n = sgn * (tvec turned left)
    pts, nrms = [p.copy()], [n.copy()]
    for _ in range(max_steps):
        q = p + step * tvec
        prof = sample(img, q[None, :] + offs[:, None] * n[None, :])
        k = np.flatnonzero((prof[:-1] >= level) & (prof[1:] < level))   # band -> background along n
        if k.size == 0:
            break
        j = int(k[np.argmin(np.abs(offs[k]))])
        o = offs[j] + (prof[j] - level) / (prof[j] - prof[j + 1]) * (offs[1] - offs[0])
        q = q + o * n
        pts.append(q)
        back = pts[max(0, len(pts) - 4)]
        if np.hypot(*(q - back)) > 1e-6:
            tvec = (q - back) / np.hypot(*(q - back))
        n = sgn * np.array([-tvec[1], tvec[0]])
        nrms.append(n.copy())
        p = q
        if np.hypot(*(p - stop_offset * n - stop)) < 1.5 * step:
            break
    return np.asarray(pts), np.asarray(nrms)


#: columns over which a tracked edge's local half level is smoothed (a running median):
#: a soft shadow or a lighting gradient changes the light over tens to hundreds of pixels,
#: while the level of one column, read from a few samples, carries their noise
LOCAL_LEVEL_COLUMNS = 15


def local_levels(img, table: Table, u: np.ndarray, v: np.ndarray, h: float, blur: float) -> np.ndarray:
    """The half level next to each column of a tracked upper edge (``u``, heights ``v``):
    half-way between the band's plateau, read h along the edge's inward normal (the band's
    middle, inside it up to a square end face's corner, where a column would leave the
    band through the face), and the background 3 blur sigmas + 2 px out along the outward
    normal, each the median of three samples a pixel apart along the normal, then a running
    median over LOCAL_LEVEL_COLUMNS. Why: the edge is the half-level crossing, exact only
    at the level half-way between the light on both sides of it where it is read; under
    uneven light (a shadow's penumbra, a gradient, vignetting) one level for the whole edge
    moves each crossing by ~2.5 blur sigmas times the level's error in units of the
    contrast."""
    return smoothed_levels(column_levels(img, table, u, v, h, blur))


def column_levels(img, table: Table, u: np.ndarray, v: np.ndarray, h: float, blur: float) -> np.ndarray:
    """Each column's own half level, before :func:`local_levels`'s running median (its
    scatter is the levels' noise; NaN for every column when fewer than 3)."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    n = u.size
    if n < 3:
        return np.full(n, np.nan)
    order = np.argsort(u)
    slope = np.empty(n)
    slope[order] = gradient_1d(v[order], u[order])
    norm = np.hypot(1.0, slope)
    nu, nv = -slope / norm, 1.0 / norm                 # the outward normal (away from the band)
    spread = float(np.clip(h - 3.0 * blur - 1.0, 0.0, 1.0))
    d = 3.0 * blur + 2.0
    offs = np.array([-h - spread, -h, -h + spread, d, d + 1.0, d + 2.0])
    x, y = _image_points(table, u[:, None] + offs[None, :] * nu[:, None], v[:, None] + offs[None, :] * nv[:, None])
    p = sample_xy(img, x, y)
    return 0.5 * (_median3(p[:, 0], p[:, 1], p[:, 2]) + _median3(p[:, 3], p[:, 4], p[:, 5]))


def smoothed_levels(lev: np.ndarray) -> np.ndarray:
    """The running median over LOCAL_LEVEL_COLUMNS of per-column levels (column order)."""
    n = lev.size
    if n < 3:
        return lev
    w = min(LOCAL_LEVEL_COLUMNS, n - (1 - n % 2))         # (odd)
    half = w // 2
    padded = np.pad(lev, half, mode="edge")
    win = np.lib.stride_tricks.sliding_window_view(padded, w)
    # (where no sample fell outside the frame the middle order statistic of each window,
    # np.median's number for an odd count without its wrapper; nanmedian cost ~0.5 ms a call)
    if np.isnan(lev).any():
        return np.nanmedian(win, axis=1)
    return np.partition(win, half, axis=1)[:, half]


def recross(img, table: Table, u: np.ndarray, v: np.ndarray, levels: np.ndarray, reach: float = 3.0) -> np.ndarray:
    """Each column's band -> background crossing (falling upwards through ``levels``, per
    column) nearest its former height ``v``, within ``reach`` px; the former height where
    none is found (or the level is NaN)."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    offs = np.arange(-reach, reach + 1e-9, TRACK_DV)
    hts = np.floor(v / TRACK_DV)[:, None] * TRACK_DV + offs[None, :]
    x, y = _image_points(table, np.repeat(u[:, None], offs.size, 1), hts)
    p = sample_xy(img, x, y)
    L = np.asarray(levels, float)[:, None]
    cross = (p[:, :-1] >= L) & (p[:, 1:] < L)
    a, b = p[:, :-1], p[:, 1:]
    with np.errstate(invalid="ignore", divide="ignore"):
        e = hts[:, :-1] + (a - L) / (a - b) * TRACK_DV
    dist = np.where(cross, np.abs(e - v[:, None]), np.inf)
    j = np.argmin(dist, axis=1)
    rows = np.arange(u.size)
    out = np.where(np.isfinite(dist[rows, j]), e[rows, j], v)
    return out
