"""A seeded random study of the fold kernel across the issue's whole range
(``foldvision bench vision --study N``).

The bench's 13 range frames make a thin 90th percentile; here N frames are drawn at random,
each with its own sheet and camera: thickness log-uniform over 0.5-40 px, l_eg uniform over
80-250 px, the gap uniform from just above delta_- to past delta_+ (ends resting flat
included), either polarity, tilt within +-5 deg, noise to 5% of the contrast, blur (PSF
sigma) 0.5-1.5 px, 0-3 fibres and dust specks, contrast 0.25-0.55; 1280 x 1024 frames,
rendered in memory from the theory's shapes with their exact truth. Every frame gets a
row, whatever its status. Printed: the statuses; median, 90th percentile and maximum of
each |error| over the ok frames, and how many are within the issue's target (H 0.3%, b and
delta 1% of l_eg, area 1%); and whether the stated uncertainties are honest: the fraction
of ok frames whose |error| is under 2 stated sigma (~95% if the errors are Gaussian and
the sigmas right). Frames are drawn from ``np.random.default_rng(seed)``: the same N and
seed give the same frames.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..io import to_gray_float
from ..io.atomic import write_csv_atomic
from ..kernels import Table
from ..measure import measure_fold_frame
from ..onset import prepare_tables
from ..segment import find_table
from .vision import WANT

#: the issue's figures to reach, in % (H, b, delta of l_eg; area of itself)
TARGETS = {"H": 0.3, "b": 1.0, "delta": 1.0, "area": 1.0}
#: the drawn ranges (the issue's: thickness 0.5-40 px, l_eg >= 80 px, noise to 5% of the
#: contrast, blur to 1.5 px, tilt to 5 deg)
THICKNESS_PX = (0.5, 40.0)
L_EG_PX = (80.0, 250.0)
GAP_OVER_L = (1.25, 2.7)
TILT_DEG = 5.0
NOISE_PCT = (0.0, 5.0)
PSF_PX = (0.5, 1.5)
MPP = 0.2


def draw_case(rng: np.random.Generator) -> dict:
    """One frame's sheet, camera and gap, drawn across the range."""
    pol = "dark" if rng.random() < 0.5 else "bright"
    return {
        "thickness_px": float(np.exp(rng.uniform(*np.log(THICKNESS_PX)))),
        "l_eg_px": float(rng.uniform(*L_EG_PX)),
        "gap": float(rng.uniform(*GAP_OVER_L)),
        "polarity": pol,
        "tilt_deg": float(rng.uniform(-TILT_DEG, TILT_DEG)),
        "noise_pct": float(rng.uniform(*NOISE_PCT)),
        "psf_px": float(rng.uniform(*PSF_PX)),
        "fibres": int(rng.integers(0, 4)),
        "dust": int(rng.integers(0, 4)),
        "contrast": float(rng.uniform(0.25, 0.55)),
        "seed": int(rng.integers(2**31)),
    }


def render_case(case: dict) -> dict | None:
    """The frame of ``case`` with its truth, in the form :func:`bench_frame` takes (None if
    the theory has no fold for that gap and end height)."""
    from ..synth.fold_scenes import fold_for_gap, render_fold_frame
    from ..synth.imaging import Imaging

    t, l_mm = case["thickness_px"], case["l_eg_px"] * MPP
    im = Imaging(size=(1024, 1280), mm_per_px=MPP, thickness_px=t, polarity=case["polarity"],
                 tilt_deg=case["tilt_deg"], noise_pct=case["noise_pct"], psf_sigma_px=case["psf_px"],
                 fibres=case["fibres"], dust=case["dust"], contrast=case["contrast"],
                 background=0.55 if case["polarity"] == "bright" else 0.78)
    try:
        sol = fold_for_gap(case["gap"], t * MPP / l_mm)
        img, row, cl = render_fold_frame(sol, l_mm, im, thickness_mm=t * MPP,
                                         rng=np.random.default_rng(case["seed"]))
    except (RuntimeError, ValueError):
        return None
    return {"scene": "study", "frame": 0, "gray": to_gray_float(img), "truth": pd.Series(row),
            "centreline": np.stack([cl["x_px"], cl["y_px"]], 1), "mpp": MPP,
            "true_table": true_table(row, im)}


