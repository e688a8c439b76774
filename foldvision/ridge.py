"""The sheet's line read from the intensity across it: points moved along their normals
onto the profile's centroid or mode (a Steger-type ridge, exact for any symmetric profile
from a sub-pixel line to a 40 px band), and the repairs of what that reading can get wrong
next to a fibre or a speck: points pulled off the line's course, strays next to it, feet
a coarse skeleton stops short of.

Split out of :mod:`foldvision.centerline` (which orders the points and calls these); the
names stay importable from there.
"""
from __future__ import annotations

import cv2
import numpy as np

from .smoothing import whittaker_smooth
from .fastmedian import median


def profile_normals(xy: np.ndarray, window: int) -> np.ndarray:
    """Unit normals of ordered points: the tangent of their moving average over ``window``
    points (edge-padded), by a running sum (np.pad and np.convolve cost more than the
    profiles themselves on the short point runs the feet are grown with)."""
    k = max(3, window | 1)
    h = k // 2
    pad = np.concatenate([np.repeat(xy[:1], h, axis=0), xy, np.repeat(xy[-1:], h, axis=0)])
    c = np.concatenate([np.zeros((1, 2)), np.cumsum(pad, axis=0)])
    smooth = (c[k:] - c[:-k]) / k
    t = np.empty_like(smooth)
    if len(smooth) > 1:
        t[1:-1] = 0.5 * (smooth[2:] - smooth[:-2])
        t[0], t[-1] = smooth[1] - smooth[0], smooth[-1] - smooth[-2]
    else:
        t[:] = 0.0
    nrm = np.hypot(t[:, 0], t[:, 1])
    t /= np.maximum(nrm, 1e-12)[:, None]
    return np.stack([-t[:, 1], t[:, 0]], 1)


