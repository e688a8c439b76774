"""Thick bands against the renderer's truth: ``python -m foldvision.bench.bands [OUT.csv]``.

Renders fold frames of 9-40 px bands on l_eg = 185 px (640 x 1000, 0.2 mm/px, noise 3% of
the contrast, blur 1 px, dust), both polarities, tilts -3 and +2 deg, gaps 1.5 and 2.0 l_eg,
plus the flat-end regime (gap 2.6), and measures each with
:func:`foldvision.measure.measure_fold_frame`: b and delta in % of l_eg, the contacts' errors
(px, along the image) beside their one-sigma uncertainties, the centreline's RMS distance
to the truth (px), the area (%), the dead length (px), and CPU ms (one thread; the first
frame carries the onset tables' one-off cost). One row per frame; a frame whose table fit
raises is a row with its message, not a crash.

``python -m foldvision.bench.bands --ref CHECKOUT [--commit C] [--reps N] [--range]`` times the same
frames (or ``foldvision bench vision``'s range frames) under this kernel and another
checkout's, alternately in one process as ``bench.kernel_ab`` does: each frame's kernel
and band-contact (band_liftoff + band_tip) CPU times and every number that differs (on a
loaded machine single timings say little; ratios in one process do).
"""
from __future__ import annotations

import argparse
import itertools
import time

import cv2
import numpy as np
import pandas as pd

from ..io import to_gray_float
from ..measure import measure_fold_frame
from ..segment import find_table
from ..synth.fold_scenes import fold_for_gap, render_fold_frame
from ..synth.imaging import Imaging
from .vision import rms_to_truth

MPP, L_EG = 0.2, 37.1
THICKNESSES = (9.0, 12.0, 20.0, 30.0, 40.0)
CASES = [(t, pol, tilt, gap) for t, pol, tilt, gap in
         itertools.product(THICKNESSES, ("bright", "dark"), (-3.0, 2.0), (1.5, 2.0))]
CASES += [(t, pol, 1.0, 2.6) for t in (12.0, 20.0, 40.0) for pol in ("bright", "dark")]


def render_case(t_px, polarity, tilt, gap, seed=7):
    """The frame (grey float), the truth's row and its centreline, of one case."""
    im = Imaging(size=(640, 1000), mm_per_px=MPP, thickness_px=t_px, polarity=polarity, tilt_deg=tilt,
                 noise_pct=3.0, psf_sigma_px=1.0, background=0.55 if polarity == "bright" else 0.78,
                 contrast=0.4, dust=2)
    img, row, cl = render_fold_frame(fold_for_gap(gap, t_px * MPP / L_EG), L_EG, im,
                                     thickness_mm=t_px * MPP, rng=seed)
    return to_gray_float(img), row, cl


def run_case(t_px, polarity, tilt, gap, seed=7) -> dict:
    g, row, cl = render_case(t_px, polarity, tilt, gap, seed)
    out = {"thickness_px": t_px, "polarity": polarity, "tilt_deg": tilt, "gap_l": gap}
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
            centreline_rms_px=rms_to_truth(truth, r.centerline),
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


def _band_clock(measure_module, totals: list):
    """Wrap the module's band_liftoff and band_tip so that their CPU time adds to totals[0]."""
    for name in ("band_liftoff", "band_tip"):
        f = getattr(measure_module, name)

        def timed(*a, _f=f, **k):
            t0 = time.process_time()
            try:
                return _f(*a, **k)
            finally:
                totals[0] += time.process_time() - t0
        setattr(measure_module, name, timed)


