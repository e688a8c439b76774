"""The end of a thick band resting on the lower layer, from its upper edge and its end face.

Over the last stretch before the end a thick band merges with the layer under it, and a
two-band column model (:func:`foldvision.contacts.column_heights`) reads columns that cut
through the square end as a band at the wrong height: on the 40 px range frame the
centreline hooked up to the end's upper corner (b 17% of l_eg long) and the amplitude
step put the end 5 px off. What stays visible is the band's upper (outer) edge down to the
end's upper corner, where it drops to the layer's top, and the end face below that corner
(a cut end faces the way the sheet runs, so it is seen from the end's side).

So: the upper edge is tracked column by column from the trace's last point
(:func:`foldvision.band_onset.track_upper_edge`) to the corner, the face is read in
profiles along the table at heights between the layer's top and the corner, and the
corner is where the edge meets the face's line. The end of the centreline is the face's
middle: h = t / 2 down the face from the corner, along the face's own measured direction
(no square-cut assumption; the face's angle to the sheet is reported and checked). The
centreline from the trace's end to there is the edge moved h along its inward normal.

An end resting flat past delta_+ meets the layer at its touch-down, tangent and with zero
curvature (no moment in the resting stretch), carrying there the layer's point reaction R_T
and no other force (no shear rests on the stretch): near it the centreline is the local
heavy elastica's touch-down member (:func:`foldvision.onset.fit_elastica_touchdown`),
lambda_T = (B / R_T)^(1/2), and the upper edge is that curve offset by h along its normal.
Its gravity term kappa = (lambda_T / l_eg)^3 (~1.1-1.2, past the lift-off table's 1) is
tied to l_eg from the free part's vertical balance (the two contacts carry its weight:
:func:`foldvision.resting_end.l_eg_from_statics`), and the layer's slope is read past the end
where it runs bare (:func:`_layer_beyond`), not fitted with the shape.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .band_model import _edge_curve
from .band_edge import (LOCAL_LEVEL_COLUMNS, RISE_TOL_PX, _image_points, band_level, band_width, gradient_1d,
                        grid_crossings, local_levels, median, recross, sample_xy, signed_image, track_upper_edge,
                        upper_normals)
from .band_onset import MIN_THICKNESS_BLURS, SIGMA_TOL, fit_band_onset, statics_scale
from .contacts import fit_onset
from .kernels import Table
from .resting_end import L_EG_STATICS_SIGMA, FreeStatics

#: a cut end is square to the sheet; a face read more than this far off square is not
#: an end face (a fibre, the layer's edge, a fold of the end) and the tip is not trusted
MAX_FACE_SKEW_DEG = 20.0
#: re-read the tracked edges at the light next to each column (band_edge.local_levels)
LOCAL_LEVEL = True


@dataclass(frozen=True)
class BandTip:
    success: bool
    status: int            # 0 ok; 2 too few edge or face points; 3 the face is not an end face
    message: str
    u_tip: float = float("nan")      # the centreline's end along the table, px
    v_tip: float = float("nan")      # its height above the table line, px
    u_err: float = float("nan")      # one sigma along the table
    corner: tuple = (float("nan"), float("nan"))   # the end's upper corner (u, v)
    face_skew_deg: float = float("nan")            # the face's angle off square to the sheet
    end_angle_deg: float = float("nan")            # 180 + the sheet's descent at its end (the
                                                   # kernel's convention: 180 for a flat end)
    touch_u: float = float("nan")    # where the sheet meets the layer (= u_tip unless a flat
    touch_err: float = float("nan")  # end rests on it: then the touchdown of its own onset)
    dead_length: float = 0.0         # the resting end's length, tip_dir (u_tip - touch_u)
    centre_u: np.ndarray | None = None   # the centreline from the trace's end to the touchdown
    centre_v: np.ndarray | None = None


@lru_cache(maxsize=16)
def _slope_operators(k: int) -> tuple[np.ndarray, np.ndarray]:
    """The least-squares quadratic over k samples (unit spacing): the convolution kernel of
    its slope at the window's middle, and the rows giving its slope at each of the first
    k // 2 samples from the first k (the window that ends there)."""
    pos = np.arange(k, dtype=float)
    V = np.vander(pos, 3)                                   # a x^2 + b x + c
    P = np.linalg.pinv(V)                                   # (3, k): coefficients from samples
    slope_rows = np.stack([2 * pos, np.ones(k), np.zeros(k)], 1) @ P   # d/dx at each position
    half = k // 2
    return slope_rows[half][::-1].copy(), slope_rows[:half]


