"""The axial force a thick sheet's fold carries because its end rests one thickness up.

The local heavy elastica near the lift-off (:mod:`foldvision.onset`) has a first integral.
With B theta'' = -N_y cos(theta) + N_x sin(theta), N_y' = w g and y' = sin(theta),
multiplying by theta' and integrating along the free loop gives

    B theta'^2 / 2 + N_y sin(theta) + N_x cos(theta) - w g y = const = N_x

(the constant read at the free contact: theta = theta' = y = 0). At the loop's free end
there is no moment (theta' = 0); it lies on the lower layer at angle theta_1 and height
e above the layer's centreline, pushed up by R = N_y(b):

    N_x (1 - cos theta_1) = R sin(theta_1) - w g e.

A fold's end arrives turned over, theta_1 near pi, where the reaction's share vanishes
(sin theta_1 ~ 0) and 1 - cos theta_1 ~ 2: the end's height alone leaves a compression
N_x = -w g e / 2. The end of a sheet of thickness t rests on that sheet's own lower layer,
e = t = 2 h, so in the onset family's nu = N_x lambda^2 / B, with w g / B = 1 / l_eg^3 and
lambda^3 / l_eg^3 = kappa = lambda / (b (1 - f)) (the loop's vertical statics,
:func:`foldvision.onset.kappa_from_statics`, b the free length, f the end's share of the
loop's weight):

    nu = -kappa h / lambda = -h / (b (1 - f)).

Over the theory's fold family (gaps 1.3, 1.8, 2.4 l_eg) this is -0.025 to -0.032 at
t = 0.2 l_eg and -0.044 to -0.056 at 0.35, against the solved end-height part
-e lambda^2 / (1 - cos theta_1) of -0.027 to -0.031 and -0.048 to -0.053
(``tests/test_band_prior.py``); the end's friction, the R cot(theta_1 / 2) part (-0.031 to
0 there, shrinking as the end rises), stays inside the prior's width, as before. A prior centred on 0 instead pulled
a thick band's nu up by up to 1.4 of its sigma, and the lift-off, which trades with nu
over the short rise, early: the more so the noisier the edge (the study's band lift-offs
leaned negative with thickness, on the true table line too).
"""
from __future__ import annotations

from .onset import END_REACTION_FRACTION


def nu_end_height(half_thickness: float, free_length: float,
                  end_reaction_fraction: float = END_REACTION_FRACTION[0]) -> float:
    """The onset family's nu due to the end resting 2 ``half_thickness`` above the lower
    layer's centreline, for a free loop ``free_length`` long (same units); 0 when either
    is not a positive finite number (no end height known: the prior stays centred on 0)."""
    h, b = float(half_thickness), float(free_length)
    if not (h > 0 and b > 0 and h < float("inf") and b < float("inf")):
        return 0.0
    return -h / (b * (1.0 - end_reaction_fraction))