def true_table(truth: dict, im) -> Table:
    """The substrate as the renderer drew it: the lower layer's centreline (row at column 0,
    slope), the sheet's thickness, the PSF's sigma as the edges' blur, the polarity and the
    grey levels it was given (background, sheet, table; before the illumination field, which
    multiplies all three alike near the fold, so their ratios hold), the layer shown from
    the frame's left edge to the lift-off (the fold's layout). ``--true-table`` measures the
    contacts on it: what is left of an error then is the contact chain's, not find_table's."""
    return Table(row0=float(truth["table_row_at_col0_px"]), slope=float(truth["table_slope"]),
                 thickness_px=float(truth["thickness_px"]), blur_px=float(im.psf_sigma_px),
                 polarity=-1 if im.polarity == "dark" else 1, rms_px=0.0,
                 levels=(float(im.background), float(im.sheet_intensity), float(im.table_intensity)),
                 layer_columns=(0.0, float(truth["liftoff_x_px"])))


def _along_err(xy, x_true, y_true, slope) -> float:
    """A measured point's offset from the true one along the true table line (px)."""
    return float(((xy[0] - x_true) + slope * (xy[1] - y_true)) / np.hypot(1.0, slope))


def study_frame(f: dict, *, use_true_table: bool = False) -> dict:
    """Errors (% of l_eg; area %) and stated uncertainties in the same units for one frame,
    on find_table's line or (``use_true_table``) on the renderer's (:func:`true_table`)."""
    t, mpp = f["truth"], f["mpp"]
    l_eg = float(t.l_eg_mm)
    t0 = time.process_time()
    table, msg = (f["true_table"], "ok: the true table") if use_true_table else find_table(f["gray"])
    t1 = time.process_time()
    r = measure_fold_frame(f["gray"], want=WANT, table=table) if table is not None else None
    row = {"status": msg.split(":")[0] if r is None else r.status,
           "table_cpu_ms": 1e3 * (t1 - t0), "kernel_cpu_ms": 1e3 * (time.process_time() - t1)}
    if r is not None and r.ok:
        scale = 100 * mpp / l_eg
        row.update({
            "H_err_pct_l": 100 * (r.H_px * mpp - t.H_mm) / l_eg, "H_sigma_pct_l": scale * r.H_err,
            "b_err_pct_l": 100 * (r.b_px * mpp - t.b_mm) / l_eg, "b_sigma_pct_l": scale * r.b_err,
            "delta_err_pct_l": 100 * (r.delta_px * mpp - t.delta_mm) / l_eg,
            "delta_sigma_pct_l": scale * r.delta_err,
            "area_err_pct": 100 * (r.area_px2 * mpp**2 - t.area_mm2) / t.area_mm2,
            "area_sigma_pct": 100 * r.area_err * mpp**2 / t.area_mm2,
            # each contact along the true table line (px), for where an error comes from
            "liftoff_err_px": _along_err(r.liftoff_xy, t.liftoff_x_px, t.liftoff_y_px, t.table_slope),
            "liftoff_sigma_px": r.liftoff_err,
            "tip_err_px": _along_err(r.tip_xy, t.tip_x_px, t.tip_y_px, t.table_slope),
            # where the free part meets the layer (the tip unless an end rests flat past
            # delta_+): b ends there, so a b error with both contacts right is this one's
            "touch_err_px": _along_err(r.touchdown_xy, t.touchdown_x_px, t.touchdown_y_px, t.table_slope),
            "touch_sigma_px": r.touchdown_err,
            "dead_px": r.dead_length_px, "dead_true_px": float(t.dead_length_mm) / mpp,
            "level_source": (r.extras.get("layer_level") or {}).get("source", ""),
            "level_check_px": (r.extras.get("layer_level") or {}).get("check_offset_px", np.nan),
        })
    return row


def summarise_study(df: pd.DataFrame) -> pd.DataFrame:
    """One row per quantity over the ok frames: |error| median / p90 / max, the count within
    the issue's target, and the fraction within 2 stated sigma."""
    ok = df[df.status == "ok"]
    rows = []
    for q, target in TARGETS.items():
        e = f"{q}_err_pct" if q == "area" else f"{q}_err_pct_l"
        sg = f"{q}_sigma_pct" if q == "area" else f"{q}_sigma_pct_l"
        err = np.abs(ok[e].to_numpy(float)) if e in ok else np.array([])
        sig = ok[sg].to_numpy(float) if sg in ok else np.array([])
        n = err.size
        rows.append({"quantity": q, "unit": "% of area" if q == "area" else "% of l_eg",
                     "ok_frames": n, "median": np.median(err) if n else np.nan,
                     "p90": np.quantile(err, 0.9) if n else np.nan, "max": err.max() if n else np.nan,
                     "target": target, "within_target": int(np.sum(err <= target)),
                     "within_2_sigma": float(np.mean(err < 2 * sig)) if n else np.nan})
    return pd.DataFrame(rows)


