"""Unfolding dynamics: the heavy elastica in motion, with contact and friction.

- :mod:`.rod`: the discrete sheet (segments, lumped masses, quadratic bending energy) and
  its initial shape from the theory's fold.
- :mod:`.stepper`: one constrained, contact-aware time step (the scheme is justified there).
- :mod:`.unfold`: :func:`simulate_unfolding`, release to impact, with the peak tip speed.
- :mod:`.prefactor`: :func:`predicted_prefactor`, C with its error bar, recorded from
  :mod:`.study` (the convergence study, and C against the gap and friction).
"""
from .prefactor import Prefactor, predicted_prefactor
from .unfold import UnfoldingResult, simulate_unfolding

__all__ = ["Prefactor", "UnfoldingResult", "predicted_prefactor", "simulate_unfolding"]
