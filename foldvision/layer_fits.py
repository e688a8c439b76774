"""The joint fits of :func:`foldvision.segment.find_table` once the loop has said where the
layer lies: which columns are the layer's and which the bare table's, restarts that escape
the valley of a hidden bottom edge, and the test that a fitted band is the sheet.
"""
from __future__ import annotations

import logging

import numpy as np

from .substrate import column_offsets, fit_layer_line

log = logging.getLogger(__name__)


def fit_from_starts(Y, rows, cols, cm, fit, prior, polarity, bare=None, t_more=(),
                     t_max=np.inf, s_range=None):
    """The joint fit with the thickness prior (None: none), from the free fit's thickness,
    the prior's and ``t_more``; returns (fit, "ok") or (None, reason) (the valley in t is
    long and nearly flat when the bottom edge hides). (Starts with the band a thickness
    above and below were tried: where only the top edge shows, the cost cannot tell them
    apart, and they picked the wrong side as often as not.)"""
    t_starts = [fit.thickness]
    for t0 in ([prior[0]] if prior is not None else []) + [t for t in t_more if np.isfinite(t)]:
        if all(abs(t0 - u) > 0.3 * t0 for u in t_starts):
            t_starts.append(float(t0))
    starts = [(fit.a, t0) for t0 in t_starts]
    if bare is not None and np.any(bare):
        # with the bare table in the fit: its edge, the layer's bottom edge, kept where it
        # is; or the step the fit put at the bottom edge taken for the layer's top edge
        # (a band of the background's grey, its bottom edge on the layer's top, fits as well
        # when the line tilts by t between the layer's columns and the bare table's)
        bare = np.asarray(bare, bool)
        xl, xb = np.mean(cols[~bare]) - cm, np.mean(cols[bare]) - cm
        starts = []
        for t0 in t_starts:
            starts.append((fit.a + 0.5 * (fit.thickness - t0), fit.b, t0))
            # the layer's step as its top edge, the bare table's as the bottom edge: the
            # line through the two groups moved accordingly (its tilt too)
            cl = fit.a + fit.b * xl + 0.5 * (fit.thickness + t0)
            cb = fit.a + fit.b * xb + 0.5 * (fit.thickness - t0)
            b0 = (cb - cl) / (xb - xl) if xb != xl else fit.b
            starts.append((cl - b0 * xl, b0, t0))
    else:
        starts = [(a0, fit.b, t0) for a0, t0 in starts]
    fits = [fit_layer_line(Y, rows, cols, x_mid=cm, a0=a0, b0=b0, t0=t0, s0=fit.sigma,
                           t_prior=prior, bare=bare, s_range=s_range) for a0, b0, t0 in starts]
    fits = [f for f in fits if f.success]
    if fits and all(f.thickness > t_max for f in fits):
        return None, (f"no_table: every fit of the lower layer is thicker "
                      f"({min(f.thickness for f in fits):.1f} px) than the loop above the table "
                      f"allows ({t_max:.1f} px)")
    fits = [f for f in fits if f.thickness <= t_max] or [fit]
    # a band of the background's grey on the table's edge fits as well as the sheet under
    # it: the sheet is the band that stands out from the background (S clipped to the
    # frame's greys, so that a sub-blur trade of S against t does not count); judged on
    # the layer's columns (the bare table's report S = B)
    lay = np.ones(len(cols), bool) if bare is None else ~np.asarray(bare, bool)
    lo, hi = np.percentile(Y, [0.1, 99.9])
    stand = np.array([polarity * (np.clip(np.median(f.levels[f.used & lay, 1]), lo, hi)
                                  - np.median(f.levels[f.used & lay, 0]))
                      if (f.used & lay).any() else np.nan for f in fits])
    top = float(np.max(np.where(np.isfinite(stand), stand, -np.inf)))
    if not top > 0:
        # no start puts a band of the sheet's shade on the table's edge (seen on a 20 px
        # dark band, tilt -3 deg, whose loop suggests 57 px and free fit 1.3 px): no line
        loop = f", the loop above the table suggests {prior[0]:.1f} px" if prior is not None else ""
        return None, (f"no_table: no fit of the lower layer shows a band standing out of the "
                      f"background (thickness starts {', '.join(f'{t:.1f}' for t in t_starts)} px"
                      f"{loop})")
    fits = [f for f, c in zip(fits, stand) if c >= 0.5 * top]
    best = min(fits, key=lambda f: f.cost)
    log.debug("layer thickness %.3f px (starts %s)", best.thickness, t_starts)
    return best, "ok"


def layer_columns(sheet, w: int) -> tuple[float, float]:
    """The columns where the lower layer can lie, from the loop's shape: on the layer's
    side (:func:`foldvision.sheet_above._layer_side`) up to the middle of the loop's span.
    The lift-off is past that middle (the bulb overhangs the lift-off by about its radius,
    under H / 2, and b >= 2 H), and beyond the bulb is the bare table, whose edge lies a
    thickness off the layer's centre. Every column when the side is not known."""
    if sheet.layer_side == 0:
        return -np.inf, np.inf
    mid = 0.5 * (sheet.loop_span[0] + sheet.loop_span[1])
    return (-np.inf, mid) if sheet.layer_side < 0 else (mid, np.inf)


