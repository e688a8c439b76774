"""Error against run time of the fold kernel on frames with exact truth (``foldvision bench vision``).

Renders the range cases (1280 x 1024, l_eg = 185 px, sheets 0.5 to 40 px thick, noise to 5%
of the contrast, blur to 1.5 px, tilt to 5 deg, fibres and dust), runs
:func:`foldvision.measure.measure_fold_frame` on every frame once per option set, and
compares with the renderer's truth: the traced loop's and the final centreline's RMS
distance to the true centreline (px), H, b, delta in % of l_eg and the area in %. Time is
CPU time (``time.process_time``, OpenCV on one thread), decode excluded; the table fit,
done once per scene by the pipeline, is timed apart. Run with ``OMP_NUM_THREADS=1`` so that
numpy's BLAS stays on one core as well.

Writes ``DIR/bench_vision.csv`` (one row per option set: the table printed) and
``DIR/bench_vision_frames.csv`` (one row per frame and option set), so that a report can
plot error against run time.
"""
from __future__ import annotations

import cProfile
import os
import pstats
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from ..centerline import trace_loop
from ..io import open_frames, to_gray_float
from ..io.atomic import write_csv_atomic
from ..measure import measure_fold_frame
from ..scene import load_scene
from ..segment import find_table

#: rendered cases across the renderer's range (the issue's: 0.5-40 px, noise to 5% of the
#: contrast, blur to 1.5 px, tilt to 5 deg, l_eg >= 80 px); thickness drawn = physical, so
#: the end rests on the drawn lower layer
RANGE_CASES = [  # thickness_px, polarity, tilt_deg, noise_pct, psf_sigma_px, fibres, gaps
    (0.5, "dark", 1.0, 2.0, 0.8, 0, (1.4, 1.9)),
    (0.8, "bright", 4.0, 5.0, 1.2, 2, (1.6, 2.2)),
    (1.2, "bright", -3.0, 3.0, 1.0, 3, (1.5, 2.1)),
    (2.2, "dark", 2.0, 5.0, 1.5, 3, (1.3, 1.8, 2.3)),
    (4.0, "bright", -1.0, 2.0, 0.7, 2, (1.9,)),
    (9.0, "dark", -5.0, 3.0, 0.8, 3, (1.6, 2.2)),
    (40.0, "bright", 1.0, 3.0, 0.8, 0, (1.7,)),
]

#: option sets of measure_fold_frame, the default first; "before" is the kernel's previous
#: centreline (whole frame, plain centroid, scipy smoothing spline)
OPTION_SETS = {
    "default (roi 4, ridge, whittaker)": {},
    "roi 8": {"roi_factor": 8},
    "whole frame (roi 1)": {"roi_factor": 1},
    "plain centroid (no ridge)": {"ridge": False},
    "unrefined skeleton": {"refine_iterations": 0},
    "scipy smoothing spline": {"smoother": "spline"},
    "before: whole frame, plain centroid, spline": {"roi_factor": 1, "ridge": False,
                                                    "smoother": "spline"},
    "lift-off: quintic onset (contacts' older model)": {"liftoff": "quintic"},
    "onset fit: scipy least_squares (trf)": {"onset_solver": "trf"},
    "trace order from the 4x skeleton": {"coarse_order": True},
}

WANT = frozenset({"H", "b", "delta", "area"})
THIN_PX = 3.0   # the targets: 0.25 px RMS below this thickness, 0.5 px above


def bench_range(out: Path, *, l_eg_mm: float = 37.1, mm_per_px: float = 0.2) -> list[Path]:
    """Render the range cases as fold scenes (1024 x 1280, l_eg = 185 px) under ``out``."""
    from ..synth.imaging import Imaging
    from ..synth.scenes import fold_scene

    paths = []
    for i, (t, pol, tilt, noise, psf, fib, gaps) in enumerate(RANGE_CASES):
        im = Imaging(size=(1024, 1280), mm_per_px=mm_per_px, thickness_px=t, polarity=pol,
                     tilt_deg=tilt, noise_pct=noise, psf_sigma_px=psf, fibres=fib, dust=2,
                     background=0.55 if pol == "bright" else 0.78, contrast=0.4)
        name = f"range_{t:g}px_{pol}_tilt{tilt:g}"
        paths.append(fold_scene(out / "scenes" / name, list(gaps), l_eg_mm=l_eg_mm,
                                thickness_mm=t * mm_per_px, imaging=im, seed=100 + i))
    return paths


