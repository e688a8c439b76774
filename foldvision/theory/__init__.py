"""Heavy-elastica theory of soft folds (no OpenCV, no matplotlib here).

Lengths are in units of the elasto-gravity length l_eg unless a name says otherwise.

- :mod:`.material`: bending stiffness, l_eg from the material.
- :mod:`.fold`: one fold for a given gap, free length or end angle (spectral Newton).
- :mod:`.branch`: the fold family by pseudo-arclength continuation.
- :mod:`.thresholds`: flip, flat end, area maximum, gap limit point, slip(mu).
- :mod:`.speed`, :mod:`.stacking`: the paper's scalings and fold-count bounds.
- :mod:`.cantilever`, :mod:`.cantilever_fit`: the Peirce test, forward and inverse.
"""
from .branch import FoldBranch, fold_branch
from .cantilever import (CantileverSolution, greenhill_beta, greenhill_length,
                         peirce_bending_length, peirce_rigidity, solve_cantilever)
from .cantilever_fit import CantileverFit, CantileverInversion, cantilever_l_eg_from, fit_cantilever
from .fold import FoldSolution, solve_fold
from .material import bending_stiffness, elastogravity_length, elastogravity_length_from_rigidity
from .speed import scaling_prefactor, unfolding_speed
from .stacking import FoldCountBounds, disc_fold_bounds, strip_fold_bounds
from .thresholds import (Threshold, all_thresholds, area_maximum, flat_end, flip,
                         fold_length_range, gap_limit, mu_flip_only, mu_from_slip_gap, slip,
                         slip_gap)

__all__ = [
    "CantileverFit", "CantileverInversion", "CantileverSolution", "cantilever_l_eg_from",
    "fit_cantilever", "greenhill_beta", "greenhill_length", "peirce_bending_length",
    "peirce_rigidity", "solve_cantilever",
    "FoldBranch", "FoldCountBounds", "FoldSolution", "Threshold", "all_thresholds",
    "area_maximum", "bending_stiffness", "disc_fold_bounds", "elastogravity_length",
    "elastogravity_length_from_rigidity", "flat_end", "flip", "fold_branch",
    "fold_length_range", "gap_limit", "mu_flip_only", "mu_from_slip_gap", "scaling_prefactor",
    "slip", "slip_gap", "solve_fold", "strip_fold_bounds", "unfolding_speed",
]
