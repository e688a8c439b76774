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
sheet's by half of it: midway between one sheet and two.
"""
from __future__ import annotations

import numpy as np

from .substrate import _design, _project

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