def rms_to_truth(truth_xy: np.ndarray, xy: np.ndarray | None) -> float:
    """RMS distance of points to the true centreline (a dense polyline through it)."""
    if xy is None or len(xy) == 0:
        return np.nan
    seg = np.linspace(0.0, 1.0, 40)[:, None]
    dense = (truth_xy[:-1, None, :] * (1 - seg) + truth_xy[1:, None, :] * seg).reshape(-1, 2)
    d, _ = cKDTree(dense).query(np.asarray(xy))
    return float(np.sqrt(np.mean(d * d)))


def load_frames(folder: Path) -> list[dict]:
    """Frames of a scene with their truth row and true centreline (pixels)."""
    scene = load_scene(folder)
    truth = pd.read_csv(folder / "truth.csv")
    lines = pd.read_csv(folder / "truth_centerlines.csv") if (folder / "truth_centerlines.csv").exists() else None
    out = []
    for frame, (_, row) in zip(open_frames(folder, scene.frames), truth.iterrows()):
        cl = None
        if lines is not None and {"x_px", "y_px"} <= set(lines.columns):
            sel = lines[lines.frame == row.frame]
            cl = sel[["x_px", "y_px"]].to_numpy(float)
        out.append({"scene": folder.name, "frame": int(row.frame), "gray": to_gray_float(frame.image),
                    "truth": row, "centreline": cl, "mpp": scene.camera.mm_per_px})
    return out


def bench_frame(f: dict, table, opts: dict) -> dict:
    """One frame, one option set: errors against the truth and CPU time."""
    t, mpp = f["truth"], f["mpp"]
    l_eg = float(t.l_eg_mm)
    t0 = time.process_time()
    r = measure_fold_frame(f["gray"], want=WANT, table=table, **opts)
    kernel_ms = 1e3 * (time.process_time() - t0)
    row = {"scene": f["scene"], "frame": f["frame"], "status": r.status,
           "thickness_px": float(t.thickness_px), "kernel_cpu_ms": kernel_ms}
    if f["centreline"] is not None:
        trace_opts = {k: v for k, v in opts.items() if k in ("roi_factor", "refine_iterations", "ridge", "coarse_order")}
        trace, _ = trace_loop(f["gray"], table, **trace_opts) if table is not None else (None, "")
        row["trace_rms_px"] = rms_to_truth(f["centreline"], None if trace is None else trace.xy)
        row["centreline_rms_px"] = rms_to_truth(f["centreline"], r.centerline) if r.ok else np.nan
    if r.ok:
        row.update({
            "H_err_pct_l": 100 * (r.H_px * mpp - t.H_mm) / l_eg,
            "b_err_pct_l": 100 * (r.b_px * mpp - t.b_mm) / l_eg,
            "delta_err_pct_l": 100 * (r.delta_px * mpp - t.delta_mm) / l_eg,
            "area_err_pct": 100 * (r.area_px2 * mpp**2 - t.area_mm2) / t.area_mm2,
        })
    return row


def _q(x: pd.Series, q: float) -> float:
    x = np.abs(x.dropna())
    return float(np.quantile(x, q)) if len(x) else np.nan


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """One row per option set: median and 90th percentile of |error| and of CPU time."""
    rows = []
    for name, g in df.groupby("options", sort=False):
        thin, thick = g[g.thickness_px < THIN_PX], g[g.thickness_px >= THIN_PX]
        row = {"options": name, "frames": len(g), "ok": int((g.status == "ok").sum()),
               "trace_rms_thin_p90_px": _q(thin.trace_rms_px, 0.9),
               "trace_rms_thick_p90_px": _q(thick.trace_rms_px, 0.9),
               "centreline_rms_med_px": _q(g.centreline_rms_px, 0.5),
               "centreline_rms_p90_px": _q(g.centreline_rms_px, 0.9)}
        for c, short in (("H_err_pct_l", "H"), ("b_err_pct_l", "b"), ("delta_err_pct_l", "delta"),
                         ("area_err_pct", "area")):
            row[f"{short}_med_pct"] = _q(g[c], 0.5) if c in g else np.nan
            row[f"{short}_p90_pct"] = _q(g[c], 0.9) if c in g else np.nan
        row["kernel_cpu_ms_med"] = _q(g.kernel_cpu_ms, 0.5)
        row["kernel_cpu_ms_p90"] = _q(g.kernel_cpu_ms, 0.9)
        row["table_cpu_ms_med"] = _q(g.table_cpu_ms, 0.5)
        rows.append(row)
    return pd.DataFrame(rows)


