"""Fits of measurements against the theory: friction mu, the speed prefactor C, l_eg per scene.

Each fit returns a :class:`FitResult` (estimate, confidence interval, how the interval was
made, status/success/message, number of observations), never a bare number.
"""
from .l_eg import LEgEstimate, l_eg_from_summary
from .mu import SweepEnd, fit_mu
from .result import FitResult
from .speed import SpeedObservation, fit_speed_exponent, fit_speed_prefactor
