"""Accuracy and time of the fold kernel on scenes with exact truth (``foldvision bench vision``).

Runs :func:`foldvision.measure.measure_fold_frame` on every frame of synthetic fold scenes
(by default the shipped ``sample_frames/sweep_pet_*``), compares H, b and delta with the
scene's ``truth.csv`` in % of l_eg, the contacts in px, and times each frame on one core
(decode excluded; the table fit, done once per scene by the pipeline, is timed apart).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from ..io import open_frames, to_gray_float
from ..measure import measure_fold_frame
from ..scene import load_scene
from ..segment import find_table


def bench_scene(folder: Path) -> pd.DataFrame:
    scene = load_scene(folder)
    truth = pd.read_csv(folder / "truth.csv")
    mpp, l_eg = scene.camera.mm_per_px, float(truth.l_eg_mm.iloc[0])
    rows = []
    for frame, (_, t) in zip(open_frames(folder, scene.frames), truth.iterrows()):
        g = to_gray_float(frame.image)
        t0 = time.perf_counter()
        table, _ = find_table(g)
        t1 = time.perf_counter()
        r = measure_fold_frame(g, want={"H", "b", "delta", "area"}, table=table)
        t2 = time.perf_counter()
        row = {"scene": folder.name, "frame": frame.index, "status": r.status,
               "table_ms": 1e3 * (t1 - t0), "kernel_ms": 1e3 * (t2 - t1),
               "thickness_px": float(t.thickness_px), "delta_over_l": float(t.delta_over_l)}
        if r.ok:
            row.update({
                "H_err_pct_l": 100 * (r.H_px * mpp - t.H_mm) / l_eg,
                "b_err_pct_l": 100 * (r.b_px * mpp - t.b_mm) / l_eg,
                "delta_err_pct_l": 100 * (r.delta_px * mpp - t.delta_mm) / l_eg,
                "area_err_pct": 100 * (r.area_px2 * mpp**2 - t.area_mm2) / t.area_mm2,
                "liftoff_err_px": float(np.hypot(r.liftoff_xy[0] - t.liftoff_x_px, r.liftoff_xy[1] - t.liftoff_y_px)),
                "tip_err_px": float(np.hypot(r.tip_xy[0] - t.tip_x_px, r.tip_xy[1] - t.tip_y_px)),
                "b_claimed_err_pct_l": 100 * r.b_err * mpp / l_eg,
            })
        rows.append(row)
    return pd.DataFrame(rows)


#: rendered cases across the renderer's range (the issue's: 0.5-40 px, noise to 5% of the
#: contrast, blur to 1.5 px, tilt to 5 deg, l_eg >= 80 px); thickness drawn = physical, so
#: the end rests on the drawn lower layer
RANGE_CASES = [  # thickness_px, polarity, tilt_deg, noise_pct, psf_sigma_px, fibres, gaps
    (0.5, "dark", 1.0, 2.0, 0.8, 0, (1.4, 1.9)),
    (1.2, "bright", -3.0, 3.0, 1.0, 3, (1.5, 2.1)),
    (2.2, "dark", 2.0, 5.0, 1.5, 3, (1.3, 1.8, 2.3)),
    (9.0, "dark", -5.0, 3.0, 0.8, 3, (1.6, 2.2)),
    (40.0, "bright", 1.0, 3.0, 0.8, 0, (1.7,)),
]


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


def main(out_dir, scenes=None) -> pd.DataFrame:
    root = Path(__file__).resolve().parents[2] / "sample_frames"
    out = Path(out_dir)
    if scenes:
        scenes = [Path(s) for s in scenes]
    else:
        scenes = bench_range(out) + sorted(root.glob("sweep_pet_*"))
    df = pd.concat([bench_scene(s) for s in scenes], ignore_index=True)
    out.mkdir(parents=True, exist_ok=True)
    df.to_csv(out / "bench_vision.csv", index=False)
    cols = ["H_err_pct_l", "b_err_pct_l", "delta_err_pct_l", "area_err_pct", "liftoff_err_px", "tip_err_px"]
    summary = df.groupby("scene").agg(
        frames=("frame", "size"), ok=("status", lambda s: int((s == "ok").sum())),
        thickness_px=("thickness_px", "first"),
        **{f"max|{c}|": (c, lambda x: float(np.nanmax(np.abs(x))) if x.notna().any() else np.nan) for c in cols},
        kernel_ms=("kernel_ms", "median"), table_ms=("table_ms", "median"))
    with pd.option_context("display.width", 220, "display.max_columns", 30):
        print(summary.to_string(float_format=lambda v: f"{v:.2f}"))
    print(f"\nwrote {out / 'bench_vision.csv'} ({len(df)} frames); errors of H, b, delta in % of "
          "l_eg, area in %, contacts in px; times are medians per frame, one core, decode excluded")
    return df
