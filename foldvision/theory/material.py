"""Material: bending stiffness and the elasto-gravity length l_eg = (B / rho g w h)^(1/3).

SI units in and out. The width w cancels from l_eg (B is proportional to w), so it is
optional; it is needed only for B itself.
"""
from __future__ import annotations

import math

G = 9.81  # m / s^2


def _positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return v


def _poisson(nu: float) -> float:
    try:
        v = float(nu)
    except (TypeError, ValueError):
        raise ValueError(f"poisson_ratio must be a number, got {nu!r}") from None
    if not (-1.0 < v <= 0.5):
        raise ValueError(f"poisson_ratio must lie in (-1, 0.5] for an isotropic solid, got {nu!r}")
    return v


def bending_stiffness(youngs_modulus: float, thickness: float, width: float,
                      poisson_ratio: float = 0.0) -> float:
    """B = E h^3 w / 12 (1 - nu^2), in N m^2 (plate bending of a strip of width w)."""
    E = _positive("youngs_modulus", youngs_modulus)
    h = _positive("thickness", thickness)
    w = _positive("width", width)
    nu = _poisson(poisson_ratio)
    return E * h**3 * w / (12.0 * (1.0 - nu * nu))


def elastogravity_length(youngs_modulus: float, thickness: float, density: float,
                         poisson_ratio: float = 0.0, g: float = G) -> float:
    """l_eg = (E h^2 / 12 (1 - nu^2) rho g)^(1/3), in m (paper, Eq. 1, with w cancelled).

    >>> round(elastogravity_length(4.76e9, 40e-6, 1390, 0.3) * 100, 2)   # PET, cm
    3.71
    """
    E = _positive("youngs_modulus", youngs_modulus)
    h = _positive("thickness", thickness)
    rho = _positive("density", density)
    nu = _poisson(poisson_ratio)
    g = _positive("g", g)
    return (E * h * h / (12.0 * (1.0 - nu * nu) * rho * g)) ** (1.0 / 3.0)


def elastogravity_length_from_rigidity(bending_rigidity_per_width: float,
                                       areal_weight: float) -> float:
    """l_eg = (G / W)^(1/3) from the bending rigidity per width G = B / w (N m) and the
    areal weight W = rho g h (N / m^2): Peirce's bending length is exactly l_eg."""
    Gw = _positive("bending_rigidity_per_width", bending_rigidity_per_width)
    W = _positive("areal_weight", areal_weight)
    return (Gw / W) ** (1.0 / 3.0)
