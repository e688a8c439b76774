"""Where the sheet touches: lift-off and touch-down, located from the shape near each.

Per column near a contact, the grey profile is fitted with the picture the substrate fit
already knows (levels, thickness, blur, table edge): a band at height c above the lower
layer's centreline, plus the table edge, plus (on the tip side) the lower layer's own band.
The amplitudes are linear; c is scanned. So the sheet's height is measured all the way
down to the layer, where a centroid or a threshold would merge the two layers.

Lift-off: the sheet leaves the flat layer tangentially with zero curvature, so near it
v(u) = A x^3 + B x^4 + C x^5 (x = distance past the contact), v = 0 before. For each trial
contact u0 the coefficients are a linear least-squares fit; u0 minimises the residual, and
its uncertainty comes from the residual's curvature in u0 (a profile likelihood). No height
threshold is involved: every point of the onset votes.

The tip (where the upper band's amplitude steps to zero) is read in :mod:`.tip_step`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Callable

import cv2
import numpy as np
from numpy.lib.stride_tricks import as_strided
from scipy.special import ndtr

from .kernels import Table


def _band(r, c, t, s):
    return ndtr((r - c + 0.5 * t) / s) - ndtr((r - c - 0.5 * t) / s)


def _shifted(profile, r: np.ndarray, cands: np.ndarray) -> np.ndarray:
    """``profile(r[None, :] - cands[:, None])`` for uniform grids ``r`` and ``cands``.

    Every difference r_i - c_j lies on one grid of step gcd(dr, dc) when the two steps are
    commensurate (0.5 and 0.2 or 0.05 px here), so the profile is evaluated once on that
    1-D grid and gathered: n_r + n_c error-function calls per scan instead of n_r * n_c.
    Falls back to the direct evaluation otherwise."""
    r, cands = np.asarray(r, float), np.asarray(cands, float)
    if len(r) >= 2 and len(cands) >= 2:
        dr, dc = r[1] - r[0], cands[1] - cands[0]
        # (np.allclose costs more than the whole gather on these sizes)
        uniform = (float(np.abs(np.diff(r) - dr).max()) < 1e-9
                   and float(np.abs(np.diff(cands) - dc).max()) < 1e-9)
        for k in range(1, 11 if uniform and dc != 0 else 1):
            g = abs(dc) / k
            mr, mc = dr / g, dc / g
            if abs(mr - round(mr)) < 1e-9:
                # r_i - c_j = r_0 - c_0 + g (i mr - j mc): integer offsets on one grid
                ir, ic = round(mr), round(mc)
                nr, nc = len(r), len(cands)
                lo = min(0, -ic * (nc - 1)) + min(0, ir * (nr - 1))
                hi = max(0, -ic * (nc - 1)) + max(0, ir * (nr - 1))
                grid = (r[0] - cands[0]) + g * np.arange(lo, hi + 1)
                return _gather(profile(grid), ir, ic, nr, nc, lo)
    return profile(r[None, :] - cands[:, None])


#: above this many gathered values a strided view's copy beats np.take's index array
#: (fit_tip_step's 16 x 36 x 216 scan: ~50 us against ~135; under it the view costs more)
_VIEW_GATHER_MIN = 16384


def _gather(prof: np.ndarray, ir: int, ic: int, nr: int, nc: int, lo: int) -> np.ndarray:
    """``prof[..., ir * i - ic * j - lo]`` as a C-ordered (..., nc, nr) array: the same values
    whichever way they are copied."""
    if nr * nc * (prof.size // prof.shape[-1]) >= _VIEW_GATHER_MIN:
        st = prof.strides[-1]
        # element (j, i) lies ir i - ic j places from (0, 0), which lies at -lo: every one of
        # them inside prof, as lo and the grid's length were taken from the same offsets
        view = as_strided(prof[..., -lo:], shape=prof.shape[:-1] + (nc, nr),
                          strides=prof.strides[:-1] + (-ic * st, ir * st), writeable=False)
        return np.ascontiguousarray(view)
    steps = np.subtract.outer(-ic * np.arange(nc), -ir * np.arange(nr))
    return np.take(prof, steps - lo, axis=-1)            # (faster than prof[..., idx])


def _geomspace(start: float, stop: float, num: int) -> np.ndarray:
    """``np.geomspace(start, stop, num)`` for positive floats: the same logspace and the same
    exact ends, without its ~45 us of sign and dtype handling."""
    out = np.power(10.0, np.linspace(np.log10(start), np.log10(stop), num))
    out[0], out[-1] = start, stop
    return out


@dataclass(frozen=True)
class ColumnHeights:
    u: np.ndarray          # position along the table, px
    v: np.ndarray          # fitted band height above the layer's centreline, px
    amplitude: np.ndarray  # fitted band amplitude relative to the sheet's contrast
    rms: np.ndarray        # fit residual per column
    # the lower layer's band amplitude, solved for only when asked (the kernel never reads
    # it, and its back-substitution over every column was ~8% of column_heights' time)
    _lower: Callable[[], np.ndarray] | None = field(default=None, repr=False, compare=False)
    # the band's amplitude with its height held at given values (see amplitude_at)
    _at: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False, compare=False)

    @property
    def lower_amplitude(self) -> np.ndarray | None:
        """The lower layer's band, relative to the sheet's contrast, when it was fitted."""
        return None if self._lower is None else self._lower()

    def amplitude_at(self, v: np.ndarray) -> np.ndarray:
        """The band's amplitude (relative to the sheet's contrast) in each column with its
        height held at ``v`` (px, one per column; the scan's nearest height) instead of the
        best-fitting one: how much sheet lies at that height. Equal to ``amplitude`` where
        ``v`` is the fitted height."""
        if self._at is None:
            return self.amplitude
        return self._at(np.asarray(v, float))


def column_heights(gray: np.ndarray, table: Table, u_cols: np.ndarray, *, v_max: float,
                   with_lower_layer: bool, v_min: float | None = None) -> ColumnHeights:
    """Fit the height of a band in profiles taken perpendicular to the table at ``u_cols``.

    Profiles run from below the table edge to ``v_max`` above the layer. The model is
    ``a0 + a1 band(c) + a2 edge [+ a3 band(0)]`` with the band's thickness and blur from
    the substrate; c is scanned at 0.2 px and refined by a parabola.
    """
    t, s = table.thickness_px, max(table.blur_px, 0.3)
    hyp = np.hypot(1.0, table.slope)
    n0, n1 = table.slope / hyp, -1.0 / hyp             # unit normal, up
    r = np.arange(-(t + 4 * s + 4), v_max + 4 * s + 2, 0.5)
    # point at height v above the layer and position u along it (u measured as in along()),
    # from the foot at height 0
    px = ((u_cols * (1.0 / hyp))[:, None] + r[None, :] * n0).astype(np.float32)
    py = ((table.row0 + u_cols * (table.slope / hyp))[:, None] + r[None, :] * n1).astype(np.float32)
    Y = cv2.remap(gray, px, py, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(float)
    lo = t + 0.05 if with_lower_layer else (-0.6 * t if v_min is None else v_min)
    cands = np.arange(lo, v_max, 0.2)
    edge = ndtr((-r - 0.5 * t) / s)                 # table below the layer's bottom surface
    lv = table.levels
    known = all(math.isfinite(x) for x in lv)
    B, S, T = lv if known else (0.0, 1.0, 0.0)
    # the table edge and a band lifted by a fraction of a pixel look almost alike; their
    # contrasts (T - B, S - B) are known from the substrate, so the lift-off side ties the
    # band to the edge (one illumination scale for both) and c is no longer degenerate
    tie = known and not with_lower_layer
    if with_lower_layer:
        cols = [np.ones_like(r), (T - B) * edge + (S - B) * _band(r, 0.0, t, s)] if known else \
            [np.ones_like(r), edge, _band(r, 0.0, t, s)]
    else:
        cols = [np.ones_like(r)] if tie else [np.ones_like(r), edge]
    fixed = np.stack(cols, 1)
    # the fixed columns are the same for every candidate c: project them out of the data
    # and of each candidate's band once (Gram-Schmidt), and the residual of the full fit is
    # |Y_p|^2 - (L_p . Y_p)^2 / |L_p|^2, one matmul for all candidates and columns
    # (a batched QR per candidate gave the same numbers at several times the cost)
    bands = _shifted(lambda d: _band(d, 0.0, t, s), r, cands)                # (n_c, n_r)
    last = ((T - B) * edge[None, :] + (S - B) * bands) if tie else bands
    Qf, Rf = np.linalg.qr(fixed)                                             # (n_r, k_f)
    Yp = Y.T - Qf @ (Qf.T @ Y.T)                                             # (n_r, n_cols)
    Lp = last - (last @ Qf) @ Qf.T                                           # (n_c, n_r)
    ll = np.sum(Lp * Lp, axis=1)
    ll = np.where(ll > 1e-12 * max(float(ll.max()), 1e-300), ll, np.inf)     # degenerate: no fit
    LY = Lp @ Yp                                                             # (n_c, n_cols)
    rss_all = np.sum(Yp * Yp, axis=0)[None, :] - LY * LY / ll[:, None]
    k = np.argmin(rss_all, axis=0)
    kk = np.minimum(np.maximum(k, 1), len(cands) - 2)      # (np.clip's overhead exceeds the work here)
    idx = np.arange(len(u_cols))
    y0, y1, y2 = rss_all[kk - 1, idx], rss_all[kk, idx], rss_all[kk + 1, idx]
    denom = y0 - 2 * y1 + y2
    frac = np.where(denom > 0, 0.5 * (y0 - y2) / np.where(denom > 0, denom, 1), 0.0)
    v = cands[kk] + 0.2 * np.minimum(np.maximum(frac, -1), 1)
    contrast = (S - B) if known else 1.0
    a_last = LY[k, idx] / ll[k]                                              # (n_cols,)
    amp = (a_last * (S - B) if tie else a_last) / contrast
    rms = np.sqrt(np.maximum(rss_all[k, idx], 0) / len(r))
    def at(v_hold):
        # the band at the held height, beside the best one (whatever that found, a fibre
        # above the sheet, stays in the model rather than biasing the level under the
        # held band), where the two are distinct; where they overlap (correlation^2 over
        # a half: a band shifted by a fraction of its blur) the two cannot be told apart,
        # and the column's amplitude stands
        j = np.clip(np.rint((v_hold - cands[0]) / 0.2).astype(int), 0, len(cands) - 1)
        out = amp.copy()
        moved = np.flatnonzero((j != k) & np.isfinite(ll[j]) & np.isfinite(ll[k]))
        if moved.size:
            jm, km = j[moved], k[moved]
            cross = np.einsum("ij,ij->i", Lp[jm], Lp[km])
            apart = cross * cross < 0.5 * ll[jm] * ll[km]
            det = np.where(apart, ll[jm] * ll[km] - cross * cross, 1.0)
            two = (ll[km] * LY[jm, moved] - cross * LY[km, moved]) / det
            two = (two * (S - B) if tie else two) / contrast
            out[moved] = np.where(apart, two, amp[moved])
        return out

    low = None
    if with_lower_layer:
        def low():
            # the fixed columns' coefficients with the band's share taken out
            rest = Y.T - last[k].T * a_last[None, :]                         # (n_r, n_cols)
            coef_f = np.linalg.solve(Rf, Qf.T @ rest).T                      # (n_cols, k_f)
            return (coef_f[:, 1] * (S - B) if known else coef_f[:, 2]) / contrast
    return ColumnHeights(u=u_cols, v=v, amplitude=amp, rms=rms, _lower=low, _at=at)


def with_thickness(table: Table, thickness_px: float) -> Table:
    """The substrate with the layer's thickness re-read as ``thickness_px``.

    A band thinner than the blur is unresolved: its fit measures only the integrated
    contrast (S - B) t, and trades t against S freely (a 0.8 px sheet read as 0.05 px at
    20 times its contrast). Under such a fit the integral is kept and the sheet's level
    follows the new thickness; above the blur the level was measured and stays."""
    B, S, T = table.levels
    t0 = table.thickness_px
    if all(np.isfinite(table.levels)) and 0 < t0 < table.blur_px and thickness_px > 0:
        S = B + (S - B) * t0 / thickness_px
    return replace(table, thickness_px=float(thickness_px), levels=(B, S, T))


def layer_thickness(gray: np.ndarray, table: Table, u_cols: np.ndarray) -> float:
    """The flat layer's thickness (px), from the template that fits columns ``u_cols`` best.

    The substrate fit can return a thickness several times off for a sheet under a pixel
    (3.25 px for a 0.8 px one on a sample sweep), and a band template of the wrong width
    reads the layer's level a pixel off; each candidate width is fitted with its own best
    shift and the total residual decides. All candidates see the same profiles (one
    window, as wide as the widest candidate needs), so their residuals compare like for
    like and the image is sampled once. (Under the blur, or on a table of the sheet's grey,
    a few dozen columns leave the thickness loose: 0.8 px read 0.3-2.3 px, 2.2 px on a dark
    table 4.7-4.9 px on the bench's range frames; see :mod:`foldvision.layer_level`.)"""
    t0 = table.thickness_px
    s = max(table.blur_px, 0.3)
    # an unresolved band's thickness says little (see with_thickness): scan from the blur
    base = max(t0, 0.5 * s)
    cands = np.unique(np.clip(np.concatenate([base * np.geomspace(0.15, 2.0, 8), [t0]]), 0.3, None))
    reach = 4.0
    # one window for every candidate: residuals summed over windows of different widths
    # favour the narrowest template (a 2.2 px layer read as 0.36 px, a 40 px one as 6 px)
    r, Y = _layer_profiles(gray, table, u_cols, float(cands[-1]) + 4 * s + reach + 3)
    rss = [float(np.sum(_layer_scan(r, Y, with_thickness(table, float(tc)), reach, 0.1)[1] ** 2))
           for tc in cands]
    i = int(np.argmin(rss))
    t_best = float(cands[i])
    if 0 < i < len(cands) - 1:          # parabola in log thickness
        y0, y1, y2 = rss[i - 1], rss[i], rss[i + 1]
        l0, l1, l2 = np.log(cands[i - 1: i + 2])
        den = (l0 - l1) * (l0 - l2) * (l1 - l2)
        a = (l2 * (y1 - y0) + l1 * (y0 - y2) + l0 * (y2 - y1)) / den
        b = (l2**2 * (y0 - y1) + l1**2 * (y2 - y0) + l0**2 * (y1 - y2)) / den
        if a > 0:
            t_best = float(np.exp(np.clip(-b / (2 * a), l0, l2)))
    return t_best


def layer_heights(gray: np.ndarray, table: Table, u_cols: np.ndarray, *, reach: float = 4.0,
                  step: float = 0.05):
    """Height of the flat layer's centreline above the table line at ``u_cols`` (px), with
    the rms of each column's fit.

    Where the sheet lies flat on the table, the layer and the table's edge under it move
    together when the table line is off; :func:`column_heights` keeps the edge on the line
    and, for a thin layer, trades the band against the edge (reading a line 1 px off as
    2 px). Here the whole template (edge + band, with the substrate's levels) is shifted by
    c, scanned over +-``reach`` px at ``step`` px and refined by a parabola. (Leaving the two
    amplitudes free was tried: they trade off with c on a thin layer and read the line up
    to 0.9 px off, where the tied template stays within ~0.12 px on the sample sweeps.)
    """
    t, s = table.thickness_px, max(table.blur_px, 0.3)
    r, Y = _layer_profiles(gray, table, u_cols, t + 4 * s + reach + 3)
    c, rms = _layer_scan(r, Y, table, reach, step)
    return c, rms


def _layer_profiles(gray, table, u_cols, half):
    """Grey profiles across the table line at ``u_cols``, from -``half`` to ``half`` px."""
    hyp = np.hypot(1.0, table.slope)
    r = np.arange(-half, half, 0.5)
    px = ((u_cols * (1.0 / hyp))[:, None] + r[None, :] * (table.slope / hyp)).astype(np.float32)
    py = ((table.row0 + u_cols * (table.slope / hyp))[:, None] + r[None, :] * (-1.0 / hyp)).astype(np.float32)
    return r, cv2.remap(gray, px, py, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(float)


@lru_cache(maxsize=64)
def _layer_templates(r_bytes, t, s, B, S, T, reach, step):
    """The shifted layer templates of _layer_scan, centred, and their squared norms.

    They depend on the substrate and the profiles' heights only, not on the image: the
    lift-off's and the tip's level checks share them within a frame, and every frame of a
    scene whose table is given shares them (read-only arrays)."""
    r = np.frombuffer(r_bytes, float)
    cands = np.arange(-reach, reach + 1e-9, step)
    tmpl = _shifted(lambda d: (T - B) * ndtr((-d - 0.5 * t) / s) + (S - B) * _band(d, 0.0, t, s),
                    r, cands)                                                   # (n_c, n_r)
    tc = tmpl - tmpl.mean(axis=1, keepdims=True)
    tcc = np.sum(tc * tc, axis=1)
    for a in (cands, tc, tcc):
        a.flags.writeable = False
    return cands, tc, tcc


def _layer_scan(r, Y, table, reach, step):
    """layer_heights on sampled profiles ``Y`` (n_cols, n_r) at heights ``r``."""
    t, s = table.thickness_px, max(table.blur_px, 0.3)
    lv = table.levels
    B, S, T = lv if all(np.isfinite(lv)) else (0.0, 1.0, 0.0)
    cands, tc, tcc = _layer_templates(np.asarray(r, float).tobytes(), float(t), float(s), float(B),
                                      float(S), float(T), float(reach), float(step))
    # basis [1, template]: residual via the centred template, one matmul for all columns
    Yc = Y - Y.mean(axis=1, keepdims=True)
    proj = (tc @ Yc.T) ** 2 / tcc[:, None]                                      # (n_c, n_cols)
    rss_all = np.sum(Yc * Yc, axis=1)[None, :] - proj
    k = np.minimum(np.maximum(np.argmin(rss_all, axis=0), 1), len(cands) - 2)
    idx = np.arange(Y.shape[0])
    y0, y1, y2 = rss_all[k - 1, idx], rss_all[k, idx], rss_all[k + 1, idx]
    den = y0 - 2 * y1 + y2
    frac = np.where(den > 0, 0.5 * (y0 - y2) / np.where(den > 0, den, 1), 0.0)
    c = cands[k] + step * np.minimum(np.maximum(frac, -1), 1)
    return c, np.sqrt(np.maximum(y1, 0) / len(r))


@dataclass(frozen=True)
class OnsetFit:
    u0: float          # contact position along the table, px
    u0_err: float
    coef: np.ndarray   # A, B, C of v = A x^3 + B x^4 + C x^5
    direction: int     # +1: the sheet rises towards +u from the contact
    rss: float
    n: int

    def height(self, u: np.ndarray) -> np.ndarray:
        x = np.clip(self.direction * (np.asarray(u) - self.u0), 0, None)
        return self.coef[0] * x**3 + self.coef[1] * x**4 + self.coef[2] * x**5


def _onset_rss(du: np.ndarray, vv: np.ndarray, c: np.ndarray, c_singular: float):
    """The least-squares fit of ``vv = b0 + A xs^3 + B xs^4 + C xs^5``, xs = x / scale and
    x = max(du - c, 0), for every trial contact in ``c`` at once: (rss (m,), coefficients
    (m, 4), scale (m,)). ``du`` is the position times the direction; ``c_singular`` the
    least c from which the fit is singular (:func:`_singular_from`).

    The 4 x 4 normal equations are solved per contact, and the residual is then formed
    explicitly: at the least-squares coefficients the rss is stationary, so an error e in
    them moves it by only |X e|^2 (against np.linalg.lstsq, one call per contact, the rss
    agrees to ~1e-14 of itself on the study's touch-downs; in the 200-contact scan a contact
    costs ~9 us, one lstsq call ~110 us, most of it lstsq's checks). Where fewer than three
    distinct positions lie past c (four with none before it) the normal equations are singular;
    there the fit is exact on the positions past c, as lstsq's minimum-norm solution is,
    and the rss is the scatter left about the flat base and within repeated positions."""
    x = du[None, :] - c[:, None]
    np.maximum(x, 0.0, out=x)
    scale = x.max(axis=1)
    np.maximum(scale, 1.0, out=scale)
    xs = x / scale[:, None]
    m, n = xs.shape
    M = np.empty((m, 4, n))
    M[:, 0] = 1.0
    np.multiply(xs, xs, out=M[:, 1])
    M[:, 1] *= xs
    np.multiply(M[:, 1], xs, out=M[:, 2])
    np.multiply(M[:, 2], xs, out=M[:, 3])
    G = M @ M.transpose(0, 2, 1)                                         # (m, 4, 4)
    b = M @ vv                                                           # (m, 4)
    singular = np.flatnonzero(c >= c_singular)
    if singular.size:
        G[singular] = np.eye(4)
    try:
        coef = np.linalg.solve(G, b[..., None])                         # (m, 4, 1)
    except np.linalg.LinAlgError:
        # positions past c that differ by rounding-sized amounts (distinct, so not caught
        # above) make G singular in floating point: lstsq's minimum-norm fit per contact,
        # the reference this batched solve replaces
        coef = np.stack([np.linalg.lstsq(M[j].T, vv, rcond=None)[0] for j in range(m)])[..., None]
    r = vv - (coef.transpose(0, 2, 1) @ M)[:, 0]
    rss = np.einsum("ij,ij->i", r, r)
    for j in singular:
        rss[j], coef[j] = _exact_past(du, vv, float(c[j])), np.nan
    return rss, coef[..., 0], scale


def _singular_from(du: np.ndarray) -> float:
    """The least trial contact c with fewer than three distinct positions past it (the onset
    fit's normal equations are singular from there on); -inf if under four distinct
    positions in all, when a fit with every position past c is singular too."""
    w = np.unique(du)
    return float(w[-3]) if w.size >= 4 else -np.inf


def _exact_past(du, vv, c) -> float:
    """The rss of the onset fit when its cubic passes through every position past ``c``
    (at most three distinct ones): the flat base's scatter and that within each repeated
    position past c."""
    out = 0.0
    past = du > c
    for sel in [~past] + [past & (du == w) for w in np.unique(du[past])]:
        y = vv[sel]
        if y.size:
            out += float(np.sum((y - y.mean()) ** 2))
    return out


def golden_section(f_many: Callable[[list], np.ndarray], lo: float, hi: float, *,
                   iterations: int = 40, depth: int = 3) -> tuple[float, float]:
    """The bracket left by ``iterations`` steps of a golden-section search for a minimum of
    f on [lo, hi]: each step compares f at its two interior points and keeps the side of the
    smaller (the right one on a tie or a NaN).

    ``f_many`` maps a list of points to their values in one call. Every bracket the next
    ``depth`` steps can reach is known in advance (two per step), so their 2^(depth+1) - 2
    points are evaluated together and the steps then walk that tree: the same points and
    the same comparisons as one step at a time (40 steps: 14 calls at depth 3)."""
    done = 0
    while done < iterations:
        k = min(depth, iterations - done)
        pts, level = [], [(lo, hi)]
        for _ in range(k):                  # breadth first: level j's pairs start at 2 (2^j - 1)
            nxt = []
            for l, h in level:
                a, b = h - 0.618 * (h - l), l + 0.618 * (h - l)
                pts += [a, b]
                nxt += [(l, b), (a, h)]
            level = nxt
        vals = f_many(pts)
        node = 0
        for j in range(k):
            at = 2 * (2 ** j - 1) + 2 * node
            if vals[at] < vals[at + 1]:
                hi, node = pts[at + 1], 2 * node
            else:
                lo, node = pts[at], 2 * node + 1
        done += k
    return lo, hi


def fit_onset(u: np.ndarray, v: np.ndarray, direction: int, *, base: float = 0.0) -> OnsetFit:
    """Cubic onset from a flat base: v = b0 + A x^3 + B x^4 + C x^5 past u0, b0 before.

    The free offset b0 absorbs a baseline read a few hundredths of a pixel off, which a
    flat cubic onset would otherwise turn into a contact several pixels away. (A tilted
    local baseline, fitted jointly or in two stages, was tried and measured worse over
    ``foldvision bench vision``: the tilt trades off with the onset.)

    u0 minimises the rss: a scan of 200 trial contacts over the columns' span, then a
    golden section on the best one's neighbours. Trial contacts are fitted together
    (:func:`_onset_rss`, :func:`golden_section`); one lstsq per contact, 283 in all, cost
    ~30 ms a frame on the study's resting ends.
    """
    u = np.asarray(u, float)
    vv = np.asarray(v, float) - base
    if u.shape != vv.shape or u.ndim != 1 or not (np.all(np.isfinite(u)) and np.all(np.isfinite(vv))):
        raise ValueError(f"fit_onset: u and v must be finite 1-D arrays of one length "
                         f"(got shapes {u.shape} and {vv.shape}, base {base})")
    du = direction * u
    c_singular = _singular_from(du)

    def rss_of(u0s):
        return _onset_rss(du, vv, direction * np.asarray(u0s, float), c_singular)

    grid = np.linspace(u.min(), u.max(), 200)
    vals = rss_of(grid)[0]
    i = int(np.argmin(vals))
    lo, hi = golden_section(lambda pts: rss_of(pts)[0], grid[max(i - 2, 0)], grid[min(i + 2, len(grid) - 1)])
    u0 = 0.5 * (lo + hi)
    # profile likelihood: sigma^2 from the residual, curvature of rss in u0
    h = 0.5
    (rss, rp, rm), coefs, scales = rss_of([u0, u0 + h, u0 - h])
    rss = float(rss)
    coef = coefs[0, 1:]
    if not np.all(np.isfinite(coef)):
        # fewer than three columns past u0: lstsq's minimum-norm coefficients, as before
        xs = np.maximum(du - direction * u0, 0.0) / scales[0]
        X = np.stack([np.ones_like(xs), xs**3, xs**4, xs**5], 1)
        coef = np.linalg.lstsq(X, vv, rcond=None)[0][1:]
    coef = coef / scales[0] ** np.arange(3, 6)
    sigma2 = rss / max(len(u) - 4, 1)
    curv = (rp - 2 * rss + rm) / (h * h)
    err = float(np.sqrt(2 * sigma2 / curv)) if curv > 0 else float("inf")
    return OnsetFit(u0=u0, u0_err=err, coef=coef, direction=direction, rss=rss, n=len(u))
