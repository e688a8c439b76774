"""Each scene's elasto-gravity length l_eg, and where it came from, read off its summary.

Order of preference:

1. ``given`` / ``material``: the scene.toml states l_eg or the material (E, h, rho, nu).
   Its uncertainty is whatever the scene says (none today: the error is 0, and the table
   says "not stated").
2. ``cantilever elastica``: a cantilever scene's elastica fit (``results.estimates.l_eg_mm``).
3. ``fold shape``: a fold scene's whole-shape fit (``results.l_eg_fit``, contract
   {"status", "success", "message", "l_eg_mm", "l_eg_ci_mm": [lo, hi], "method",
   "residual_px", "n_frames"}); absent or ``"not_available"`` means no l_eg from shapes.

A measured l_eg (2, 3) is also reported where the material is given, so the report can hold
the shape-based value against the material's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class LEgEstimate:
    """l_eg of one scene in mm, with a one-sigma error and a 95% interval where known."""

    scene: str
    l_eg_mm: float | None
    err_mm: float | None          # None: not stated (given values)
    ci_mm: tuple[float, float] | None
    source: str                   # "given", "material", "cantilever elastica", "fold shape", "none"
    status: str
    message: str

    @property
    def success(self) -> bool:
        return self.status == "ok"

    def as_dict(self) -> dict:
        return {"scene": self.scene, "l_eg_mm": self.l_eg_mm, "err_mm": self.err_mm,
                "ci_mm": None if self.ci_mm is None else list(self.ci_mm), "source": self.source,
                "status": self.status, "success": self.success, "message": self.message}


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def measured_l_eg(summary: dict, scene: str = "") -> LEgEstimate | None:
    """The l_eg the scene's images measured (cantilever elastica or fold shape), or None."""
    res = summary.get("results") or {}
    est = (res.get("estimates") or {}).get("l_eg_mm")
    if isinstance(est, dict) and _finite(est.get("value")):
        err = est.get("err")
        err = float(err) if _finite(err) else None
        ci = None if err is None else (est["value"] - 1.96 * err, est["value"] + 1.96 * err)
        return LEgEstimate(scene, float(est["value"]), err, ci, "cantilever elastica", "ok",
                           f"elastica fit over {est.get('n', '?')} frame(s)")
    fit = res.get("l_eg_fit")
    if isinstance(fit, dict):
        if fit.get("success") and _finite(fit.get("l_eg_mm")):
            ci = fit.get("l_eg_ci_mm")
            ci = tuple(float(v) for v in ci) if ci and all(_finite(v) for v in ci) else None
            err = None if ci is None else (ci[1] - ci[0]) / (2 * 1.96)
            return LEgEstimate(scene, float(fit["l_eg_mm"]), err, ci, "fold shape", "ok",
                               f"{fit.get('method', 'whole-shape fit')}; "
                               f"{fit.get('n_frames', '?')} frame(s), residual "
                               f"{fit.get('residual_px', float('nan')):.3g} px")
        return LEgEstimate(scene, None, None, None, "fold shape",
                           str(fit.get("status") or "failed"),
                           str(fit.get("message") or "the fold-shape l_eg fit gave no value"))
    return None


def l_eg_from_summary(summary: dict, scene: str = "") -> LEgEstimate:
    """The l_eg a report scales this scene by (see the module docstring for the order)."""
    sheet = (summary.get("scene") or {}).get("sheet") or {}
    source = sheet.get("l_eg_source", "unknown")
    if source in ("given", "material") and _finite(sheet.get("l_eg_mm")):
        return LEgEstimate(scene, float(sheet["l_eg_mm"]), None, None, source, "ok",
                           f"from the scene.toml ({source}); uncertainty not stated")
    got = measured_l_eg(summary, scene)
    if got is not None:
        return got
    return LEgEstimate(scene, None, None, None, "none", "not_available",
                       "no l_eg: the scene.toml gives neither l_eg nor the material, and no "
                       "shape fit measured one")