def quadratic_slope(y: np.ndarray, k: int) -> np.ndarray:
    """The slope of y (unit spacing) from a least-squares quadratic over ``k`` samples (odd)
    centred on each; the first and last k // 2 from the quadratic over the first and last k:
    what ``scipy.signal.savgol_filter(y, k, 2, deriv=1)`` returns (to rounding), without
    its per-call design of the filter and its edge fits (~1 ms a band tip)."""
    y = np.asarray(y, float)
    kernel, edge = _slope_operators(k)
    half = k // 2
    out = np.empty_like(y)
    out[half:y.size - half] = np.convolve(y, kernel, mode="valid")
    out[:half] = edge @ y[:k]
    out[y.size - half:] = -(edge @ y[::-1][:k])[::-1]        # the mirrored window: slopes change sign
    return out


def _line_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, np.ndarray]:
    """The least-squares line y = m x + a: m, a and their covariance scaled by the residuals
    (what ``np.polyfit(x, y, 1, cov=True)`` returns, to rounding, at a sixth of its cost)."""
    n = x.size
    xm, ym = float(np.mean(x)), float(np.mean(y))
    dx = x - xm
    sxx = float(dx @ dx)
    m = float(dx @ (y - ym)) / sxx
    a = ym - m * xm
    r = y - (a + m * x)
    fac = float(r @ r) / (n - 2)
    cov = fac * np.array([[1.0 / sxx, -xm / sxx], [-xm / sxx, 1.0 / n + xm * xm / sxx]])
    return m, a, cov


def _real_roots(A: float, B: float, C: float) -> np.ndarray:
    """The real roots of A x^2 + B x + C (one when A is ~0), by the cancellation-free form of
    the quadratic formula; none when the discriminant is negative."""
    if abs(A) <= 1e-12:
        return np.array([-C / B]) if B != 0 else np.empty(0)
    disc = B * B - 4.0 * A * C
    if disc < 0:
        return np.empty(0)
    q = -0.5 * (B + np.copysign(np.sqrt(disc), B))
    return np.array([q / A, C / q]) if q != 0 else np.array([0.0, 0.0])


def _fail(status: int, message: str) -> BandTip:
    return BandTip(False, status, message)


def _face_points(img, table, heights, u_from, tip_dir, level, reach, profiles=None):
    """Where profiles along the table at ``heights`` leave the band towards ``tip_dir``,
    starting ``u_from`` (inside the band); NaN where no crossing is found within reach.
    Returns those and the profiles (u, samples), which ``profiles`` passes back for
    another level on the same samples."""
    du = 0.25
    if profiles is None:
        uu = u_from + tip_dir * np.arange(0.0, reach, du)
        c = 1.0 / np.hypot(1.0, table.slope)
        # (n_heights, n_u) image points, each array built in place (see band_edge._along)
        x = np.add(uu[None, :], (heights * table.slope)[:, None])
        x *= c
        y = np.subtract((uu * table.slope)[None, :], heights[:, None])
        y *= c
        y += table.row0
        p = sample_xy(img, x, y)
    else:
        uu, p = profiles
    out = np.full(heights.shape, np.nan)
    cross = (p[:, :-1] >= level) & (p[:, 1:] < level)
    has = cross.any(axis=1)
    j = np.argmax(cross, axis=1)
    rows = np.flatnonzero(has)
    jj = j[rows]
    f = (p[rows, jj] - level) / (p[rows, jj] - p[rows, jj + 1])
    out[rows] = uu[jj] + tip_dir * f * du
    return out, (uu, p)


def _face_level(img, table, heights, uf, tip_dir, h, blur, fallback):
    """The half level at the end face: half-way between the band h behind the face and the
    background 3 blur sigmas + 2 px beyond it, along the face's rows (their median)."""
    ok = np.isfinite(uf)
    hv, u = heights[ok], uf[ok]
    inside = u - tip_dir * h
    outside = u + tip_dir * (3.0 * blur + 2.0)
    x, y = _image_points(table, np.stack([inside, outside], 1), np.stack([hv, hv], 1))
    p = sample_xy(img, x, y)
    lev = 0.5 * (p[:, 0] + p[:, 1])
    lev = lev[np.isfinite(lev)]
    return float(median(lev)) if lev.size >= 3 else fallback


