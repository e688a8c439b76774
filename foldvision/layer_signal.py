"""Where a second sheet lies on the lower layer: its columns, by their cross-section signal.

The lower layer alone carries one sheet's cross-section signal t (S - B) in every column
(grey x px; the blur spreads it but does not change it). Where the free end rests on the
layer, or its tail hangs a few pixels above it inside the profile window, the column holds
two sheets: twice that signal, in a band that sits nearly where the layer's does (the
resting end's centre is one thickness above the layer's, under a blur for a thin sheet).
A template fitted to such columns as if they were the layer alone takes the doubled signal
for a thicker band of a fainter grey (the sub-blur trade of t against S): on a 0.52 px
bright sheet whose free end lies on 120 px of the layer the joint fit read 2.0 px, its line
0.36 px high, and the resting stretch then read as bare layer downstream. The offsets of
those columns from the line (a quarter-thickness) and their fit residuals give them away no
better than the noise does; their signal does.

A resolved band shows a second sheet as a band a thickness off its own, which its offsets
and residuals catch (:func:`foldvision.layer_fits.from_the_edge`); the template's grey there
stays the sheet's, the signal is not doubled and nothing is dropped (none of the study's
frames thicker than two blurs has a column dropped).

One sheet's signal is the median over the layer's columns (the layer alone is most of
them: where a free end lies on most of the visible layer, the median is two sheets' and
nothing is dropped, as before). Not the free loop's: where the sheet's grey is the table's
the template's t (S - B) is no longer the sheet's signal (the layer's bottom edge is lost,
and a misread t moves the step's share into it: 0.34 for a loop's 0.20, the study's case
132). A column holds a second sheet where its signal, smoothed over three neighbouring
columns (a resting end covers a stretch; a speck or a noisy column is one), exceeds one
sheet's by half of it: midway between one sheet and two. No margin for the noise: a column
of the layer alone dropped costs the fit a column, one of two sheets kept biases it (with
a margin of three scatters of a median of three, a 0.45 px sheet under 1.4 px of blur lost
3 columns of 90 where it had lost 12 to its noise, but a 0.5 px dark sheet at 4% noise kept
its resting end, its line 0.25 px off at the lift-off, and the study's case 169 read
0.74 px thick, its line 0.05 px high)
"""
from __future__ import annotations

import numpy as np

from .layer_fits import stands_out
from .substrate import _design, _project, fit_layer_line

#: a column's signal over one sheet's at which it counts as holding two (midway)
DOUBLED_RATIO = 1.5


def column_signal(Y, rows, cols, x_mid: float, fit, bare, polarity: int) -> np.ndarray:
    """Each column's cross-section signal under the joint fit's template: its thickness
    times the column's own sheet contrast, in the sheet's polarity (grey x px).

    The levels are solved with the sheet's grey free: held to the greys a pixel can hold
    (the fit's bound on the sub-blur slide) a template at the thickness floor caps the
    product at t (1 - B), and the columns under the loop, where the layer shows alone, then
    read 2-3 times the median one (the study's case 80, its fit at 0.05 px before a restart)."""
    centre = fit.a + fit.b * (np.asarray(cols, float) - x_mid)
    lv, _ = _project(np.asarray(Y, float), _design(np.asarray(rows, float), centre,
                                                   fit.thickness, fit.sigma, bare))
    return polarity * fit.thickness * (lv[:, 1] - lv[:, 0])


def doubled_columns(sig: np.ndarray, cols: np.ndarray, layer: np.ndarray) -> np.ndarray:
    """Mask over ``cols`` of the layer columns (``layer``) whose signal ``sig``
    (:func:`column_signal`) says a second sheet lies there (see the module docstring)."""
    out = np.zeros(len(cols), bool)
    idx = np.flatnonzero(layer)
    if idx.size < 6:
        return out
    idx = idx[np.argsort(cols[idx])]
    sig = np.asarray(sig)[idx]
    one = float(np.median(sig))
    if not one > 0:
        return out
    # running median of three along the layer (ends: the median of the two there are)
    padded = np.concatenate([sig[:1], sig, sig[-1:]])
    smooth = np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), axis=0)
    out[idx] = smooth > DOUBLED_RATIO * one
    return out


def without_second_sheet(Y, rows, cols, cm, fit, sel, bare, polarity, loop_mass, s_range,
                         grey_range):
    """(fit, columns) refitted without the layer columns where a second sheet lies on the
    layer (the free end's resting stretch or its low tail: twice one sheet's cross-section
    signal: see the module docstring), which the template would take for a thicker,
    fainter band; as it was where none does or the fit fails. ``loop_mass``: the free loop's
    cross-section signal (a refit must still show the sheet, :func:`stands_out`);
    ``s_range``: the joint fit's bound on the sheet's grey or None; ``grey_range``: the
    greys a pixel can hold (:func:`foldvision.segment._grey_range`)."""
    # again with each refit's template: the doubled stretch's signal, read through a
    # template that took it in, is split between t and S (a 0.4 px sheet: 2.0 px read
    # after one pass, 1.2 px after the next)
    lo_g, hi_g = grey_range
    for _ in range(3):
        if not fit.success:
            return fit, sel
        idx = np.flatnonzero(sel)
        lay = fit.used & ~bare[idx]
        if s_range is None and lay.any() and not lo_g <= np.median(fit.levels[lay, 1]) <= hi_g:
            # a template slid to a grey no pixel holds is not the layer's (its signal is
            # split anyhow): the fit is redone with the grey bounded, and checked then
            # (rescued here, the study's case 80 kept a 0.76 px band for 0.99, 0.1 px low)
            return fit, sel
        sig = column_signal(Y[idx], rows[idx], cols[idx], cm, fit, bare[idx], polarity)
        dbl = doubled_columns(sig, cols[idx], lay)
        if not dbl.any() or (lay & ~dbl).sum() < 6:
            return fit, sel
        sel2 = sel.copy()
        sel2[idx[dbl]] = False
        f2 = fit_layer_line(Y[sel2], rows[sel2], cols[sel2], x_mid=cm, a0=fit.a, b0=fit.b,
                            t0=fit.thickness, s0=fit.sigma, bare=bare[sel2], s_range=s_range)
        if not (f2.success and stands_out(f2, f2.used & ~bare[sel2], Y[sel2], polarity,
                                          loop_mass)):
            return fit, sel
        fit, sel = f2, sel2
    return fit, sel
