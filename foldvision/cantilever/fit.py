"""Peirce's bending length and the heavy elastica fitted to the centreline, with its error bar.

Peirce: c = L (cos(theta/2) / (8 tan theta))^(1/3) from the overhang L and the chord angle
theta, and given the areal weight W the rigidity per width G = W c^3 (ASTM D1388, the
reference tool's formula). The elastica: :func:`~foldvision.theory.fit_cantilever` with the
known clamp angle and the measured L, l_eg's one-sigma error from :func:`fit_uncertainty`,
and the rigidity per width W l_eg^3.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .result import NAN
from .robust import corr_lags

#: floor on a systematic error of the centreline across the line (px): the centroid's own
#: sampling bias on an exactly rendered band is ~0.01 px; twice that bounds it
SIGMA_SYS_PX = 0.02
MAX_FIT_POINTS = 400


def peirce(L: float, chord: float, areal_weight: float | None, mm_per_px: float):
    """(bending length px, rigidity per width N m, messages) from the overhang ``L`` (px) and
    the chord angle ``chord`` (rad); NaN where the chord angle is outside (0, 90) deg."""
    from ..theory import peirce_bending_length, peirce_rigidity

    msgs = []
    c_px = G = NAN
    if 0.0 < chord < math.pi / 2:
        c_px = peirce_bending_length(L, chord)
        if areal_weight is not None:
            G = peirce_rigidity(areal_weight, L * mm_per_px * 1e-3, chord)
    else:
        msgs.append(f"Peirce needs a chord angle in (0, 90) deg, got {math.degrees(chord):.2f}")
    return c_px, G, msgs


def thin_points(pts: np.ndarray, n_max: int = MAX_FIT_POINTS) -> np.ndarray:
    """At most ``n_max`` of the points, evenly spread along them (ends kept)."""
    if len(pts) > n_max:
        sel = np.linspace(0, len(pts) - 1, n_max).round().astype(int)
        pts = pts[sel]
    return pts


@dataclass(frozen=True)
class ElasticaFit:
    l_eg: float = NAN          # px
    l_eg_err: float = NAN      # one-sigma, px
    rms: float = NAN           # point-to-curve residual, px
    status: int = -1           # fit_cantilever's status; -1 not run
    message: str = "not run"
    uncertainty: dict = field(default_factory=dict)


def fit_elastica(pts: np.ndarray, L: float, alpha_deg: float, sig_L: float,
                 sig_clamp: float) -> ElasticaFit:
    """The heavy elastica through ``pts`` (clamp frame, px: x along the overhang, y up, the
    clamp at the origin) with the clamp angle and the overhang ``L`` as measured."""
    from ..theory import fit_cantilever

    l_eg = l_se = rms = NAN
    status, message = -1, "not run"
    unc = {}
    try:
        fit = fit_cantilever(pts[:, 0], pts[:, 1], clamp_angle=math.radians(alpha_deg),
                             clamp_xy=(0.0, 0.0), length=L, fit_length=False)
        status, message = fit.status, fit.message
        if fit.status == 0:
            l_eg, rms = fit.l_eg, fit.rms_residual
            unc = fit_uncertainty(fit, pts, L, sig_L, sig_clamp, math.radians(alpha_deg))
            l_se = unc["l_eg_err"]
    except (ValueError, RuntimeError) as exc:
        status, message = 3, f"fit not possible: {exc}"
    return ElasticaFit(l_eg=l_eg, l_eg_err=l_se, rms=rms, status=int(status), message=message,
                       uncertainty=unc)


def fit_uncertainty(fit, pts: np.ndarray, L: float, sig_L: float, sig_clamp: float,
                    alpha: float) -> dict:
    """One-sigma error of the fitted l_eg from three sources, added in quadrature.

    With D(s) the model's normal displacement per unit ln(L/l_eg) at each point's foot and
    r the residuals (in point order along the strip):

    - scatter, correlated along the strip: a heteroscedastic-and-autocorrelation-consistent
      (Bartlett) variance of sum(D r) / sum(D^2), lags up to where the residuals' correlation
      falls below 0.2 (white scatter gives the usual least-squares error; a systematic misfit,
      as a non-linear fabric leaves, inflates it instead of being averaged away);
    - a systematic error of up to ``SIGMA_SYS_PX`` across the line, of the worst pattern:
      sigma_sys sum|D| / sum(D^2);
    - the overhang's own error ``sig_L`` (tip and clamp), through d ln l_eg / d ln L at the
      fit (the model rescaled at fixed shape has displacement C(s).n per unit ln L);
    - the clamp point's error ``sig_clamp`` across the clamp's direction: a rigid shift of
      the model by n_c, displacement n_c . n at each point.
    """
    from ..theory import solve_cantilever

    sol = fit.solution
    lam = sol.L_over_l
    n_dense = 2001
    sh = sol.sample(n_dense, unit="L")
    eps = 1e-3
    sp_ = solve_cantilever(lam * math.exp(eps), clamp_angle=sol.clamp_angle, guess=sol)
    sm_ = solve_cantilever(lam * math.exp(-eps), clamp_angle=sol.clamp_angle, guess=sol)
    if not (sp_.success and sm_.success):
        return {"l_eg_err": fit.l_eg_stderr}
    a, b = sp_.sample(n_dense, unit="L"), sm_.sample(n_dense, unit="L")
    u = np.clip(fit.foot_s / L, 0.0, 1.0)
    grid = sh["s"]

    def at(d, key):
        return np.interp(u, grid, d[key])

    th = at(sh, "theta")
    nx, ny = -np.sin(th), np.cos(th)
    D = L * ((at(a, "x") - at(b, "x")) * nx + (at(a, "y") - at(b, "y")) * ny) / (2 * eps)
    DL = L * (at(sh, "x") * nx + at(sh, "y") * ny)
    r = np.asarray(fit.residuals, float)
    DD = float(D @ D)
    if not DD > 0:
        return {"l_eg_err": fit.l_eg_stderr}
    g = D * r
    lag_max = corr_lags(r)
    S = float(g @ g)
    for lag in range(1, lag_max + 1):
        S += 2.0 * (1.0 - lag / (lag_max + 1.0)) * float(g[lag:] @ g[:-lag])
    var_scatter = max(S, 0.0) / DD ** 2
    sys_b = SIGMA_SYS_PX * float(np.abs(D).sum()) / DD
    dlnl_dlnL = 1.0 + float(D @ DL) / DD
    var_L = (dlnl_dlnL * sig_L / L) ** 2
    # clamp normal in the fit's frame (x along the overhang, y up)
    Dc = -math.sin(alpha) * nx + math.cos(alpha) * ny
    var_c = (sig_clamp * float(D @ Dc) / DD) ** 2
    rel = math.sqrt(var_scatter + sys_b ** 2 + var_L + var_c)
    return {"l_eg_err": fit.l_eg * rel, "rel_scatter": math.sqrt(var_scatter),
            "rel_systematic": sys_b, "rel_length": math.sqrt(var_L),
            "rel_clamp": math.sqrt(var_c),
            "residual_corr_lags": lag_max, "dln_leg_dln_L": dlnl_dlnL,
            "l_eg_stderr_fit": fit.l_eg_stderr}


def rigidity(areal_weight: float | None, l_eg: float, l_eg_err: float, mm_per_px: float):
    """(W l_eg^3, its one-sigma error) in N m per width; NaN without W or l_eg."""
    rig = rig_se = NAN
    if areal_weight is not None and math.isfinite(l_eg):
        lm = l_eg * mm_per_px * 1e-3
        rig = areal_weight * lm ** 3
        rig_se = 3.0 * rig * l_eg_err / l_eg
    return rig, rig_se