def refine_along_normals(sig: np.ndarray, xy: np.ndarray, *, half_width: float,
                         iterations: int = 3, window: int = 9,
                         ridge_sigma: float | None = None,
                         along: float = 0.0, repair: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Move points to the centroid of the (clipped) signal along their normals.

    The first move uses the whole window (it must capture the sheet from the skeleton's
    pixel); with ``ridge_sigma`` the later ones weight the profile by a Gaussian of that
    width centred on the current point, a mean-shift to the profile's mode: still exact
    for a symmetric profile, but a sub-pixel ridge no longer averages the noise of a
    window several times its width (measured: 0.5 px sheet at 2% noise, trace RMS 0.56 px
    with the plain centroid). ``iterations=0`` leaves the points where they are and only
    measures the mass.

    With ``ridge_sigma`` (the trace's ridge mode) two more options:
    ``repair`` (on): points pulled off the line's course (a fibre joining it, a speck on it)
    are put back on it (:func:`repair_off_course`). Measured on the range bench's 0.8 px
    frame 1 (fibres, 5% noise): centreline RMS 0.247 -> 0.176 px, b 2.05 -> 1.10% of l_eg;
    no frame of the range bench or the sample sweeps worse.
    ``along`` > 0 (off): each ridge profile is the mean of three taken at -along, 0 and
    +along px along the tangent, a third of the noise variance per point for a bias of
    along^2 / (2 R) across a line of radius R (0.01 px at 1 px and R = 50 px). At 1 px it
    lowers the trace's RMS on every frame of the range bench (0.8 px: 0.305 -> 0.26 px) and
    of the sample sweeps (median 0.051 -> 0.037 px), but it is off by default: on the 2.2 px
    range frame 0 the slightly different trace moves contacts.layer_thickness across one
    of its jumps (1.95 <-> 4.85 px for a 2.2 px layer with a 0.05 px shift of its columns)
    and b goes from -0.26 to +3.6% of l_eg.
    Returns the refined points and the signal mass under each profile (a point with no
    sheet under it has mass ~ 0 and is dropped by the caller).
    """
    offs = np.arange(-half_width, half_width + 1e-9, 0.5, dtype=np.float32)
    mass = np.zeros(len(xy))
    if ridge_sigma is not None:
        gauss = np.exp(-0.5 * (offs / ridge_sigma) ** 2)
    # the (points x samples) arrays are written in place, into buffers kept across the
    # iterations: each is 0.1-0.6 MB on a band, past malloc's mmap threshold, and a freed
    # temporary of that size goes back to the system and is faulted in again for the next
    # (the same numbers: the same operations on the same operands, in the same order)
    shape = (len(xy), offs.size)
    grid = np.empty(shape)                                  # float64, as xy + nrm * offs
    px, py = np.empty(shape, np.float32), np.empty(shape, np.float32)
    prof = np.empty(shape, np.float32)
    wp = np.empty(shape, np.float32) if ridge_sigma is not None else None
    passes = max(iterations, 1)
    for it in range(passes):
        nrm = profile_normals(xy, window)
        if it > 0 and along > 0 and ridge_sigma is not None:
            px = (xy[:, 0:1] + nrm[:, 0:1] * offs[None, :]).astype(np.float32)
            py = (xy[:, 1:2] + nrm[:, 1:2] * offs[None, :]).astype(np.float32)
            # the tangent (nrm turned back by 90 deg): profiles either side along the line
            tx, ty = (along * nrm[:, 1:2]).astype(np.float32), (-along * nrm[:, 0:1]).astype(np.float32)
            px = np.concatenate([px - tx, px, px + tx])
            py = np.concatenate([py - ty, py, py + ty])
            prof = cv2.remap(sig, px, py, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            prof = prof.reshape(3, len(xy), -1).mean(axis=0)
        else:
            for coord, dst in ((0, px), (1, py)):
                np.multiply(nrm[:, coord:coord + 1], offs[None, :], out=grid)
                grid += xy[:, coord:coord + 1]
                dst[...] = grid                             # (astype's float32 rounding)
            prof = cv2.remap(sig, px, py, cv2.INTER_LINEAR, dst=prof, borderMode=cv2.BORDER_CONSTANT,
                             borderValue=0)
        # (in place: np.clip(prof - 0.1 max, 0, None) is this maximum; no temporaries)
        top = prof.max(axis=1, keepdims=True)
        top *= 0.1
        prof -= top
        np.maximum(prof, 0, out=prof)
        ridge_step = it > 0 and ridge_sigma is not None
        if not ridge_step or it == passes - 1:   # (the mass returned is the last pass's)
            mass = prof.sum(axis=1)
        if ridge_step:
            if wp is None or wp.shape != prof.shape:
                wp = np.empty(prof.shape, np.float32)
            np.multiply(prof, gauss[None, :], out=wp)
            shift = (wp @ offs) / np.maximum(wp.sum(axis=1), 1e-12)
        else:
            shift = (prof @ offs) / np.maximum(mass, 1e-12)
        if it < iterations:
            xy = xy + nrm * np.minimum(np.maximum(shift, -half_width), half_width)[:, None]
    if repair and iterations > 0 and ridge_sigma is not None:
        xy = repair_off_course(xy, profile_normals(xy, window))
    return xy, mass


#: the course a refined point is checked against: a Whittaker smoother of bandwidth ~8 px
#: (lam = 8^4 px^4), wider than a fibre's junction, narrower than the sheet's bends
COURSE_LAM = 8.0**4
#: a point is off the course beyond this many robust sigmas of the points' scatter, and
#: never within OFF_COURSE_MIN_PX (noise alone, 5% of the contrast, scatters ~0.3 px)
OFF_COURSE_SIGMAS = 4.0
OFF_COURSE_MIN_PX = 0.6
#: points this close to either end are left to the callers' end checks (fibres at the feet
#: are cut off there, not smoothed over)
COURSE_END_POINTS = 40


def repair_off_course(xy: np.ndarray, nrm: np.ndarray, passes: int = 2) -> np.ndarray:
    """Put refined points that a fibre or a speck pulled off the sheet back on its course.

    Where a fibre joins the sheet, the ridge profile there holds both and its mode moves
    towards the fibre by up to a couple of pixels over a few points (0.8 px sheet of the
    range bench: five points 1.4-2.4 px off); a least-squares smoother downstream would
    bend the centreline towards them. The course is a smooth curve through the points;
    those off it by more than OFF_COURSE_SIGMAS robust sigmas are replaced by the course
    drawn through the others (a second pass, once the first outliers no longer pull it)."""
    n = len(xy)
    if n < 2 * COURSE_END_POINTS + 20:
        return xy
    inner = np.zeros(n, bool)
    inner[COURSE_END_POINTS: n - COURSE_END_POINTS] = True
    off = np.zeros(n, bool)
    idx = np.arange(n)
    out = xy
    course = None
    for _ in range(passes):
        good = ~off
        if course is None:      # (after a repair: the course it drew, through the same points)
            # the first pass: no point is off yet, and interpolating the points at their
            # own indices returns them, so the course is drawn through them as they are
            course = whittaker_smooth(xy, lam=COURSE_LAM)
        r = np.einsum("ij,ij->i", xy - course, nrm)
        r_good = r if good.all() else r[good]
        sigma = 1.4826 * median(np.abs(r_good - median(r_good)))
        new_off = inner & (np.abs(r) > max(OFF_COURSE_SIGMAS * sigma, OFF_COURSE_MIN_PX))
        if not new_off.any():
            break
        # the junction's neighbours lean the same way: one point either side goes too
        off |= np.convolve(new_off, np.ones(3), "same") > 0
        off &= inner
        out = xy.copy()
        good = ~off
        filled = np.stack([np.interp(idx, idx[good], xy[good, k]) for k in range(2)], 1)
        course = whittaker_smooth(filled, lam=COURSE_LAM)
        out[off] = course[off]
    return out


def drop_strays(xy: np.ndarray, *, lam: float = 4.0**4, floor_px: float = 1.0) -> np.ndarray:
    """Drop refined points that left the sheet's curve for something next to it.

    A shrunk skeleton runs through the blob a fibre makes with the sheet where it touches
    it, up to a shrunk pixel or two off the sheet, and the refinement there can lock onto
    the fibre: a few points off the curve by pixels, in the loop's middle, where the end
    kink test does not look. A robust smooth through the points (Whittaker, bandwidth
    ~lam^(1/4) px, reweighted three times) bridges them; points farther from it than
    ``floor_px`` or 4 robust sigmas go. The sheet's own bends lie far inside the floor: a
    circle of radius R is read ~lam / R^3 px in (0.26 px at R = 10 px)."""
    if len(xy) < 20:
        return xy
    w = np.ones(len(xy))
    for _ in range(3):
        z = whittaker_smooth(xy, lam=lam, weights=w)
        r = np.hypot(*(xy - z).T)
        sigma = 1.4826 * median(r[w > 0]) + 1e-6
        w_new = (r < max(floor_px, 4.0 * sigma)).astype(float)
        if w_new.sum() < 10:
            return xy
        if np.array_equal(w_new, w):        # nothing (more) left the curve: done
            break
        w = w_new
    return xy[w > 0]


def extend_feet(sig, xy, tab, *, stop_height, min_mass, half_width, window, iterations,
                 ridge_sigma, batch=24, max_rounds=4):
    """Grow both ends of refined, ordered points along the sheet at full resolution.

    Each round lays ``batch`` points 1 px apart on the end's tangent (over its last ~8 px),
    refines them with the profile along their normals exactly as the rest of the trace
    (:func:`refine_along_normals`, with the end's own points before them for the normals)
    and keeps them up to the first one with less than ``min_mass`` of signal under its
    profile or below ``stop_height`` above the table line. So the feet a shrunk frame's
    skeleton stops short of are followed down to where the full-resolution skeleton ends,
    at the cost of a few small profile batches instead of a full-resolution skeleton.
    """
    out = xy
    for _ in range(2):                     # one end, then (reversed) the other
        pts = out
        for _ in range(max_rounds):
            tail = pts[-min(len(pts), 8):]
            d = tail[-1] - tail[0]
            nd = float(np.hypot(*d))
            if nd < 1e-6:
                break
            new = pts[-1] + (d / nd)[None, :] * np.arange(1, batch + 1, dtype=float)[:, None]
            seq = np.vstack([pts[-min(len(pts), window):], new])
            ref, mass = refine_along_normals(sig, seq, half_width=half_width, window=window,
                                             iterations=iterations, ridge_sigma=ridge_sigma)
            ref, mass = ref[-batch:], mass[-batch:]
            good = (mass > min_mass) & (tab.height(ref) > stop_height)
            n = batch if good.all() else int(np.argmin(good))
            pts = np.vstack([pts, ref[:n]])
            if n < batch:
                break
        out = pts[::-1]
    return out