def run_study(out_dir, n: int, *, seed: int = 0, true_table: bool = False) -> pd.DataFrame:
    """Draw, render and measure ``n`` frames; print and write the study's tables.

    ``true_table``: measure every frame on the renderer's table line instead of
    find_table's (the split of the error budget between the table fit and the contacts;
    the same draws as without it)."""
    cv2.setNumThreads(1)
    if os.environ.get("OMP_NUM_THREADS") != "1":
        print("note: OMP_NUM_THREADS is not 1; numpy's BLAS may use more than one core")
    rng = np.random.default_rng(seed)
    rows = []
    while len(rows) < n:
        case = draw_case(rng)
        f = render_case(case)
        if f is None:            # no fold in the theory for this gap and end height: redraw
            continue
        if not rows:
            # one-off set-up, as bench vision excludes it: the onset families' tables and the
            # first call's imports, else the first frame needing each pays ~0.1-0.3 s
            t0 = time.process_time()
            prepare_tables()
            table0 = f["true_table"] if true_table else find_table(f["gray"])[0]
            if table0 is not None:
                measure_fold_frame(f["gray"], want=WANT, table=table0)
            print(f"one-off set-up (not counted): {1e3 * (time.process_time() - t0):.0f} ms CPU")
        rows.append({"case": len(rows), **case, "t_over_H": case["thickness_px"] / float(f["truth"].H_mm / MPP),
                     **study_frame(f, use_true_table=true_table)})
    df = pd.DataFrame(rows)
    summary = summarise_study(df)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_csv_atomic(out / "study_frames.csv", df, index=False)
    write_csv_atomic(out / "study.csv", summary, index=False)
    counts = df.status.value_counts()
    print(f"study: {n} frames (seed {seed}{', on the TRUE table line' if true_table else ''}), 1280 x 1024, thickness {THICKNESS_PX[0]:g}-{THICKNESS_PX[1]:g} px "
          f"(log-uniform), l_eg {L_EG_PX[0]:g}-{L_EG_PX[1]:g} px, gap {GAP_OVER_L[0]:g}-{GAP_OVER_L[1]:g} l_eg, "
          f"tilt +-{TILT_DEG:g} deg, noise to {NOISE_PCT[1]:g}%, blur {PSF_PX[0]:g}-{PSF_PX[1]:g} px")
    print("statuses: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    print(summary.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    ok = df[df.status == "ok"]
    if len(ok):
        print(f"\nkernel CPU ms per frame (ok frames): median {ok.kernel_cpu_ms.median():.1f}, "
              f"p90 {ok.kernel_cpu_ms.quantile(0.9):.1f}, max {ok.kernel_cpu_ms.max():.0f}, "
              f"within 20 ms {int((ok.kernel_cpu_ms <= 20).sum())} of {len(ok)}; table fit (once per "
              f"scene in the pipeline): median {df.table_cpu_ms.median():.0f}")
        bands = pd.cut(ok.thickness_px, [0, 1.5, 4, 12, 100], labels=["<1.5 px", "1.5-4 px", "4-12 px", ">12 px"])
        by = ok.assign(band=bands).groupby("band", observed=True).agg(
            frames=("b_err_pct_l", "size"),
            b_p90=("b_err_pct_l", lambda x: np.quantile(np.abs(x), 0.9)),
            delta_p90=("delta_err_pct_l", lambda x: np.quantile(np.abs(x), 0.9)),
            H_p90=("H_err_pct_l", lambda x: np.quantile(np.abs(x), 0.9)))
        print("\nby thickness (ok frames, |error| p90 in % of l_eg):")
        print(by.to_string(float_format=lambda v: f"{v:.3g}"))
    print(f"\nwithin_2_sigma: fraction of ok frames with |error| < 2 x the stated one-sigma error "
          f"(H_err, b_err, delta_err, area_err). Wrote {out / 'study.csv'} and {out / 'study_frames.csv'}")
    return df
