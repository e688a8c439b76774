"""Ends resting flat past delta_+ against the renderer's truth:
``python -m foldvision.bench.flat_ends [OUT.csv] [--seed N] [--bands]`` (renderer's noise
seed, 11; ``--bands``: 12, 20 and 30 px bands instead, their touch-down by band_tip's
"statics" and "lift-off family" fits).

Renders fold frames at gaps 2.5, 2.6 and 2.75 l_eg (past delta_+ = 2.48: the end rests on
the lower layer over a dead length before the tip) of 1-4 px sheets on l_eg = 185 px
(640 x 1000, 0.2 mm/px, noise 3% of the contrast, blur 1 px, dust, tilts -2 and +3 deg,
both polarities), and measures each with :func:`foldvision.measure.measure_fold_frame`
twice in the same process, the touch-down located by the local heavy elastica
(resting_end.TOUCHDOWN_FIT = "elastica") and by the flat-base quintic ("quintic", the former
method): b, delta and the dead length against the truth in % of l_eg, the touch-down's
error (px, along the table: the dead length's) beside its one-sigma uncertainty, and CPU
ms (one thread). l_eg is not given to the kernel (as for footage of an unknown sheet).
"""
from __future__ import annotations

import itertools
import sys
import time

import cv2
import numpy as np
import pandas as pd

from .. import band_tip, measure, resting_end
from ..io import to_gray_float
from ..segment import find_table
from ..synth.fold_scenes import fold_for_gap, render_fold_frame
from ..synth.imaging import Imaging

MPP, L_EG = 0.2, 37.1            # mm/px and mm: l_eg = 185.5 px
THICKNESSES = (1.0, 2.0, 3.0, 4.0)
#: bands (``--bands``): their end is read from the upper edge and end face (band_tip), the
#: touch-down from the edge by band_tip.TOUCHDOWN_FITS
BAND_THICKNESSES = (12.0, 20.0, 30.0)
GAPS = (2.5, 2.6, 2.75)
LOOKS = (("bright", -2.0), ("dark", 3.0))
CASES = list(itertools.product(THICKNESSES, GAPS, LOOKS))
BAND_CASES = list(itertools.product(BAND_THICKNESSES, GAPS, LOOKS))


def _methods(t_px):
    """(module, its switch's choices) locating this sheet's touch-down: thin sheets' resting
    end, or a band's end (band_tip)."""
    if t_px >= measure.BAND_MIN_PX:
        return band_tip, band_tip.TOUCHDOWN_FITS
    return resting_end, resting_end.TOUCHDOWN_FITS


def run_case(t_px, gap, look, seed=11) -> list[dict]:
    polarity, tilt = look
    im = Imaging(size=(640, 1000), mm_per_px=MPP, thickness_px=t_px, polarity=polarity, tilt_deg=tilt,
                 noise_pct=3.0, psf_sigma_px=1.0, background=0.55 if polarity == "bright" else 0.78,
                 contrast=0.4, dust=2)
    img, row, _ = render_fold_frame(fold_for_gap(gap, t_px * MPP / L_EG), L_EG, im,
                                    thickness_mm=t_px * MPP, rng=seed)
    base = {"thickness_px": t_px, "gap_l": gap, "polarity": polarity, "tilt_deg": tilt,
            "true_dead_px": row["dead_length_mm"] / MPP}
    g = to_gray_float(img)
    try:
        table, msg = find_table(g)
    except Exception as exc:          # reported, not hidden: the substrate fit's own failure
        return [{**base, "method": m, "status": "find_table_raised", "message": f"{type(exc).__name__}: {exc}"}
                for m in _methods(t_px)[1]]
    rows = []
    module, methods = _methods(t_px)
    for method in methods:
        module.TOUCHDOWN_FIT = method
        t0 = time.process_time()
        try:
            r = measure.measure_fold_frame(g, want={"b", "delta"}, table=table)
        finally:
            module.TOUCHDOWN_FIT = methods[0]
        out = {**base, "method": method, "status": r.status, "message": "" if r.ok else r.message,
               "cpu_ms": 1e3 * (time.process_time() - t0)}
        if r.ok:
            dead_err = r.dead_length_px - out["true_dead_px"]
            # the true touch-down: the true tip moved by the true dead length towards the
            # lift-off (along the table: the two contacts' heights differ by t, which tilts
            # this line by t / delta, a second-order error along it); errors along it
            tip = np.array([row["tip_x_px"], row["tip_y_px"]])
            along = np.array([row["liftoff_x_px"], row["liftoff_y_px"]]) - tip
            along /= np.hypot(*along)
            td_err = float((np.asarray(r.touchdown_xy) - (tip + out["true_dead_px"] * along)) @ along)
            out.update(b_err_pct_l=100 * (r.b_px * MPP - row["b_mm"]) / L_EG,
                       delta_err_pct_l=100 * (r.delta_px * MPP - row["delta_mm"]) / L_EG,
                       dead_px=r.dead_length_px, dead_err_pct_l=100 * dead_err * MPP / L_EG,
                       touchdown_err_px=td_err, touchdown_sigma_px=r.touchdown_err,
                       b_sigma_pct_l=100 * r.b_err * MPP / L_EG)
        rows.append(out)
    return rows


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per method, over the frames measured ok and over those whose tip was found (delta
    within 1% of l_eg: the touch-down's method cannot mend a misplaced tip): frames, median
    and max |error| of b and the dead length (% of l_eg), frames with b within 1%, the
    touch-down's median |error| (px) and share within 2 stated sigma; median CPU ms."""
    out = []
    for method, part in df.groupby("method", sort=False):
        ok = part[part.status == "ok"]
        tip = ok[ok.delta_err_pct_l.abs() < 1.0]
        z = tip.touchdown_err_px.abs() / tip.touchdown_sigma_px
        out.append({"method": method, "ok": f"{len(ok)}/{len(part)}", "tip_found": len(tip),
                    "b_med_all": ok.b_err_pct_l.abs().median(), "b_max_all": ok.b_err_pct_l.abs().max(),
                    "b_med": tip.b_err_pct_l.abs().median(), "b_max": tip.b_err_pct_l.abs().max(),
                    "b_within_1pct": int((tip.b_err_pct_l.abs() < 1.0).sum()),
                    "dead_med": tip.dead_err_pct_l.abs().median(), "dead_max": tip.dead_err_pct_l.abs().max(),
                    "td_err_med_px": tip.touchdown_err_px.abs().median(),
                    "td_within_2sigma": float((z < 2).mean()), "cpu_ms_med": ok.cpu_ms.median()})
    return pd.DataFrame(out)


def main(out_csv=None, seed=11, bands=False) -> pd.DataFrame:
    cv2.setNumThreads(1)
    df = pd.DataFrame([r for c in (BAND_CASES if bands else CASES) for r in run_case(*c, seed=seed)])
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(df.drop(columns=["message"]).to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        print()
        print(summary(df).to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    for _, r in df[df.status != "ok"].iterrows():
        print(f"  {r.thickness_px:g} px gap {r.gap_l:g} {r.polarity} ({r.method}): {r.status}: {r.message}")
    if out_csv:
        from ..io.atomic import write_csv_atomic
        write_csv_atomic(out_csv, df, index=False)
    return df


if __name__ == "__main__":
    args = sys.argv[1:]
    seed = 11
    if "--seed" in args:
        i = args.index("--seed")
        seed = int(args[i + 1])
        del args[i:i + 2]
    bands = "--bands" in args
    if bands:
        args.remove("--bands")
    main(args[0] if args else None, seed=seed, bands=bands)