#: an edge stopped this close (px) to the resting level is on the resting stretch: the
#: layer's tilt against the line (a few 1e-3 over ~100 px), the half-thickness's error
#: (~0.25 px, three times over) and a dip's own depth (up to ~RISE_TOL_PX)
REST_RESUME_TOL_PX = 1.5


def _track_to_corner(img, table, u0, v0, tip_dir, level, max_columns, rest_v):
    """The upper edge from (u0, v0) towards the end (``tip_dir``) up to the end's corner.

    The tracker takes the edge for one that only descends towards the end and stops where it
    rises by RISE_TOL_PX over its lowest crossing (a fibre or a speck lifting it), dropping
    the columns back to that lowest one. Along a resting end the edge is level, so a dip of a
    few tenths (a dark speck, noise on a long run, the layer's own tilt against the line)
    makes a later level column a "rise": seed 0 case 43 on the renderer's true table line,
    a 33 px band, stopped 50 px short of its corner (a level column 0.76 px over a dip next
    to the touch-down), no end face within reach,
    and the end fell to the columns' reading, its touch-down 27 px late with 1.2 px stated.
    So where the edge stops at the resting level ``rest_v`` (its last REST_MIN_COLUMNS'
    median within REST_RESUME_TOL_PX of it: for the band's edge the layer's top h above the
    line plus the band's 2 h, for the bare layer h), the level run is read on from there by
    the tracker's other mode (walking along the edge with no monotone rule: it stops where
    the edge jumps off its course or is lost, as at the corner's drop). The dropped columns
    and any speck on them are then in the edge, for the touch-down fit to clip
    (:func:`_tied_touchdown`). The bare layer past the end is level as well and is read the
    same way (:func:`_layer_beyond`)."""
    ue, ve = track_upper_edge(img, table, u0, v0, -tip_dir, level=level, flat_columns=10**6,
                              max_columns=max_columns)
    if ue.size < REST_MIN_COLUMNS or ue.size >= max_columns:
        return ue, ve
    if not abs(float(median(ve[-REST_MIN_COLUMNS:])) - rest_v) < REST_RESUME_TOL_PX:
        return ue, ve
    un, vn = track_upper_edge(img, table, float(ue[-1]) + tip_dir, float(ve[-1]), tip_dir, level=level,
                              flat_columns=10**6, max_columns=max_columns - ue.size, towards_rise=True)
    if un.size == 0 or not abs(float(vn[0]) - float(ve[-1])) < 1.0 + RISE_TOL_PX:
        return ue, ve
    return np.concatenate([ue, un]), np.concatenate([ve, vn])


