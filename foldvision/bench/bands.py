"""Thick bands against the renderer's truth: ``python -m foldvision.bench.bands [OUT.csv]``.

Renders fold frames of 9-40 px bands on l_eg = 185 px (640 x 1000, 0.2 mm/px, noise 3% of
the contrast, blur 1 px, dust), both polarities, tilts -3 and +2 deg, gaps 1.5 and 2.0 l_eg,
plus the flat-end regime (gap 2.6), and measures each with
:func:`foldvision.measure.measure_fold_frame`: b and delta in % of l_eg, the contacts' errors
(px, along the image) beside their one-sigma uncertainties, the centreline's RMS distance
to the truth (px), the area (%), the dead length (px), and CPU ms (one thread; the first
frame carries the onset tables' one-off cost). One row per frame; a frame whose table fit
raises is a row with its message, not a crash.
"""
from __future__ import annotations

import itertools
import sys
import time

import cv2
import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from ..io import to_gray_float
from ..measure import measure_fold_frame
from ..segment import find_table
from ..synth.fold_scenes import fold_for_gap, render_fold_frame
from ..synth.imaging import Imaging

MPP, L_EG = 0.2, 37.1
THICKNESSES = (9.0, 12.0, 20.0, 30.0, 40.0)
CASES = [(t, pol, tilt, gap) for t, pol, tilt, gap in
         itertools.product(THICKNESSES, ("bright", "dark"), (-3.0, 2.0), (1.5, 2.0))]
CASES += [(t, pol, 1.0, 2.6) for t in (12.0, 20.0, 40.0) for pol in ("bright", "dark")]


def _rms(truth, xy):
    seg = np.linspace(0.0, 1.0, 40)[:, None]
    dense = (truth[:-1, None, :] * (1 - seg) + truth[1:, None, :] * seg).reshape(-1, 2)
    d, _ = cKDTree(dense).query(xy)
    return float(np.sqrt(np.mean(d * d)))


def run_case(t_px, polarity, tilt, gap, seed=7) -> dict:
    im = Imaging(size=(640, 1000), mm_per_px=MPP, thickness_px=t_px, polarity=polarity, tilt_deg=tilt,
                 noise_pct=3.0, psf_sigma_px=1.0, background=0.55 if polarity == "bright" else 0.78,
                 contrast=0.4, dust=2)
    img, row, cl = render_fold_frame(fold_for_gap(gap, t_px * MPP / L_EG), L_EG, im,
                                     thickness_mm=t_px * MPP, rng=seed)
    out = {"thickness_px": t_px, "polarity": polarity, "tilt_deg": tilt, "gap_l": gap}
    g = to_gray_float(img)
    try:
        table, msg = find_table(g)
    except Exception as exc:          # reported, not hidden: the substrate fit's own failure
        return {**out, "status": "find_table_raised", "message": f"{type(exc).__name__}: {exc}"}
    t0 = time.process_time()
    r = measure_fold_frame(g, want={"b", "delta", "area"}, table=table)
    out.update(status=r.status, message=r.message if not r.ok else "",
               cpu_ms=1e3 * (time.process_time() - t0), table_thickness_px=table.thickness_px if table else np.nan)
    if r.ok:
        truth = np.stack([cl["x_px"], cl["y_px"]], 1)
        out.update(
            b_err_pct_l=100 * (r.b_px * MPP - row["b_mm"]) / L_EG,
            delta_err_pct_l=100 * (r.delta_px * MPP - row["delta_mm"]) / L_EG,
            liftoff_err_px=float(np.hypot(r.liftoff_xy[0] - row["liftoff_x_px"], r.liftoff_xy[1] - row["liftoff_y_px"])),
            liftoff_sigma_px=r.liftoff_err,
            tip_err_px=float(np.hypot(r.tip_xy[0] - row["tip_x_px"], r.tip_xy[1] - row["tip_y_px"])),
            tip_sigma_px=r.delta_err,
            centreline_rms_px=_rms(truth, r.centerline),
            area_err_pct=100 * (r.area_px2 * MPP**2 - row["area_mm2"]) / row["area_mm2"],
            dead_px=r.dead_length_px, true_dead_px=row["dead_length_mm"] / MPP,
            band_contacts="band's upper edge" in r.contact_method)
    return out


def main(out_csv=None) -> pd.DataFrame:
    cv2.setNumThreads(1)
    df = pd.DataFrame([run_case(*c) for c in CASES])
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(df.drop(columns=["message"]).to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print()
    for name, part in (("end meets the layer (gaps 1.5, 2.0)", df[df.gap_l < 2.5]),
                       ("flat end resting (gap 2.6)", df[df.gap_l >= 2.5])):
        ok = part[(part.status == "ok") & part.band_contacts.fillna(False).astype(bool)]
        print(f"{name}: {(part.status == 'ok').sum()} of {len(part)} ok, {len(ok)} with both contacts from the band; "
              f"over those, max |b| {ok.b_err_pct_l.abs().max():.2f}% and max |delta| "
              f"{ok.delta_err_pct_l.abs().max():.2f}% of l_eg, centreline RMS max {ok.centreline_rms_px.max():.3f} px, "
              f"median CPU {ok.cpu_ms.median():.0f} ms")
    for _, r in df[df.status != "ok"].iterrows():
        print(f"  {r.thickness_px:g} px {r.polarity} tilt {r.tilt_deg:g} gap {r.gap_l:g}: {r.status}: {r.message}")
    if out_csv:
        from ..io.atomic import write_csv_atomic
        write_csv_atomic(out_csv, df, index=False)
    return df


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
