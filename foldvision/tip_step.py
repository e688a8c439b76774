"""The sheet's free end, read from the column model's upper band (:mod:`.contacts`).

The upper band's fitted amplitude drops from the sheet's to zero where the sheet ends;
that step, located to sub-pixel precision, is the tip. An end resting flat on the layer
(past delta_+) shows as a stretch at height ~t before the tip; its touch-down is then the
mirror image of a lift-off, fitted the same way. What lies at the end but is not the sheet
(a fibre rising from it or lying past it, a speck) is told apart by the end's mechanics:
once down on the layer the sheet is never seen higher again (:func:`descent_amplitude`),
and past its end nothing of it comes back (:func:`returns_at`); a band that leaves the layer
from the end (a fibre rooted there) is one band with the sheet within a blur of it, and the
end then lies anywhere in that stretch (:func:`rooted_span`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from .contacts import ColumnHeights, _geomspace, _shifted
from .fastmedian import median


#: past the end the upper band is gone from every column: the tip is where the amplitude
#: falls under half its plateau and stays there over most (TIP_GONE_FRACTION) of the next
#: TIP_GONE_COLUMNS columns. A speck, a fibre crossing or a noisy column is a dip of a column
#: or two (a 1 px resting end of the vision study, case 10: one column at -0.44 of the
#: plateau 32 px before the end put the tip there, delta 14% of l_eg short), and a speck
#: past the end a bump of as few columns.
TIP_GONE_COLUMNS = 8
TIP_GONE_FRACTION = 0.75


def descent_amplitude(ch: ColumnHeights, direction: int, *, u_guess: float, window: float,
                      landed: float) -> np.ndarray:
    """The upper band's amplitude in tip-side columns ``ch``, read no higher than the
    sheet's lowest height near the end (``direction`` = +1 if the end lies towards +u).

    The end comes down onto the lower layer and, past delta_+, rests on it: once it is
    down, the sheet is never seen higher again. A column past that point whose best band
    sits higher is something else (a fibre rising from the end, a speck over it; on the
    study's thin frames such a band carried the amplitude step 5-8 px past the end): the
    sheet's share of it is the band's amplitude held at the height reached. The end is
    first located on the raw amplitudes (``u_guess``, the farthest it can be: holding
    only ever takes from a band); the lowest height is sought within ``window`` px
    before it (the end's own neighbourhood), among columns where the band is seen (half
    the plateau) and fits as the columns typically do (residual within twice their
    median: a fibre hanging from the loop onto the layer shares its columns with the
    sheet and may be the band they read), as the median of three neighbours (one column
    read low by noise does not hold the rest down), and only counts where the band is
    down on the layer
    (``landed`` px: higher up, a fibre hanging from the loop can read lower than the sheet
    beside it). Columns from that lowest point to ``window`` px past the guess are held;
    the others, and any column whose band lies at or below that height, are unchanged."""
    a = ch.amplitude
    found = _lowest_point(ch, direction, u_guess=u_guess, window=window)
    if found is None:
        return a
    order, j, low, plateau = found
    if low > landed:
        return a
    x, v, ao = direction * ch.u[order], ch.v[order], a[order]
    xg = direction * u_guess
    # (only where a band is seen: the bare layer's noise past the end is no sheet's)
    hold = (np.arange(len(v)) > j) & (x <= xg + window) & (v > low) & (ao >= 0.25 * plateau)
    if not hold.any():
        return a
    held = v.copy()
    held[hold] = low
    out = np.empty_like(held)
    out[order] = held
    # (a band held lower can fit a larger coefficient than the best one; holding only
    # ever takes away)
    return np.minimum(ch.amplitude_at(out), a)


def _lowest_point(ch: ColumnHeights, direction: int, *, u_guess: float, window: float):
    """The lowest height the sheet's band reaches within ``window`` px before ``u_guess``
    (see :func:`descent_amplitude`): (the columns' order towards the end, the index of that
    column in it, the height, the amplitude's plateau), or None."""
    order = np.argsort(direction * ch.u)
    x, v, ao = direction * ch.u[order], ch.v[order], ch.amplitude[order]
    head = ao[: min(len(ao), 10)]
    plateau = median(head) if head.size else np.nan
    if len(v) < 3 or not (plateau > 0 and np.isfinite(u_guess)):
        return None
    xg = direction * u_guess
    p, q, r = v[:-2], v[1:-1], v[2:]             # the median of three neighbours, unsorted
    m3 = np.concatenate([v[:1], np.maximum(np.minimum(p, q), np.minimum(np.maximum(p, q), r)), v[-1:]])
    clean = ch.rms[order] <= 2.0 * median(ch.rms)
    near = (ao >= 0.5 * plateau) & clean & (x >= xg - window) & (x <= xg)
    if not near.any():
        return None
    j = int(np.flatnonzero(near)[np.argmin(m3[near])])
    return order, j, float(m3[j]), float(plateau)


def rooted_span(ch: ColumnHeights, held: np.ndarray, direction: int, u_end: float, *,
                window: float, landed: float, blur: float) -> float:
    """How far (px) before the end read at ``u_end`` the sheet may end instead, where a band
    leaves the layer from the end (0 where none does).

    A fibre rooted at the end and rising from it, or lying across it, shares the end's
    columns with the sheet: within a blur of the height the sheet came down to, the two
    are one band in a column, and :func:`descent_amplitude` cannot take the fibre's share
    away there; the step then falls where the fibre has risen clear of that height, not
    where the sheet ends (study case 1: a 0.5 px end, a 1 px fibre rooted at its tip, the
    end read 4.5 px past it at 7 sigma). That is what the columns just past the end say:
    the band there is still strong (half the plateau, as in :func:`returns_at`) but lies
    above the sheet's lowest height, at which nothing is left (``held``, the amplitude
    read at that height, under half the plateau). The sheet, once down on the layer, never
    rises again, so it ended between its lowest point and ``u_end``: anywhere in that
    stretch for all the columns can tell. ``blur``: the edges' blur (px)."""
    found = _lowest_point(ch, direction, u_guess=u_end, window=window)
    if found is None:
        return 0.0
    order, j, low, plateau = found
    if low > landed:
        return 0.0
    x = direction * ch.u[order]
    xe = direction * u_end
    # (from half a blur past the end: a column at the fall's middle reads half the sheet
    # whatever lies beyond it)
    s = max(blur, 0.3)
    past = np.flatnonzero((x > xe + 0.5 * s) & (x <= xe + 2.0 * s + 1.0))[:2]
    if past.size < 2:
        return 0.0
    raw, kept, v = ch.amplitude[order][past], np.asarray(held, float)[order][past], ch.v[order][past]
    if not np.all((raw >= 0.5 * plateau) & (kept < 0.5 * plateau) & (v > low)):
        return 0.0
    return float(max(xe - x[j], 0.0))


def locate_tip(u: np.ndarray, amplitude: np.ndarray, direction: int) -> tuple[float, float]:
    """Where the upper band's amplitude falls to half its plateau for good, walking towards
    the end (``direction`` = +1 if the end lies towards +u); see TIP_GONE_COLUMNS. Returns
    (u_tip, uncertainty)."""
    order = np.argsort(direction * u)
    uu, aa = u[order], amplitude[order]
    head = aa[: min(len(aa), 10)]              # the sheet is surely there, by the foot
    plateau = median(head)
    if not plateau > 0:
        return float("nan"), float("nan")
    # the first columns can miss a steeply landing sheet (above their height range): start
    # where the band is first seen
    seen = np.flatnonzero(aa >= 0.5 * plateau)
    if seen.size == 0:
        return float("nan"), float("nan")
    low = aa < 0.5 * plateau
    # the fraction of low columns in each run of TIP_GONE_COLUMNS (fewer at the window's end)
    k = TIP_GONE_COLUMNS
    csum = np.concatenate([[0], np.cumsum(low)])
    stop = np.minimum(np.arange(aa.size) + k, aa.size)
    gone = (csum[stop] - csum[:-1]) >= TIP_GONE_FRACTION * (stop - np.arange(aa.size))
    below = np.flatnonzero(low & gone & (np.arange(aa.size) > seen[0]))
    if below.size == 0:
        return float("nan"), float("nan")
    j = below[0]
    a0, a1 = aa[j - 1], aa[j]
    f = (a0 - 0.5 * plateau) / max(a0 - a1, 1e-12)
    ut = uu[j - 1] + f * (uu[j] - uu[j - 1])
    noise = 1.4826 * median(np.abs(head - plateau))
    slope = abs(a0 - a1) / max(abs(uu[j] - uu[j - 1]), 1e-9)
    return float(ut), float(max(noise / max(slope, 1e-9), 0.05))


def returns_at(u: np.ndarray, amplitude: np.ndarray, direction: int, u_tip: float) -> float:
    """How far past the end at ``u_tip`` (px) the upper band's amplitude first comes back
    to half its plateau (as :func:`locate_tip` reads it); inf where it does not. Past the
    end there is no sheet: a band seen again there is something else (a fibre lying
    across the layer, a speck), and a step fitted across it puts the end at that object's
    far side (on a stress render with ten fibres, 7.5 px past a 1.3 px sheet's end)."""
    order = np.argsort(direction * np.asarray(u, float))
    x = direction * (np.asarray(u, float)[order] - u_tip)
    a = np.asarray(amplitude, float)[order]
    plateau = median(a[:10]) if a.size else np.nan
    if not plateau > 0 or a.size < 2:
        return float("inf")
    # on two neighbouring columns: anything lying there is wider than a column once
    # blurred, while noise lifts single columns (a thin sheet's bare layer at 5% noise
    # reads 0.4 of the plateau here and there)
    up = a >= 0.5 * plateau
    back = (x[:-1] > 0) & up[:-1] & up[1:]
    return float(x[:-1][back].min()) if back.any() else float("inf")


@dataclass(frozen=True)
class TipStep:
    """The end of the upper band, from the step of its amplitude along the table."""

    success: bool
    message: str
    u_end: float       # px along the table: the centreline's end
    u_err: float       # one sigma, from the fit's profile
    width: float       # the step's width (blur and the cap's projection), px
    plateau: float     # the amplitude just before the end
    floor: float       # the amplitude past it (the model's bias where no band is, ~0)


def fit_tip_step(u: np.ndarray, amplitude: np.ndarray, direction: int, u_guess: float, *,
                 half_window: float, width: float | None = None,
                 before: float | None = None, after: float | None = None) -> TipStep:
    """Fit ``floor + (plateau - floor) * Phi((u_end - x) / w)``, x = direction * u, to the upper
    band's amplitude within ``half_window`` of ``u_guess``.

    A band's square end, blurred by the PSF and seen in columns, fades over its cap's
    projection and the blur symmetrically about the centreline's end, so the step's middle
    is the end whatever its width; a fixed fraction of a plateau read far from the end is not
    (near a grazing end the upper band shares its columns with the layer and its fitted
    amplitude sags, putting a half-plateau threshold a pixel or more short). The plateau and
    floor are linear; u_end and w are scanned and the best refined by a parabola.

    ``width`` fixes w (the blur); ``before`` limits the window on the sheet's side to that
    many px before ``u_guess``, so that only the end's own fall is fitted; ``after`` the
    same past it (where something else is seen again past the end: :func:`before_return`).
    """
    x = direction * np.asarray(u, float)
    a = np.asarray(amplitude, float)
    xg = direction * u_guess
    lo_side = half_window if before is None else before
    hi_side = half_window if after is None else min(after, half_window)
    sel = (x - xg >= -lo_side) & (x - xg <= hi_side)
    x, a = x[sel], a[sel]
    if x.size < 8 or hi_side <= 0:
        return TipStep(False, "too few columns about the end", np.nan, np.nan, np.nan, np.nan, np.nan)
    ends = np.arange(xg - 0.6 * min(lo_side, half_window), xg + 0.6 * hi_side, 0.1)
    widths = _geomspace(0.3, max(1.0, 0.5 * half_window), 16) if width is None else np.array([width])
    # ndtr((e - x) / w) for every end, width and column (n_e, n_w, n_x); on uniform column
    # and end grids it is gathered from one 1-D evaluation per width
    # (gathered as (n_w, n_x, n_e): the sums over the columns run along its middle axis,
    # in that memory order, then the (n_w, n_e) sums are turned to (n_e, n_w); summing the
    # transposed view along its last, strided axis cost ~3 times as much)
    phi = _shifted(lambda d: ndtr(d[None] / widths.reshape((-1,) + (1,) * np.ndim(d))),
                   ends, x)
    # linear in (floor, plateau - floor): closed-form 2-parameter least squares per cell
    n = x.size
    sp = phi.sum(axis=1).T
    spp = np.einsum("wxe,wxe->ew", phi, phi)
    sa, spa = a.sum(), np.einsum("wxe,x->ew", phi, a)
    det = n * spp - sp * sp
    det = np.where(np.abs(det) > 1e-12, det, np.nan)
    step = (n * spa - sp * sa) / det
    floor = (sa - step * sp) / n
    rss = (a @ a) - floor * sa - step * spa            # |a|^2 - coef . X^T a
    rss = np.where(np.isfinite(rss) & (step > 0), rss, np.inf)
    i, j = np.unravel_index(int(np.argmin(rss)), rss.shape)
    if not np.isfinite(rss[i, j]):
        return TipStep(False, "no step in the upper band's amplitude", np.nan, np.nan, np.nan, np.nan, np.nan)
    prof = rss[:, j]
    ii = min(max(int(i), 1), len(ends) - 2)
    y0, y1, y2 = prof[ii - 1], prof[ii], prof[ii + 1]
    den = y0 - 2 * y1 + y2
    h = ends[1] - ends[0]
    frac = 0.5 * (y0 - y2) / den if np.isfinite(den) and den > 0 else 0.0
    e = ends[ii] + h * min(max(float(frac), -1.0), 1.0)
    s2 = rss[i, j] / max(n - 4, 1)
    err = float(np.sqrt(2 * s2 * h * h / den)) if np.isfinite(den) and den > 0 else float("inf")
    at_edge = i in (0, len(ends) - 1)
    return TipStep(not at_edge, "ok" if not at_edge else "the step lies at the window's edge",
                   float(direction * e), err, float(widths[j]), float(floor[i, j] + step[i, j]),
                   float(floor[i, j]))


#: the stretch a grazing end's sag is judged on reaches this many columns further back than
#: the symmetric middle's own blurred fall (2 blurs and a pixel), so that a step there, a
#: distractor's, has columns of the sheet's plateau before it
SAG_MARGIN_COLUMNS = 2.0
#: the sag's end is bisected to this (px; each trial a fixed-width step fit, 6-8 of them
#: for the 3-10 px a ramp reaches past the refit's reading)
SAG_TOLERANCE_PX = 0.05


def sag_bias(u: np.ndarray, amplitude: np.ndarray, direction: int, step: TipStep, sym: TipStep, *,
             width: float, half_window: float, before: float, after: float) -> float | None:
    """The one-sided refit's offset (px, along ``direction``) on the sag its columns show
    before the end, where a sag explains why its two readings differ; None where the
    columns cannot tell a sag from something else at the end.

    ``step``: the one-sided refit of the end's own fall with the blur's ``width`` (its
    other arguments, ``half_window``, ``before``, ``after``, as it was fitted); ``sym``: the
    symmetric step's middle, which was its first guess. Near a GRAZING end the upper band
    shares its columns with the layer ever more as it comes down, so its amplitude declines
    steadily towards the end (a ramp) before the blur-wide fall; that drags the symmetric
    middle short of the end (only short). A fibre or a speck at the end adds a band of its
    own instead: a stretch at its own level, entered by a blur-wide step where the sheet
    ends. On the stretch from the symmetric middle's fall to the refit's, a ramp that
    declines towards the end and fits at least as well as any blur-wide step is the sag;
    anything else (a step fits better, too few columns, the symmetric middle past the
    refit) is for the image undecided. Where it is the sag, the refit's flat plateau still
    reads it short: the offset is how far before the end the refit reads on the noiseless
    ramp and fall measured there, at the same columns and window (negative: short)."""
    x = direction * np.asarray(u, float)
    a = np.asarray(amplitude, float)
    e1, es = direction * step.u_end, direction * sym.u_end
    s = max(width, 0.3)
    if not es < e1:
        return None
    lo, hi = es - (2.0 * s + 1.0) - SAG_MARGIN_COLUMNS, e1 - 2.0 * s
    m = (x >= lo) & (x <= hi)
    if m.sum() < 5:
        return None
    xx, aa = x[m] - e1, a[m]
    slope, level = np.polyfit(xx, aa, 1)                 # the ramp: level at the refit's end
    if not slope < 0:
        return None
    rss_ramp = float(np.sum((aa - (level + slope * xx)) ** 2))
    # the best blur-wide step on the same columns (floor + height * Phi), closed form per
    # position; positions with a blur of columns either side
    ends = np.arange(xx.min() + s, xx.max() - s + 1e-9, 0.1)
    if ends.size == 0:
        return None
    phi = ndtr((ends[:, None] - xx[None]) / s)
    n = xx.size
    sp, spp, sa, spa = phi.sum(1), (phi * phi).sum(1), aa.sum(), phi @ aa
    det = n * spp - sp * sp
    ok = np.abs(det) > 1e-12
    height = np.where(ok, (n * spa - sp * sa) / np.where(ok, det, 1.0), 0.0)
    floor = (sa - height * sp) / n
    rss_step = (aa @ aa) - floor * sa - height * spa
    rss_step = np.where(ok & (height > 0), rss_step, np.inf)
    if rss_step.min() < rss_ramp:
        return None
    # the end that would make the refit read where it did on that ramp, cut off by the
    # blurred fall there: between the reading and where the ramp meets the floor (past
    # that the model has no band left to end), by bisection on the refit's reading of the
    # model. Where no end there makes the refit read as far as it did, the ramp does not
    # describe this fall (it is sharper than a sag's), and the image is undecided again.
    # (Taking the refit's offset with the end at its own reading was tried: on own renders
    # of grazing ends drawn thicker than their end height, 92 with a sag, it covered 0.935
    # of their tips at 2 sigma, this 0.978-1.000; letting a trial end walk on past the
    # ramp's reach made the offset depend on how many steps it was given)
    reach = (level - step.floor) / -slope

    def short_of_reading(d):
        """The refit's reading on the model ending ``d`` px past the reading, minus it."""
        model = step.floor + (np.maximum(level + slope * (x - e1) - step.floor, 0.0)
                              * ndtr((e1 + d - x) / s))
        f = fit_tip_step(u, model, direction, sym.u_end, half_window=half_window, width=width,
                         before=before, after=after)
        return direction * f.u_end - e1 if f.success else np.nan

    if not reach > 0:
        return None
    r0 = short_of_reading(0.0)
    if not np.isfinite(r0):
        return None
    if r0 >= 0.0:
        return 0.0                      # the model's own end already reads no shorter
    if not short_of_reading(reach) >= 0.0:
        return None
    lo_d, hi_d = 0.0, reach
    while hi_d - lo_d > SAG_TOLERANCE_PX:
        mid = 0.5 * (lo_d + hi_d)
        r = short_of_reading(mid)
        if not np.isfinite(r):
            return None
        lo_d, hi_d = (mid, hi_d) if r < 0.0 else (lo_d, mid)
    return float(-0.5 * (lo_d + hi_d))