#: functions whose cumulative CPU time makes the per-stage breakdown
STAGES = {"trace_loop": "centreline: trace_loop", "smooth_centreline": "centreline: smoothing",
          "liftoff_elastica": "contacts: lift-off (elastica onset)",
          "liftoff_quintic": "contacts: lift-off (quintic onset)",
          "band_liftoff": "contacts: band lift-off (upper edge)",
          "band_tip": "contacts: band end (upper edge, end face)",
          "column_heights": "contacts: column_heights (lift-off and tip)",
          "fit_tip_step": "contacts: tip step", "locate_tip": "contacts: tip step",
          "layer_reference": "contacts: layer level (joint line checked, lift-off and tip)",
          "layer_thickness": "contacts: layer thickness (re-reads only)",
          "measure_fold_frame": "whole kernel"}


def stage_breakdown(frames: list[dict], tables: list) -> pd.DataFrame:
    """CPU ms per frame by stage for the default options (cProfile with process_time; the
    profiler's own overhead inflates every line a little, so compare lines, not totals)."""
    prof = cProfile.Profile(time.process_time)
    prof.enable()
    for f, table in zip(frames, tables):
        measure_fold_frame(f["gray"], want=WANT, table=table)
    prof.disable()
    st = pstats.Stats(prof).stats
    rows = []
    for (file, _, func), (_, _, _, cum, _) in st.items():
        if func in STAGES and "foldvision" in file:
            rows.append({"stage": STAGES[func], "cpu_ms_per_frame": 1e3 * cum / len(frames)})
    return pd.DataFrame(rows).groupby("stage", as_index=False).sum().sort_values("cpu_ms_per_frame")


def main(out_dir, scenes=None) -> pd.DataFrame:
    cv2.setNumThreads(1)
    if os.environ.get("OMP_NUM_THREADS") != "1":
        print("note: OMP_NUM_THREADS is not 1; numpy's BLAS may use more than one core")
    out = Path(out_dir)
    scenes = [Path(s) for s in scenes] if scenes else bench_range(out)
    frames = [f for s in scenes for f in load_frames(s)]
    tables, table_ms = [], []
    for f in frames:
        t0 = time.process_time()
        tables.append(find_table(f["gray"])[0])
        table_ms.append(1e3 * (time.process_time() - t0))
    # the first kernel call in a process builds the onset tables (~100 ms, once): timed
    # apart, so that the per-frame figures are the steady state a clip sees
    t0 = time.process_time()
    measure_fold_frame(frames[0]["gray"], table=tables[0], want=WANT)
    setup_ms = 1e3 * (time.process_time() - t0)
    rows = []
    for name, opts in OPTION_SETS.items():
        for f, table, tms in zip(frames, tables, table_ms):
            rows.append({"options": name, "table_cpu_ms": tms, **bench_frame(f, table, opts)})
    df = pd.DataFrame(rows)
    summary = summarise(df)
    out.mkdir(parents=True, exist_ok=True)
    write_csv_atomic(out / "bench_vision_frames.csv", df, index=False)
    write_csv_atomic(out / "bench_vision.csv", summary, index=False)
    with pd.option_context("display.width", 250, "display.max_columns", 40):
        print(summary.set_index("options").to_string(float_format=lambda v: f"{v:.3g}"))
        first = df[df.options == next(iter(OPTION_SETS))]
        cols = ["scene", "frame", "status", "thickness_px", "trace_rms_px", "centreline_rms_px",
                "H_err_pct_l", "b_err_pct_l", "delta_err_pct_l", "area_err_pct", "kernel_cpu_ms",
                "table_cpu_ms"]
        print("\ndefault options, per frame:")
        print(first[[c for c in cols if c in first]].to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        print("\nCPU ms per frame by stage (default options, under cProfile):")
        print(stage_breakdown(frames, tables).to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    print(f"\n{len(frames)} frames of {len(scenes)} scenes; errors: |median| and 90th percentile, "
          "H b delta in % of l_eg, area in %, RMS in px (trace: the loop above the layer; "
          "centreline: the result, contact to contact); CPU ms per frame, one thread, decode "
          f"excluded, table fit apart; the first call in a process took {setup_ms:.0f} ms "
          f"(one-off set-up, not counted). Wrote {out / 'bench_vision.csv'} and "
          f"{out / 'bench_vision_frames.csv'}")
    return df