def band_tip(gray: np.ndarray, table: Table, xy_path: np.ndarray, tip_dir: int, *,
             l_eg_px: float | None = None, statics: FreeStatics | None = None) -> BandTip:
    """The end of a thick band from its upper edge and end face (see the module docstring).

    ``table``: the layer's line under the loop (heights above the layer's centreline);
    ``xy_path``: the refined trace ordered from the lift-off to the end; ``tip_dir``: the
    direction along the table in which the loop descends to its end (+1 or -1).
    When the end rests flat on the layer (a dead length: the upper edge runs level for a
    stretch before the corner), the touchdown is located like a lift-off, by the local
    elastica's offset curve fitted to the edge (:func:`foldvision.band_onset.fit_band_onset`
    on the touch-down's table: the sheet meets the layer tangentially with zero curvature
    there too), its gravity term tied to l_eg (given, or from the free part's ``statics``:
    :func:`foldvision.band_onset.statics_kappa`)."""
    t, s = float(table.thickness_px), max(float(table.blur_px), 0.3)
    if not t >= MIN_THICKNESS_BLURS * s + 4.0:
        return _fail(2, f"band tip: a {t:.1f} px sheet is too thin for its edges to be read apart")
    xy = np.asarray(xy_path, float)
    img = signed_image(gray, table)
    tail = slice(max(len(xy) - max(10, len(xy) // 3), 0), len(xy))
    nrm = upper_normals(xy, table, tail.start)              # (the trace's last third only)
    # read where the trace crosses the pixel grid, not at its points (band_edge.grid_crossings)
    gxy, gn, third = grid_crossings(xy[tail], nrm, also_every=3)
    level = band_level(img, gxy, gn, 0.5 * t + 3.0 * s + 3.0)
    if not np.isfinite(level):
        return _fail(2, "band tip: the band does not stand out of its background")
    width = band_width(img, gxy[third], gn[third], level, t + 6.0 * s + 6.0, inner_reach=0.5 * t + 3.0 * s + 4.0)
    h = 0.5 * (width if np.isfinite(width) else t)
    # the edge is tracked from a trace point some way before the end (the trace stops where
    # the band meets the layer, often only a few columns before the end), where the sheet
    # still runs at a shallow angle
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy[::-1], axis=0).T))])
    i0 = len(xy) - 1 - int(np.searchsorted(arc, max(2.0 * t, 30.0)))
    ang = np.arctan(np.abs(gradient_1d(table.height(xy), table.along(xy))))
    while i0 < len(xy) - 1 and not ang[i0] < 0.9:
        i0 += 1
    edge0 = xy[i0] + h * upper_normals(xy, table, i0, i0 + 1)[0]
    # (on the table's integer columns: see band_onset.band_liftoff's start)
    ue, ve = _track_to_corner(img, table, float(np.round(table.along(edge0))), float(table.height(edge0)), tip_dir,
                              level, int(6 * t + 80), 3.0 * h)
    # the last columns before the drop see the corner blurred into them
    drop = int(np.ceil(2.0 * s)) + 1
    ue, ve = ue[:-drop], ve[:-drop]
    face_level = level
    if LOCAL_LEVEL and ue.size >= 3:
        # each column's crossing at the light next to it (band_edge.local_levels)
        # read over half a smoothing window more of the edge before its first column, so
        # that no column's level depends on where the walk began (a trace point: the
        # running median's end would otherwise move with it, and the touch-down with that)
        bu, bv = track_upper_edge(img, table, float(ue[0]) - tip_dir, float(2.0 * ve[0] - ve[1]), -tip_dir,
                                  level=level, flat_columns=10**6, max_columns=LOCAL_LEVEL_COLUMNS // 2,
                                  towards_rise=True, chunk_columns=LOCAL_LEVEL_COLUMNS // 2)
        if bu.size and not abs(float(bv[0]) - float(2.0 * ve[0] - ve[1])) < 1.5 + abs(float(ve[0] - ve[1])):
            bu = bu[:0]
        # (the touch-down fit keeps its own window: fitted up to BAND_THETA like the
        # lift-off, its start the edge's own, the flat-ends bench's touch-downs read 1.07 px
        # off (median) where they read 0.76)
        lv = local_levels(img, table, np.concatenate([bu[::-1], ue]), np.concatenate([bv[::-1], ve]), h,
                          s)[bu.size:]
        ve = recross(img, table, ue, ve, lv)
        face_level = float(median(lv[-LOCAL_LEVEL_COLUMNS:]))
    if ue.size < 8:
        return _fail(2, f"band tip: only {ue.size} columns of upper edge before the end")
    # the edge near the corner: a quadratic over the last stretch
    n = min(ue.size, int(max(10, t)))
    cq = np.polyfit(ue[-n:] - ue[-1], ve[-n:], 2)
    # the face: heights from above the layer's top (~h) to below the corner
    v_lo, v_hi = h + 1.5 * s + 1.0, float(ve[-1]) - 1.5 * s - 1.0
    if v_hi - v_lo < 3.0:
        return _fail(2, "band tip: the end face shows less than 3 px clear of the layer and the corner")
    # on a fixed grid of heights above the table line (not one from v_lo, which moves with h
    # and so with the trace: every row would then sample other noise)
    heights = np.arange(np.ceil(v_lo / 0.5) * 0.5, v_hi, 0.5)
    # from inside the band: behind the corner by the band's width along the table
    start = float(ue[-1]) - tip_dir * (t + 4.0)
    uf, prof = _face_points(img, table, heights, start, tip_dir, face_level, reach=2.0 * t + 12.0)
    if LOCAL_LEVEL and np.isfinite(uf).sum() >= 6:
        # and again at the light next to the face itself: a shadow's edge or a gradient
        # across the end changes it within the few pixels between the last edge columns
        # and the face (a penumbra over the end put it 0.2 px off with their level)
        face_level = _face_level(img, table, heights, uf, tip_dir, h, s, face_level)
        uf, _ = _face_points(img, table, heights, start, tip_dir, face_level, reach=2.0 * t + 12.0,
                             profiles=prof)
    ok = np.isfinite(uf)
    if ok.sum() < 6:
        return _fail(2, f"band tip: only {int(ok.sum())} points of the end face were read")
    hv, uf = heights[ok], uf[ok]
    keep = np.ones(uf.size, bool)
    for _ in range(3):            # clip specks on the face
        m, a, _ = _line_fit(hv[keep], uf[keep])
        r = uf - (a + m * hv)
        mad = 1.4826 * median(np.abs(r[keep])) + 0.02
        keep = np.abs(r) < 3.0 * mad
        if keep.sum() < 3:
            return _fail(2, f"band tip: only {int(keep.sum())} points of the end face lie on one line")
    m, a, cov = _line_fit(hv[keep], uf[keep])      # u_face(v) = a + m v
    # the corner: u = a + m e(u), with e the edge's quadratic (in x = u - ue[-1])
    x0 = ue[-1]
    roots = _real_roots(-m * cq[0], 1.0 - m * cq[1], x0 - a - m * cq[2])
    if roots.size == 0:
        return _fail(3, "band tip: the end face's line never meets the upper edge")
    xc = float(roots[np.argmin(np.abs(roots))])
    uc, vc = x0 + xc, float(np.polyval(cq, xc))
    # down the face: v falls by 1 while u moves by -m
    d = np.array([-m, -1.0]) / np.hypot(1.0, m)
    u_tip, v_tip = uc + h * d[0], vc + h * d[1]
    # square to the sheet? the face's direction against the edge's inward normal there
    slope_c = 2 * cq[0] * xc + cq[1]                          # d e / d u at the corner
    inward = np.array([slope_c, -1.0]) / np.hypot(1.0, slope_c)
    skew = float(np.degrees(np.arccos(np.clip(abs(float(inward @ d)), 0, 1))))
    if skew > MAX_FACE_SKEW_DEG:
        return _fail(3, f"band tip: the end face is {skew:.0f} deg off square to the sheet (more than "
                        f"{MAX_FACE_SKEW_DEG:.0f}): not a cut end")
    # uncertainty: the face line's intercept at the corner's height, and the corner's
    # height through the face's slope; the corner's own blur offset is below 0.1 px
    var_face = cov[1, 1] + 2 * vc * cov[0, 1] + vc * vc * cov[0, 0]
    resid_e = ve[-n:] - np.polyval(cq, ue[-n:] - x0)
    var_edge = float(np.mean(resid_e ** 2)) * 3.0 / n
    u_err = float(np.sqrt(var_face + m * m * var_edge) / abs(1.0 - m * slope_c) + 0.05)
    # the centreline from the trace's end: the edge moved h along its inward normal
    k = min(len(ve) - (len(ve) + 1) % 2, 11)
    if k >= 5:
        de = quadratic_slope(ve, k) * tip_dir          # d e / d u (u steps by tip_dir)
    else:
        de = np.gradient(ve, ue)
    norm = np.hypot(1.0, de)
    cu = ue + h * de / norm
    cv = ve - h / norm
    # (the layer past the end is read only for an end that rests: ~1.5 ms)
    def layer():
        return _layer_beyond(img, table, u_tip, tip_dir, level, float(median(ve[-REST_MIN_COLUMNS:])) - 2.0 * h,
                             s, int(ue.size), h)

    touch = _touchdown(ue, ve, tip_dir, h, u_tip, float(table.height(xy).max()), l_eg_px, statics, u_err,
                       layer)
    if touch is not None:
        touch_u, touch_err, touch_v = touch
        slope_c = 0.0                      # a flat end meets the layer at 180 deg
    else:
        touch_u, touch_err, touch_v = float(u_tip), u_err, float(v_tip)
    # only past the trace's own end (the tracker started on the trace) and short of the
    # touchdown
    past = (tip_dir * (cu - touch_u) < 0) & (tip_dir * (cu - float(table.along(xy[-1]))) > 0)
    end_angle = float(np.degrees(np.pi + np.arctan(abs(slope_c))))
    return BandTip(True, 0, "ok", float(u_tip), float(v_tip), u_err, (float(uc), float(vc)), skew, end_angle,
                   float(touch_u), float(touch_err), float(tip_dir * (u_tip - touch_u)),
                   np.append(cu[past], touch_u), np.append(cv[past], touch_v))


#: how a resting band's touch-down is located: "statics", the touch-down family with
#: gravity's share tied to l_eg (given, or from the free part's statics), or "lift-off
#: family", the former fit (the lift-off table, kappa <= 1, where the touch-down's is ~1.1;
#: kept for comparison by foldvision.bench.flat_ends)
TOUCHDOWN_FIT = "statics"
TOUCHDOWN_FITS = ("statics", "lift-off family")
#: a flat end: the upper edge's last columns before the corner level within this (px) ...
REST_TOL_PX = 0.5
#: ... over at least this many columns
REST_MIN_COLUMNS = 8


#: one-sigma systematic of a band's touch-down (px), beside its fit's 0.5-0.8 px: over
#: ``python -m foldvision.bench.flat_ends --bands`` (seed 11: 12-30 px bands, gaps 2.5-2.75,
#: tilts -2 and +3 deg) its error's RMS is 1.04 px (mean +0.59, the dead length long)
#: against a stated 0.61: sqrt(1.04^2 - 0.61^2) = 0.84
BAND_TOUCHDOWN_SYSTEMATIC_PX = 0.84
#: columns of the layer's top edge past the end needed for its slope
LAYER_MIN_COLUMNS = 20


def _layer_beyond(img, table, u_tip, tip_dir, level, v_top, blur, n_columns, h=None):
    """The lower layer's slope against the table line past the end (d v / d u and its one
    sigma), from its top edge tracked away from the loop over ``n_columns`` (the touch-down
    fit's span); None where too little of it is read (a frame's edge, a speck).

    Why: the resting end lies on that layer, parallel to it, and its touch-down is a cubic
    onset whose contact moves ~10 px per px of height over the fit's span: a slope of the
    line 1e-3 off turns into a pixel or two (the flat-ends bench's bands: touch-downs
    0.6-1.8 px off, their sign the camera tilt's), and the short resting run cannot pin it
    (fitted with the shape, a 19 px band read a 4 px dead length where none was)."""
    start = float(u_tip) + tip_dir * (2.0 * blur + 3.0)
    # (resumed past dips like the band's own resting edge: the layer is level too)
    ul, vl = _track_to_corner(img, table, start, v_top, tip_dir, level, max(n_columns, LAYER_MIN_COLUMNS),
                              v_top)
    if LOCAL_LEVEL and h is not None and ul.size >= 3:
        vl = recross(img, table, ul, vl, local_levels(img, table, ul, vl, h, blur))
    if ul.size < LAYER_MIN_COLUMNS:
        return None
    keep = np.ones(ul.size, bool)
    for _ in range(3):          # clip specks on the layer
        m, a, cov = _line_fit(ul[keep], vl[keep])
        r = vl - (a + m * ul)
        keep = np.abs(r) < 3.0 * (1.4826 * median(np.abs(r[keep])) + 0.02)
        if keep.sum() < LAYER_MIN_COLUMNS:
            return None
    m, a, cov = _line_fit(ul[keep], vl[keep])
    return float(m), float(np.sqrt(cov[0, 0]))


#: gravity's share kappa = (lambda_T / l_eg)^3 at which the touch-down fits' first lambda_T
#: is taken (a sheet carrying its own weight at its touch-down: the theory's delta_+ loop
#: has 1.10; the former kappa-free fit started at 1.0 on the touch-down table)
TOUCHDOWN_KAPPA_START = 1.0


def _touchdown_scale(l_eg_px, statics, kappa=TOUCHDOWN_KAPPA_START):
    """The touch-down's lambda_T where gravity's share is ``kappa``: l_eg kappa^(1/3) with
    l_eg given; otherwise where the free part's vertical balance puts it as well
    (:func:`foldvision.band_onset.statics_scale`)."""
    if l_eg_px is not None:
        return float(l_eg_px * np.cbrt(kappa))
    return statics_scale(kappa, statics.lam_liftoff, statics.free_length)


def _touchdown(ue, ve, tip_dir, h, u_tip, H, l_eg_px, statics=None, tip_err=0.0, layer=None):
    """(u, sigma, centreline height) of a flat end's touchdown, or None for a sheet that
    meets the layer at its end. With l_eg or the free part's ``statics`` (and TOUCHDOWN_FIT
    "statics"): :func:`_tied_touchdown` on the layer's slope, ``layer()`` (:func:`_layer_beyond`,
    or None); where it fails, or without either, the former fits below."""
    level = float(median(ve[-REST_MIN_COLUMNS:]))
    flat = np.abs(ve - level) < REST_TOL_PX
    run = 0
    while run < len(flat) and flat[len(flat) - 1 - run]:
        run += 1
    if run < REST_MIN_COLUMNS or run >= len(ve) - 10:
        return None
    rise = (ve - level > 2.0) & (ve - level < 0.15 * H)
    if rise.sum() < 3:
        return None
    lam0 = 0.56 * H if l_eg_px is None else l_eg_px / 1.9
    # the sheet rises from the touchdown towards -tip_dir
    u0_guess = float(median(ue[rise] + tip_dir * np.cbrt(6 * lam0**2 * (ve[rise] - level))))
    sigma = max(1.4826 * float(median(np.abs(ve[flat] - level))), 0.02)
    if TOUCHDOWN_FIT == "statics" and (l_eg_px is not None or statics is not None):
        # the touch-down's own scale for the tied fits' start (the lift-off's, lam0, is about
        # half of it: the free fit walked 5-29 evaluations along its valley from there)
        lam_t0 = _touchdown_scale(l_eg_px, statics)
        u0_t0 = float(median(ue[rise] + tip_dir * np.cbrt(6 * lam_t0**2 * (ve[rise] - level))))
        tied = _tied_touchdown(ue, ve, tip_dir, h, u_tip, l_eg_px, statics, u0_t0, lam_t0, sigma, tip_err,
                               layer() if layer is not None else None)
        if tied is not None:
            return tied if tied != "tip" else None
    on = fit_band_onset(ue, ve, -tip_dir, half_thickness=h, u0_guess=u0_guess, lam_guess=lam0,
                        l_eg_px=l_eg_px, edge_sigma=sigma)
    # a touchdown counts where it leaves a resting stretch at least REST_MIN_COLUMNS long
    # and clearly short of the tip (a nearly flat end that only touches otherwise)
    def rests(u0, err):
        dead = tip_dir * (u_tip - u0)
        return np.isfinite(u0) and dead > max(3 * max(err, 0.5), REST_MIN_COLUMNS)

    # the end is nearly unloaded there: its kappa at the family's top (1, a sheet carrying
    # its own weight only) is the regime, not a failed fit, when nothing else is pinned
    # (the 12 px flat end of tests/test_band_contacts.py: kappa 0.99995 or 1.0 as the
    # optimiser's path runs, the same contact within 0.2 px)
    x = -tip_dir * (ue - on.u0)
    unloaded = (on.status == 3 and on.pinned == ("kappa",) and on.kappa > 0.5
                and np.sum(x < 0) >= 5 and np.sum(x > 0) >= 10)     # fit_band_onset's status 4 test
    if (on.success or unloaded) and rests(on.u0, on.u0_err):
        return float(on.u0), float(on.u0_err), float(on.edge_level - h)
    # otherwise (its local scale long, gravity's share past the family's tables): the cubic
    # onset from a flat base instead, on the edge's low part (below 0.15 H, where theta is
    # small and the edge stands h above the centreline)
    low = ve - level < 0.15 * H
    fl = fit_onset(ue[low], ve[low], -tip_dir, base=level)
    if not rests(fl.u0, fl.u0_err):
        return None
    return float(fl.u0), float(fl.u0_err), level - h


def _tied_touchdown(ue, ve, tip_dir, h, u_tip, l_eg_px, statics, u0_guess, lam0, sigma, tip_err, layer=None):
    """The touch-down on the touch-down family with kappa = (lambda / l_eg)^3, l_eg given or
    from the free part's statics (kappa = (lambda^3 / lambda_L^2 + lambda) / b:
    :func:`foldvision.band_onset.statics_kappa`): (u, sigma, centreline height), "tip" where
    the fit puts it at or past the end, or None where it fails (the caller's fits take over).
    Two fits: the first for the specks on the edge, the second without them.

    A short dead length leaves few flat edge columns between the touch-down and the end's
    corner (the fit's status 4: fewer than 5): the shape is still the touch-down's, so the
    contact is taken, and where it lies within 2 sigma past the end the touch-down is the
    end, its sigma half the dead length not excluded (up to the contact + 2 sigma: stated
    as the tip's 0.1 px, 1.8-7 px of it were missed on the vision study's 13-35 px bands)."""
    # the layer's tilt against the table line is not fitted with the shape: a touch-down's
    # flat run is only its dead length, too short to pin it, and it trades with the rise
    # (a 19 px band ending at an angle, vision study seed 0 case 32: tilt 0.022 fitted, a
    # 4 px dead length where there is none). It is read on the layer past the end
    # (:func:`_layer_beyond`) and taken out of the edge; its sigma's share of the contact
    # is the shift in a fit at the slope + sigma
    slope, slope_err = layer if layer is not None else (0.0, 0.0)
    keep = np.ones(ue.size, bool)

    # without l_eg, kappa is tied to lambda by the free part's statics in the fit itself
    # (band_onset.statics_kappa): the fixed point of fits at l_eg re-derived from the last
    # one's lambda (resting_end.tied_touchdown, two of them, the second moving the contact
    # by up to 0.4 px), in one fit
    tie = None if l_eg_px is not None else (statics.lam_liftoff, statics.free_length)

    def fit(u0, lam, g=slope):
        return fit_band_onset(ue[keep], (ve - g * (ue - u_tip))[keep], -tip_dir, half_thickness=h, u0_guess=u0,
                              lam_guess=lam, l_eg_px=l_eg_px, edge_sigma=sigma, kind="touchdown",
                              fit_tilt=False, sigma_tol=SIGMA_TOL, statics_tie=tie)

    # the first fit, for the specks and the start, is tied too (with kappa free it ran along
    # the valley u0 trades along with lambda and kappa: 5-29 evaluations on the study's
    # resting bands, some ending at a bound), from the touch-down's own scale (lam0)
    first = fit(u0_guess, lam0)
    if np.isfinite(first.u0) and np.isfinite(first.lam):
        # specks on the edge (dust lifts it by a few tenths over a few columns: seed 0 case
        # 41, a 14 px band, 4 px of touch-down): columns off the first fit by more than
        # 4 robust sigmas are left out of the fits that follow
        xe, ye, _ = _edge_curve(first.lam, first.kappa, first.nu, h, "touchdown")
        x = -tip_dir * (ue - first.u0)
        r = ve - slope * (ue - u_tip) - first.edge_level - np.where(x > 0, np.interp(x, xe, ye), 0.0)
        keep = np.abs(r) < 4.0 * 1.4826 * float(median(np.abs(r))) + 0.05
    if not (np.isfinite(first.u0) and np.isfinite(first.lam)):
        return None
    # where no column was left out the second fit's data are the first's, whose solution
    # already meets the stopping rule (an undamped step under SIGMA_TOL of its errors):
    # refitted from there it only moved within that (2-4 more evaluations)
    on, sys = (first if keep.all() else fit(first.u0, first.lam)), 0.0
    if tie is not None:
        if not (np.isfinite(on.u0) and np.isfinite(on.lam)):
            return None
        # the contact's shift in a fit at l_eg (1 + its sigma), from the fit's linear
        # response to l_eg (as resting_end.tied_touchdown states it)
        gain = on.u0_gain_l_eg
        sys = abs(gain) * on.l_eg_px * L_EG_STATICS_SIGMA if np.isfinite(gain) else float("inf")
    if slope_err > 0:
        # the shift of the contact in a fit at the slope + its sigma, from the fit's linear
        # response to the edge heights (the slope's sigma tilts them by a few hundredths of a
        # pixel over the fit's span), first order in that tilt: a refit there cost a fit per
        # resting band and read the same shift (0.07-0.3 px) within 0.03 px on the study's
        # resting bands, 0.32 px for this's 0.44 on one ill-conditioned fit (sigma 2.9 px)
        if on.u0_gain_v is not None:
            shift = float(on.u0_gain_v @ (-slope_err * (ue - u_tip))[keep])
        else:
            shift = fit(on.u0, on.lam, slope + slope_err).u0 - on.u0
        sys = float(np.hypot(sys, abs(shift)))
    x = -tip_dir * (ue - on.u0)
    usable = on.success or (on.status == 4 and np.sum(x > 0) >= 10)
    if not usable or not np.isfinite(on.u0_err):
        return None
    err = float(np.sqrt(on.u0_err ** 2 + sys ** 2 + BAND_TOUCHDOWN_SYSTEMATIC_PX ** 2))
    dead = tip_dir * (u_tip - on.u0)
    if dead > 0:
        return float(on.u0), err, float(on.edge_level + slope * (on.u0 - u_tip) - h)
    if dead > -2.0 * err:
        # the end, and a dead length up to dead + 2 sigma not excluded: half that range
        return float(u_tip), float(np.hypot(tip_err, 0.5 * (dead + 2.0 * err))), float(on.edge_level - h)
    return "tip"
