"""Fits of measurements against the theory: friction mu, the speed prefactor C, l_eg per scene.

l_eg from the shape of fold frames at their measured gaps lives in :mod:`.shape_l_eg` (the
pipeline's ``fit_l_eg`` stage writes its ``results.l_eg_fit``, which :mod:`.l_eg` reads).

Each fit returns a :class:`FitResult` (estimate, confidence interval, how the interval was
made, status/success/message, number of observations), never a bare number.
"""
from .l_eg import LEgEstimate, l_eg_from_summary
from .mu import SweepEnd, fit_mu
from .result import FitResult
from .speed import SpeedObservation, fit_speed_exponent, fit_speed_prefactor
