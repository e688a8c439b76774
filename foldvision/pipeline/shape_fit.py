"""Fold scenes without l_eg: the stage that infers it from the fold shapes (fit.shape_l_eg).

Runs when ``l_eg`` is wanted and the Scene gives neither ``[sheet] l_eg_mm`` nor the
material; with l_eg given it is not run (a check against the given value would cost some
20 theory solves per frame on every fold scene; run the fit on a copy of the scene without
``[sheet]`` to make that check). Per frame it adds ``l_eg_fit_mm``, ``l_eg_fit_err_mm``,
``shape_residual_mm`` (never touching b or delta); the scene's value goes to
``results.l_eg_fit``.
"""
from __future__ import annotations

import logging
import math

import numpy as np
import pandas as pd

from .. import columns as C
from ..fit.shape_l_eg import METHOD, combine_frames, fit_shape_l_eg

log = logging.getLogger(__name__)

#: per-frame columns of the fit (measurements.csv; documented in foldvision.columns)
COLUMNS = tuple(c.name for c in C.SHAPE_FIT)


def _num(v):
    return None if v is None or not math.isfinite(float(v)) else float(v)


def fit_l_eg_stage(table: pd.DataFrame, centerlines: pd.DataFrame, *, mm_per_px: float,
                   stated_thickness_mm: float | None = None):
    """Stage: per-frame shape fits and their combination; returns (table, results.l_eg_fit).

    The end rests one sheet thickness above the lower layer's centreline. The Scene's stated
    thickness is that height; the measured ``thickness_mm`` is an optical line width (a
    back-lit shim reads 1-2 px however thin it is) and is used only when none is stated: it
    put l_eg 0.1-0.4% low on the sample sweeps.
    """
    out = table.copy()
    for c in COLUMNS:
        out[c] = np.nan
    fits = []
    for pos, row in table.iterrows():
        if row["status"] != "ok" or not np.isfinite(row.get("delta_mm", np.nan)):
            continue
        cl = centerlines[centerlines["frame"] == row["frame"]]
        if cl.empty:
            continue
        t = stated_thickness_mm if stated_thickness_mm is not None \
            else row.get("thickness_mm", 0.0)
        f = fit_shape_l_eg(cl["x_mm"].to_numpy(), cl["y_mm"].to_numpy(), float(row["delta_mm"]),
                           thickness_mm=float(t) if np.isfinite(t) else 0.0,
                           correlation_mm=4.0 * mm_per_px)
        fits.append(f)
        log.debug("frame %s: %s", row["frame"], f.message)
        if math.isfinite(f.l_eg_mm):
            out.loc[pos, "l_eg_fit_mm"] = f.l_eg_mm
            out.loc[pos, "l_eg_fit_err_mm"] = f.l_eg_err_mm
            out.loc[pos, "shape_residual_mm"] = f.residual_mm
    comb = combine_frames(fits)
    res = [f.residual_mm for f in fits if f.success]
    result = {"status": comb.status, "success": comb.success, "message": comb.message,
              "l_eg_mm": _num(comb.l_eg_mm), "l_eg_err_mm": _num(comb.l_eg_err_mm),
              "l_eg_ci_mm": [_num(v) for v in comb.ci_mm], "method": METHOD + "; frames "
              "combined by inverse-variance weights, error the larger of the propagated one and "
              "the scatter's standard error, CI with Student's t",
              "residual_px": _num(float(np.median(res)) / mm_per_px) if res else None,
              "n_frames": comb.n_frames, "scatter_mm": _num(comb.scatter_mm),
              "frames_tried": len(fits),
              "end_height": "stated [sheet] thickness_m" if stated_thickness_mm is not None
              else "measured line width (no thickness stated)",
              "by_status": {s: sum(f.status == s for f in fits)
                            for s in sorted({f.status for f in fits})}}
    return out, result
