"""A band's edges in the frame: sub-pixel half-level crossings between the sheet and the
background, read across the table (columns) or across the edge (normals).

Shared by :mod:`foldvision.band_onset` (the lift-off from the upper edge) and
:mod:`foldvision.band_tip` (the end from the upper edge and the end face). Everything is
read in the frame itself, signed so that the sheet is brighter than its background; the
half level is half-way between the band's level and the background's next to the edge,
which puts a straight blurred edge exactly on the crossing whatever its angle.
"""
from __future__ import annotations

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


def _image_points(table: Table, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Image x, y of points at position u along the table line and height v above it."""
    c = 1.0 / np.hypot(1.0, table.slope)
    x = (u + v * table.slope) * c
    y = table.row0 + (u * table.slope - v) * c
    return x, y


def _crossing(p: np.ndarray, vv: np.ndarray, level: float, i: int, step: int) -> float:
    """Sub-pixel height where profile ``p`` first falls below ``level`` walking from sample
    ``i`` by ``step`` (+1 up, -1 down); NaN if it never does inside the profile."""
    j = i
    while 0 <= j + step < len(p) and p[j + step] >= level:
        j += step
    k = j + step
    if not 0 <= k < len(p) or not np.isfinite(p[k]):
        return float("nan")
    f = (p[j] - level) / (p[j] - p[k])
    return float(vv[j] + f * (vv[k] - vv[j]))


def signed_image(gray: np.ndarray, table: Table) -> np.ndarray:
    """The frame as float32, signed so that the sheet is brighter than its background."""
    return np.float32(table.polarity) * np.asarray(gray, np.float32)


def upper_normals(xy: np.ndarray, table: Table) -> np.ndarray:
    """Unit normals of an ordered trace, each on the side away from the table (the upper
    edge's side: near either contact the sheet runs at under 90 deg to the table)."""
    d = np.gradient(np.asarray(xy, float), axis=0)
    nrm = np.stack([-d[:, 1], d[:, 0]], 1) / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
    up = np.array([table.slope, -1.0]) / np.hypot(1.0, table.slope)
    nrm[nrm @ up < 0] *= -1
    return nrm


def band_width(img: np.ndarray, xy: np.ndarray, nrm: np.ndarray, level: float, reach: float) -> float:
    """The band's thickness (px): median distance between its two half-level crossings
    along the normals at the trace points ``xy``, where both edges face the background.
    The substrate reads the thickness from the flat layer, whose lower edge can vanish on
    a table of the sheet's own shade (a 40 px dark band on a dark table read as 26 px)."""
    offs = np.arange(-reach, reach + 1e-9, 0.25)
    pts = xy[:, None, :] + offs[None, :, None] * nrm[:, None, :]
    p = sample(img, pts)
    mid = len(offs) // 2
    widths = []
    for row in p:
        if not row[mid] >= level:
            continue
        hi = _crossing(row, offs, level, mid, +1)
        lo = _crossing(row, offs, level, mid, -1)
        if np.isfinite(hi) and np.isfinite(lo):
            widths.append(hi - lo)
    return float(np.median(widths)) if len(widths) >= 5 else float("nan")


def sample(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``img`` at image points (..., 2) x, y; NaN outside the frame."""
    pts = np.asarray(pts, np.float32)
    q = pts.reshape(-1, 2)
    n, w = len(q), 512                 # remap's maps must stay under 32767 rows
    rows = -(-n // w)
    mx = np.zeros(rows * w, np.float32)
    my = np.zeros(rows * w, np.float32)
    mx[:n], my[:n] = q[:, 0], q[:, 1]
    out = cv2.remap(img, mx.reshape(rows, w), my.reshape(rows, w), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
    return out.ravel()[:n].reshape(pts.shape[:-1])


def band_level(img: np.ndarray, xy: np.ndarray, nrm: np.ndarray, reach: float) -> float:
    """Half-way between the band's level (at the trace points ``xy``) and the background's,
    ``reach`` px off the trace along ``nrm`` (the upper edge's side); NaN when the band does
    not stand out. Both are read next to the edge they serve, so slow illumination
    gradients along the frame cancel."""
    n = nrm
    plateau = float(np.nanmedian(sample(img, xy)))
    background = float(np.nanmedian(sample(img, xy + reach * n)))
    return 0.5 * (plateau + background) if plateau > background else float("nan")


def track_upper_edge(img: np.ndarray, table: Table, u_start: float, v_start: float, direction: int, *,
                     level: float, flat_columns: int, max_columns: int = 2000,
                     towards_rise: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The band's upper edge, column by column (columns across the table line, 1 px apart),
    from a point near it on the rising sheet (``u_start``, ``v_start``) towards the flat
    layer (``-direction``), until ``flat_columns`` columns of flat layer are read, the edge
    jumps off its course (the end's band or a speck merging with the layer), or it is lost.

    In each column the edge is the crossing from band (below) to background (above) nearest
    the course extrapolated from the previous columns: a column near a steep part runs
    inside the band for many pixels, and can meet other parts of the loop higher up.
    ``img``: the frame, signed so that the sheet is brighter (sheet > ``level`` > the
    background above it); the table under the layer does not enter. Returns u and the edge's height above the table line.
    Each crossing is the profile's half-level crossing, exact for a straight blurred edge
    whatever its angle to the column (the point-spread function is symmetric).

    ``towards_rise``: start on the flat layer instead and walk towards ``+direction``, up
    the rise, until the edge is steeper than BAND_THETA (for a band whose trace starts past
    90 deg, with no rising upper edge next to it to start from)."""
    dv = 0.25
    max_step = np.tan(BAND_THETA + 0.05)
    us, es = [], []
    u, pred, step = float(u_start), float(v_start), 0.0
    flat_run, flat_level = 0, np.nan
    for _ in range(max_columns):
        half = 4.0 + 3.0 * abs(step) if us else 12.0
        heights = pred + np.arange(-half, half + dv, dv)
        x, y = _image_points(table, np.full(heights.shape, u), heights)
        p = cv2.remap(img, x.astype(np.float32)[None, :], y.astype(np.float32)[None, :], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)[0]
        up = np.flatnonzero((p[:-1] >= level) & (p[1:] < level))      # band below, background above
        if up.size == 0:
            break
        j = int(up[np.argmin(np.abs(heights[up] - pred))])
        e = float(heights[j] + (p[j] - level) / (p[j] - p[j + 1]) * dv)
        if len(es) >= 3 and abs(e - pred) > 1.5 + 0.5 * abs(step):
            break          # off the edge's own course: another band joins this column
        if towards_rise:
            us.append(u)
            es.append(e)
            step = float(np.mean(np.diff(es[-4:]))) if len(es) >= 2 else 0.0
            pred = e + (es[-1] - es[-2] if len(es) >= 2 else 0.0)
            if step > max_step:
                break
            u += direction
            continue
        if es and e > min(es) + RISE_TOL_PX:
            # towards the contact the edge only ever descends (the sheet's height is
            # monotone below theta = 90 deg): a rise is a fibre or a speck lying on it;
            # the columns where it began to lift the crossing are dropped as well
            j0 = int(np.argmin(es))
            back = max(0, j0 - FIBRE_BACKOFF_COLUMNS)
            return np.asarray(us[:back]), np.asarray(es[:back])
        us.append(u)
        es.append(e)
        step = es[-1] - es[-2] if len(es) >= 2 else 0.0
        pred = e + step
        # the flat layer: the edge stays within a pixel of its running level
        if np.isfinite(flat_level) and abs(e - flat_level) < 1.0:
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