def bare_columns(cols: np.ndarray, sheet, margin: float) -> np.ndarray:
    """Columns of the bare table: past the loop's bulb, on the side away from the layer,
    ``margin`` px clear of the loop (its blurred flank and the profile window's reach)."""
    x0, x1 = sheet.loop_span
    if sheet.layer_side < 0:
        return cols > x1 + margin
    if sheet.layer_side > 0:
        return cols < x0 - margin
    return np.zeros(len(cols), bool)


def from_the_edge(Y, rows, cols, cm, fit, sel, bare, sheet, w, polarity, t_starts, t_max,
                  s_range=None):
    """(fit, columns) of the layer from the frame's edge inwards (see :func:`foldvision.segment.find_table`).

    The outer half of the stretch between the frame's edge and the loop (at least 8
    columns; its outer quarter if no band of the sheet comes out of it), with the bare
    table, is fitted first, from ``t_starts`` too, keeping a band
    that stands out of the background (:func:`fit_from_starts`: with the layer's columns
    at one end of the frame and the bare table's at the other, a band of the background's
    grey, its bottom edge on the layer's top, fits as well with the line tilted by t over
    the frame's width). Where that seed is short (a free end near the frame's edge), the
    fit of every column is the reference instead, if it is a band of the sheet. Each layer column is checked against the reference (its own centre within
    max(4 spread, 0.15 px, t / 4), its residual within 3 times the reference columns'
    median), and the final fit is of the columns that agree and the bare table. (Following
    the run inwards only until three columns in a row disagreed lost the layer where the
    free end lies near the frame's edge: sweep_pet_075um frame 0, 9 columns, b 4% off.)"""
    x0, x1 = sheet.loop_span
    layer = sel & ~bare
    dist = cols if sheet.layer_side < 0 else (w - 1) - cols
    reach = (x0 if sheet.layer_side < 0 else (w - 1) - x1)

    def sheet_band(f, cols_sel):
        return (f is not None and f.success and f.thickness <= t_max
                and stands_out(f, f.used & ~bare[cols_sel], Y[cols_sel], polarity,
                                sheet.mass_per_px))

    # the seed from the outer half of the stretch, or, if no band of the sheet comes out of
    # it, its outer quarter: a resting end lies on the layer beyond the loop's foot and can
    # reach into the outer half (flat_ends' 2 px dark sheet at gap 2.75: its tip 165 px
    # from the frame's edge, the loop seen from 354 px; the one seed column on the doubled
    # layer, 172, held every start in the band of the background's grey, and without it
    # the fit from the same starts finds the sheet; whether it fell in the seed turned on
    # a 14 px shift of the loop's start)
    for frac in (0.5, 0.25):
        seed = layer & (dist <= frac * reach)
        if seed.sum() < 8:
            seed = layer & (dist <= np.sort(dist[layer])[min(7, layer.sum() - 1)])
        both = seed | bare
        f0, _ = fit_from_starts(Y[both], rows[both], cols[both], cm, fit, None, polarity,
                                 bare[both], t_more=t_starts, t_max=t_max, s_range=s_range)
        if sheet_band(f0, both):
            break

    # a seed of fewer than 16 columns (128 px) does not pin the line's tilt against the bare
    # table's far off (sweep_pet_040um frame 0: 8 columns, the line 2.5 px off): the fit of
    # every column comes first then
    order = [(f0, both), (fit, sel)] if seed.sum() >= 16 else [(fit, sel), (f0, both)]
    good = [(f, c) for f, c in order if sheet_band(f, c)]
    if not good:
        return fit, sel
    ref_fit, ref_sel = good[0]
    idx = np.flatnonzero(layer)
    shift, rms = column_offsets(Y[idx], rows[idx], ref_fit, cols[idx] - cm)
    ref = np.isin(idx, np.flatnonzero(ref_sel)[ref_fit.used])
    if ref.sum() < 3:
        return ref_fit, ref_sel
    spread = 1.4826 * np.median(np.abs(shift[ref] - np.median(shift[ref])))
    tol = max(4 * spread, 0.15, 0.25 * ref_fit.thickness)
    agree = (np.abs(shift) < tol) & (rms < 3.0 * np.median(rms[ref]))
    run = np.zeros(len(cols), bool)
    run[idx[agree]] = True
    if run.sum() < 6:
        return ref_fit, ref_sel
    sel2 = run | bare
    f1 = fit_layer_line(Y[sel2], rows[sel2], cols[sel2], x_mid=cm, a0=ref_fit.a, b0=ref_fit.b,
                        t0=ref_fit.thickness, s0=ref_fit.sigma, bare=bare[sel2], s_range=s_range)
    return (f1, sel2) if sheet_band(f1, sel2) else (ref_fit, ref_sel)


def stands_out(fit, layer: np.ndarray, Y: np.ndarray, polarity: int, loop_mass: float) -> bool:
    """Whether the layer's band, over the columns ``layer``, is the sheet: its
    cross-section signal t (S - B) at least 0.4 of the loop's (``loop_mass``; the same
    sheet, and the product is conserved under blur where t and S trade), or, with no loop
    measured, its grey (clipped to the frame's) beyond the background's by a quarter of the
    table's step. A band of the background's grey is no layer."""
    if not layer.any():
        return False
    B, S, T = np.median(fit.levels[layer], axis=0)
    if np.isfinite(loop_mass) and loop_mass > 0:
        return bool(fit.thickness * polarity * (S - B) > 0.4 * loop_mass)
    lo, hi = np.percentile(Y, [0.1, 99.9])
    return bool(polarity * (np.clip(S, lo, hi) - B) > 0.25 * abs(T - B))
