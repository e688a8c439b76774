"""The paper's energy scaling of the unfolding speed, from the computed b_-.

The folded sheet stores bending energy E_b ~ B b / l_eg^2 and potential energy
E_g ~ rho g h w b^2; unfolding turns them into kinetic energy E_k ~ rho h w b v^2. With every
prefactor set to one, as the paper does, E_k = E_b + E_g gives

    v^2 = B / (rho h w l_eg^2) + g b = g l_eg (1 + b / l_eg),

and with b = b_- (the fold that lets go is the one at the flip threshold)
C = v / sqrt(g l_eg) = sqrt(1 + b_- / l_eg) = 2.138 (paper: 2.14). The experiments give
2.92; the scaling is not a mechanics prediction of the prefactor (see the dynamics module).
"""
from __future__ import annotations

import math

from .fold import DEFAULT_N
from .material import G
from .thresholds import flip


def scaling_prefactor(n: int = DEFAULT_N) -> float:
    """C = sqrt(1 + b_- / l_eg) from the computed flip threshold."""
    return math.sqrt(1.0 + flip(n).b)


def unfolding_speed(l_eg: float, prefactor: float | None = None, g: float = G) -> float:
    """v = C sqrt(g l_eg) in m/s for l_eg in m; C defaults to the scaling's own value."""
    if not (l_eg > 0 and math.isfinite(l_eg)):
        raise ValueError(f"l_eg must be a positive length in metres, got {l_eg!r}")
    C = scaling_prefactor() if prefactor is None else float(prefactor)
    return C * math.sqrt(g * l_eg)