def ab(ref_repo: str, reps: int = 3, range_frames: bool = False, commit: str = "HEAD") -> list[dict]:
    """This kernel against ``ref_repo``'s on the bench's frames, or on ``foldvision bench
    vision``'s range frames (see the module docstring); with each kernel's band contacts'
    own CPU time (band_liftoff + band_tip, the minimum over the reps like the kernel's)."""
    import importlib
    import tempfile
    from pathlib import Path

    from .. import measure as this_measure
    from .kernel_ab import reference_kernel
    from .vision import WANT, bench_range, load_frames
    cv2.setNumThreads(1)
    reference_kernel(ref_repo, commit)            # imports the checkout as foldvision_ref
    ref_measure = importlib.import_module("foldvision_ref.measure")
    if range_frames:
        frames = [f for sc in bench_range(Path(tempfile.mkdtemp(prefix="bands_ab_"))) for f in load_frames(sc)]
    else:
        frames = [{"gray": render_case(*c)[0], "scene": "{:g} px {} tilt {:g} gap {:g}".format(*c), "frame": 0}
                  for c in CASES]
    clocks = {"ref": [0.0], "new": [0.0]}
    _band_clock(ref_measure, clocks["ref"])
    _band_clock(this_measure, clocks["new"])
    kernels = {"ref": ref_measure.measure_fold_frame, "new": this_measure.measure_fold_frame}
    rows = []
    for i, f in enumerate(frames):
        try:
            table = find_table(f["gray"])[0]
        except Exception:             # the frames whose table fit raises have no kernel to time
            continue
        if i == 0:                    # the tables' one-off set-up, not timed
            for k in kernels.values():
                k(f["gray"], want=WANT, table=table)
        best = {key: [np.inf, np.inf] for key in kernels}          # kernel, band contacts
        out = {}
        for _ in range(reps):
            for key, kern in kernels.items():
                clocks[key][0] = 0.0
                t0 = time.process_time()
                out[key] = kern(f["gray"], want=WANT, table=table)
                best[key] = [min(best[key][0], time.process_time() - t0), min(best[key][1], clocks[key][0])]
        diff = {}
        for fld in ("status", "H_px", "b_px", "delta_px", "area_px2", "liftoff_err", "delta_err"):
            x, y = getattr(out["ref"], fld), getattr(out["new"], fld)
            if not (x == y or (isinstance(x, float) and np.isnan(x) and np.isnan(y))):
                diff[fld] = f"{x} -> {y}" if isinstance(x, str) else f"{y - x:+.3g}"
        rows.append({"frame": f"{f['scene']} #{f['frame']}", "ref_ms": 1e3 * best["ref"][0], "new_ms": 1e3 * best["new"][0],
                     "ref_band_ms": 1e3 * best["ref"][1], "new_band_ms": 1e3 * best["new"][1], "diff": diff})
        r = rows[-1]
        d = " ".join(f"{k}:{v}" for k, v in diff.items()) or "same numbers"
        print(f"{r['frame']:34s} kernel {r['ref_ms']:5.1f} -> {r['new_ms']:5.1f} ms ({r['new_ms'] / r['ref_ms']:.2f}), "
              f"band contacts {r['ref_band_ms']:5.1f} -> {r['new_band_ms']:5.1f} ms  {d}")
    banded = [r for r in rows if r["ref_band_ms"] > 0]
    print(f"{len(rows)} frames, CPU ms (min of {reps} alternating runs, one thread); kernel median ratio "
          f"{np.median([r['new_ms'] / r['ref_ms'] for r in rows]):.3f}; band contacts on {len(banded)} frames: "
          f"median {np.median([r['ref_band_ms'] for r in banded]):.1f} -> {np.median([r['new_band_ms'] for r in banded]):.1f} ms, "
          f"median ratio {np.median([r['ref_band_ms'] / r['new_band_ms'] for r in banded]):.2f}x faster; "
          f"frames whose numbers differ: {sum(bool(r['diff']) for r in rows)}")
    return rows


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out_csv", nargs="?", help="write the per-frame table here")
    p.add_argument("--ref", help="a git checkout: time this kernel against its kernel instead")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--commit", default="HEAD", help="with --ref: the checkout's commit to time")
    p.add_argument("--range", action="store_true", help="with --ref: on bench vision's range frames")
    a = p.parse_args()
    ab(a.ref, a.reps, a.range, a.commit) if a.ref else main(a.out_csv)
