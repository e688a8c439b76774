"""Tip positions -> velocity, speed and the peak speed v*, each with its uncertainty.

:mod:`.velocity`: local quadratics in time on the frames' times, the window chosen from the
data, each position weighted by its own error (:func:`tip_velocity`), and the plain finite
difference kept for comparison (:func:`finite_difference`); :mod:`.peak`: v* and t* with
intervals (:func:`peak_speed`). The choices, and what was measured to make them, are in each
module's docstring.
"""
from .peak import PEAK_BAND, Peak, peak_speed
from .velocity import (MAX_HALF_WINDOW, Velocity, choose_window, finite_difference, local_poly,
                       noise_sigma, segments, tip_velocity, windows)

__all__ = ["tip_velocity", "finite_difference", "peak_speed", "Velocity", "Peak", "segments",
           "windows", "local_poly", "noise_sigma", "choose_window", "MAX_HALF_WINDOW",
           "PEAK_BAND"]
