"""Every measured quantity beside its theory value or its synthetic truth, in sigmas.

One row per comparison: what, scene, measured value and its one-sigma error, the reference
value and what it is ("theory", "paper", "truth [meta]" for synthetic scenes), and
z = (measured - reference) / sigma. For fitted parameters sigma is the 95% interval's
half-width / 1.96, and "within" says whether the reference lies inside the interval itself.
One-sided results (bounds) give "within" and no z.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..fit import FitResult
from .collect import ReportData
from .figures import PAPER_C, PAPER_MU, theory_points

COLUMNS = ("quantity", "scene", "measured", "sigma", "reference", "reference_is", "z", "within")


#: z is written to this many decimals. A z is a difference of two numbers over a sigma: where
#: measured and reference agree to the solver's tolerance (synthetic scenes drawn from the
#: theory), it is that tolerance's noise, ~1e-10, and at full precision its digits change with
#: any last-bit change of a solve -- the re-run would then not write the same bytes.
Z_DECIMALS = 4


def _z(measured, reference, sigma) -> float:
    if all(isinstance(v, (int, float)) and math.isfinite(v) for v in (measured, sigma, reference)) \
            and sigma > 0:
        return round((measured - reference) / sigma, Z_DECIMALS) + 0.0   # + 0.0: no "-0"
    return math.nan


def _row(quantity, scene, measured, sigma, reference, what, within=None):
    z = _z(measured, reference, sigma)
    if within is None and math.isfinite(z):
        within = bool(abs(z) <= 1.96)
    return {"quantity": quantity, "scene": scene, "measured": measured, "sigma": sigma,
            "reference": reference, "reference_is": what, "z": z, "within": within}


def _fit_rows(fit: FitResult, quantity: str, refs) -> list[dict]:
    rows = []
    for ref, what in refs:
        if ref is None or not math.isfinite(ref):
            continue
        if fit.status == "ok":
            sigma = (fit.ci[1] - fit.ci[0]) / (2 * 1.96)
            rows.append(_row(quantity, "all", fit.estimate, sigma, ref, what, fit.contains(ref)))
        elif fit.status in ("lower_bound", "upper_bound"):
            r = _row(quantity + (" (lower bound)" if fit.status == "lower_bound" else
                                 " (upper bound)"), "all",
                     fit.ci[0] if fit.status == "lower_bound" else fit.ci[1], math.nan, ref, what,
                     fit.contains(ref))
            rows.append(r)
    return rows


def _shared(values) -> float | None:
    """The one value every synthetic scene states (None if they differ or none does)."""
    v = {round(float(x), 12) for x in values if isinstance(x, (int, float)) and math.isfinite(x)}
    return v.pop() if len(v) == 1 else None


def comparisons(data: ReportData) -> pd.DataFrame:
    from ..fit.mu import mu_at_gap, threshold_curve, threshold_gap

    tp = theory_points()
    rows = []
    sw, cl = data.sweeps, data.clips
    truth_mu = _shared(sw.truth_mu) if len(sw) else None
    rows += _fit_rows(data.fits["mu"], "mu", [(PAPER_MU, "paper (experiments)"),
                                              (truth_mu, "truth [meta]")])
    dyn = data.dynamics or {}
    for motion, c_fit, p_fit in data.speed_groups():
        group = cl[cl.motion == motion] if len(cl) else cl
        truth_C = _shared(group.truth_C) if len(group) else None
        smooth_C = _shared(group.truth_C_smooth) if len(group) and "truth_C_smooth" in group else None
        what = f" ({motion} clips)" if motion else ""
        rows += _fit_rows(c_fit, f"C = v* / sqrt(g l_eg){what}",
                          [(tp["C_scaling"], "theory (energy scaling)"),
                           (PAPER_C, "paper (experiments)"), (truth_C, "truth [meta]"),
                           (smooth_C, "truth [meta]: the simulated speed's smooth peak (C_smooth)"),
                           (dyn.get("C"), "simulated dynamics (predicted_prefactor)")])
        rows += _fit_rows(p_fit, f"exponent of v* in l_eg{what}", [(0.5, "theory (scaling)")])
    for r in sw.itertuples() if len(sw) else []:
        if r.ended == "slipped":
            # this sweep alone: mu where T(mu) = its gap, sigma through the slope dT/dmu
            m = mu_at_gap(r.delta_over_l, r.end_height_over_l)
            if math.isfinite(m):
                slope = abs(float(threshold_curve(r.end_height_over_l).derivative()(m)))
                rows.append(_row("mu (this sweep alone)", r.scene, m,
                                 r.delta_err_over_l / slope, PAPER_MU, "paper (experiments)"))
        rows.append(_row("last stable gap / l_eg", r.scene, r.delta_over_l, r.delta_err_over_l,
                         float(threshold_gap(PAPER_MU, r.end_height_over_l)),
                         f"theory: slip at mu = {PAPER_MU}"))
        if math.isfinite(r.truth_delta_over_l):
            rows.append(_row("last stable gap / l_eg", r.scene, r.delta_over_l,
                             r.delta_err_over_l, r.truth_delta_over_l, "truth [meta]"))
    for r in cl.itertuples() if len(cl) else []:
        rows.append(_row("peak speed v* [m/s]", r.scene, r.v_m_s, r.v_err_m_s,
                         tp["C_scaling"] * math.sqrt(9.81 * r.l_eg_mm * 1e-3),
                         "theory (energy scaling)"))
        if math.isfinite(r.truth_v_m_s):
            rows.append(_row("peak speed v* [m/s]", r.scene, r.v_m_s, r.v_err_m_s,
                             r.truth_v_m_s, "truth [meta]"))
    for name, m in sorted(data.measured_l_eg.items()):
        if not m.success:
            continue
        s = next(s for s in data.scenes if s.name == name)
        meta = (s.summary.get("scene") or {}).get("meta") or {}
        given = data.l_eg.get(name)
        if given is not None and given.source in ("given", "material"):
            rows.append(_row("l_eg [mm] from shapes", name, m.l_eg_mm, m.err_mm or math.nan,
                             given.l_eg_mm, f"scene.toml ({given.source})"))
        truth = meta.get("l_eg_mm")
        if isinstance(truth, (int, float)):
            rows.append(_row(f"l_eg [mm] ({m.source})", name, m.l_eg_mm, m.err_mm or math.nan,
                             float(truth), "truth [meta]"))
    if len(data.folds):
        for name, d in data.folds.groupby("scene", sort=True):
            for q in ("H", "b"):
                z = d[f"{q}_z"].to_numpy(float)
                z = z[np.isfinite(z)]
                if z.size:
                    rows.append({"quantity": f"{q} / l_eg at each measured gap (medians "
                                             f"over {z.size} frames)", "scene": name,
                                 "measured": float(np.median(d[f"{q}_over_l"])),
                                 "sigma": float(np.median(d[f"{q}_err_over_l"])),
                                 "reference": float(np.median(d[f"{q}_theory_over_l"])),
                                 "reference_is": "theory (fold at that gap, the sheet's end height)",
                                 "z": round(float(np.median(z)), Z_DECIMALS) + 0.0,
                                 "within": bool(abs(np.median(z)) <= 1.96)})
    from ..theory import disc_fold_bounds, strip_fold_bounds

    for r in data.stacks.itertuples() if len(data.stacks) else []:
        what = "no count: " + r.message if not math.isfinite(r.n_folds) else ""
        if math.isfinite(r.truth_n_folds):
            rows.append({"quantity": "fold count", "scene": r.scene, "measured": r.n_folds,
                         "sigma": math.nan, "reference": r.truth_n_folds,
                         "reference_is": f"truth [meta] {what}".strip(), "z": math.nan,
                         "within": None if not math.isfinite(r.n_folds) else
                         bool(r.n_folds == r.truth_n_folds)})
        for col, f, lab in (("L_over_l", strip_fold_bounds, "L"), ("R_over_l", disc_fold_bounds, "R")):
            x = getattr(r, col)
            if math.isfinite(x):
                b = f(x)
                rows.append({"quantity": "fold count", "scene": r.scene, "measured": r.n_folds,
                             "sigma": math.nan, "reference": math.nan,
                             "reference_is": f"theory: {b.n_min} to {b.n_max} folds at "
                                             f"{lab}/l_eg = {x:.3g}", "z": math.nan,
                             "within": None if not math.isfinite(r.n_folds) else
                             bool(b.admits(int(r.n_folds)))})
    return pd.DataFrame(rows, columns=list(COLUMNS))
