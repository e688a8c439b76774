"""How many soft folds a sheet can hold: rectangular strips and circular sheets (crepes).

Strip (the paper's rule): one fold uses between l_- = delta_- + b_- (4.78 l_eg) and
l_+ = delta_+ + b_+ (7.17 l_eg) of sheet, so a strip of length L holds between L / l_+ and
L / l_- folds; the integer bounds are the nearest integers to those ratios.

Disc (derived here; the paper's SI is not available, see theory/README.md): folding halves
the sector angle, alpha_n = pi / 2^(n-1) after n folds. The n-th fold's loop runs along the
fold line (a diameter, 2R, for the first fold; a radius, R, after that) and takes a strip
of sheet one fold-length l_f wide across it. The fold is stable only if that strip fits in
the sector being folded: area alpha_(n-1) R^2 / 2 >= (fold-line length) x l_f. Both the
first fold (pi R^2 >= 2 R l_f) and every later one ((pi / 2^(n-2)) R^2 / 2 >= R l_f) give

    2^max(n-1, 1) <= pi R / l_f,   so   n_max = floor(1 + log2(pi R / l_f)) if pi R >= 2 l_f,
                                          n_max = 0 otherwise,

bounded between l_f = l_+ (fewest folds) and l_f = l_- (most).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .fold import DEFAULT_N
from .thresholds import fold_length_range


@dataclass(frozen=True)
class FoldCountBounds:
    """Bounds on the fold count: continuous values and the integers they give."""

    lower: float       # with the longest fold (delta_+ + b_+)
    upper: float       # with the shortest fold (delta_- + b_-)
    n_min: int
    n_max: int

    def admits(self, count: int) -> bool:
        return self.n_min <= count <= self.n_max


def _check_ratio(name: str, value: float) -> float:
    v = float(value)
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"{name} must be a positive ratio to l_eg, got {value!r}")
    return v


def strip_fold_bounds(L_over_l: float, n: int = DEFAULT_N) -> FoldCountBounds:
    """Fold-count bounds for a strip of length L (paper, Fig. 3c)."""
    L = _check_ratio("L_over_l", L_over_l)
    short, long_ = fold_length_range(n)
    lo, hi = L / long_, L / short
    return FoldCountBounds(lo, hi, int(round(lo)), int(round(hi)))


def _disc_count(R: float, l_f: float) -> tuple[float, int]:
    ratio = math.pi * R / l_f
    if ratio < 2.0:
        return 0.0 if ratio < 1.0 else math.log2(ratio), 0
    cont = 1.0 + math.log2(ratio)
    return cont, int(math.floor(cont))


def disc_fold_bounds(R_over_l: float, n: int = DEFAULT_N) -> FoldCountBounds:
    """Fold-count bounds for a circular sheet of radius R (paper, Fig. 3d; derivation above).

    ``lower``/``upper`` are 1 + log2(pi R / l_f) for the two fold lengths (the continuous
    count; below pi R / l_f = 2 no fold fits and the integer bound is 0).
    """
    R = _check_ratio("R_over_l", R_over_l)
    short, long_ = fold_length_range(n)
    lo, n_lo = _disc_count(R, long_)
    hi, n_hi = _disc_count(R, short)
    return FoldCountBounds(lo, hi, n_lo, n_hi)
