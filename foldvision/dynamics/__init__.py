"""Unfolding dynamics: the heavy elastica in motion, with contact and friction.

- :mod:`.rod`: the discrete sheet (segments, lumped masses, quadratic bending energy) and
  its initial shape from the theory's fold.
- :mod:`.stepper`: one constrained, contact-aware time step (the scheme is justified there).
- :mod:`.unfold`: :func:`simulate_unfolding`, release to impact, with the peak tip speed.
"""
from .unfold import UnfoldingResult, simulate_unfolding

__all__ = ["UnfoldingResult", "simulate_unfolding"]
