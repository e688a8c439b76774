"""Accuracy and CPU time of the stack kernels and of the shape fit for l_eg.

``python -m foldvision.bench.stack`` prints three tables:

1. side views rendered here (counts 1 to 4, both polarities, tilt, noise, loose fibres,
   gaps from delta_- to delta_+) and the shipped side-view samples: the count against the
   truth, every U-turn's length (gap + b) against the truth in %, the stated uncertainty;
2. top views: the sector angle against the truth for 0 to 5 folds, with its sigma;
3. the shipped ``sample_frames/sweep_pet_*`` analysed as if l_eg were unknown (a copy
   without ``[sheet]``): the recovered l_eg against the material's.

Times are CPU seconds (``time.process_time``, OpenCV on one thread), per frame.
"""
from __future__ import annotations

import math
import re
import shutil
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..io import open_frames, to_gray_float
from ..scene import load_scene
from ..stack import measure_sector, measure_stack_side
from ..synth.imaging import Imaging
from ..synth.stack_scenes import Sector, render_sector, render_stack_side, stack_geometry

SIDE_CASES = [
    ("1 fold, 5% noise", 1, 120, 15, 1.2, [1.4], dict(size=(360, 700), mm_per_px=0.25,
                                                       noise_pct=5.0)),
    ("2 folds, bright, gaps 1.6/2.0", 2, 215, 12, 0.5, [1.6, 2.0],
     dict(size=(360, 800), mm_per_px=0.25, polarity="bright")),
    ("3 folds, 12 fibres, 3 deg tilt", 3, 370, 10, 0.4, None,
     dict(size=(400, 900), mm_per_px=0.25, fibres=12, tilt_deg=3.0)),
    ("4 folds, l_eg 25 px", 4, 560, 10, 0.4, None, dict(size=(400, 1000), mm_per_px=0.4)),
    ("2 folds, l_eg 100 px", 2, 510, 25, 0.75, None,
     dict(size=(420, 890), mm_per_px=0.25, thickness_px=2.0)),
]


def _cpu(fn, *a):
    t0 = time.process_time()
    out = fn(*a)
    return out, time.process_time() - t0


def bench_side(root: Path) -> pd.DataFrame:
    rows = []

    def record(name, gray, truth_rows, mpp):
        r, dt = _cpu(measure_stack_side, gray)
        want = {t["end"]: [] for t in truth_rows}
        for t in sorted(truth_rows, key=lambda t: t["liftoff_x_px"]):
            want[t["end"]].append(t["fold_length_mm"])
        errs, sig = [], []
        for f in sorted(r.folds, key=lambda f: f.liftoff_u):
            if want.get(f.end) and math.isfinite(f.length_px):
                w = want[f.end].pop(0)
                errs.append(100 * (f.length_px * mpp / w - 1))
                sig.append(100 * f.length_err / f.length_px)
        rows.append({"case": name, "folds_true": len(truth_rows), "folds_found": r.n_folds,
                     "status": r.status, "length_err_pct": " ".join(f"{e:+.1f}" for e in errs),
                     "stated_sigma_pct": " ".join(f"{s:.1f}" for s in sig),
                     "cpu_s": round(dt, 3)})

    for name, n, L, l, t, gaps, im in SIDE_CASES:
        geo = stack_geometry(n, L, l, t, gaps_over_l=gaps)
        img, _, fr, _ = render_stack_side(geo, Imaging(**im), rng=np.random.default_rng(1))
        record(name, to_gray_float(img), fr, im["mm_per_px"])
    for d in sorted(root.glob("stack_pet_*")):
        scene = load_scene(d)
        fr = pd.read_csv(d / "truth_folds.csv").to_dict("records")
        frame = next(iter(open_frames(d, scene.frames)))
        record(d.name, to_gray_float(frame.image), fr, scene.camera.mm_per_px)
    return pd.DataFrame(rows)


def bench_top(root: Path) -> pd.DataFrame:
    rows = []
    size = (300, 420)
    for n, bis, pol, noise, R in [(0, 0, "bright", 1.0, 110), (1, 37, "bright", 1.0, 120),
                                  (2, 200, "dark", 1.0, 120), (3, 301, "bright", 3.0, 120),
                                  (4, 95, "dark", 5.0, 120), (5, 160, "bright", 1.0, 200)]:
        im = Imaging(size=size, mm_per_px=0.5, polarity=pol, noise_pct=noise)
        sec = Sector(n, (0.0, 0.0), float(R), math.radians(bis))
        ext = sec.extent()
        apex = np.array([0.5 * (size[1] - 1), 0.5 * (size[0] - 1)]) - 0.5 * (ext[:2] + ext[2:])
        sec = Sector(n, (float(apex[0]), float(apex[1])), float(R), sec.bisector)
        g = to_gray_float(render_sector(sec, im, rng=np.random.default_rng(n)))
        r, dt = _cpu(measure_sector, g)
        alpha = 2 * math.pi if n == 0 else sec.alpha
        rows.append({"case": f"{n} folds, {pol}, {noise:g}% noise, R {R} px", "folds_true": n,
                     "folds_found": r.n_folds, "status": r.status,
                     "angle_err_deg": round(math.degrees(r.sector_angle_rad - alpha), 3),
                     "stated_sigma_deg": round(math.degrees(r.sector_angle_err_rad), 3),
                     "cpu_s": round(dt, 3)})
    for d in sorted(root.glob("stack_crepe_*")):
        scene = load_scene(d)
        t = pd.read_csv(d / "truth.csv").iloc[0]
        frame = next(iter(open_frames(d, scene.frames)))
        r, dt = _cpu(measure_sector, to_gray_float(frame.image))
        rows.append({"case": d.name, "folds_true": int(t["fold_count"]),
                     "folds_found": r.n_folds, "status": r.status,
                     "angle_err_deg": round(math.degrees(r.sector_angle_rad)
                                            - float(t["sector_angle_deg"]), 3),
                     "stated_sigma_deg": round(math.degrees(r.sector_angle_err_rad), 3),
                     "cpu_s": round(dt, 3)})
    return pd.DataFrame(rows)


def bench_shape_l_eg(root: Path) -> pd.DataFrame:
    from ..pipeline import run_scene

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for d in sorted(root.glob("sweep_pet_*")):
            truth = load_scene(d).sheet.l_eg_mm
            copy = Path(tmp) / d.name
            shutil.copytree(d, copy)
            toml = (copy / "scene.toml").read_text()
            (copy / "scene.toml").write_text(re.sub(r"\n\[sheet\]\n(?:[^\[\n].*\n)*", "\n", toml))
            t0 = time.process_time()
            res = run_scene(copy, Path(tmp) / f"out_{d.name}", overlays=0)
            dt = time.process_time() - t0
            f = res.summary["results"]["l_eg_fit"]
            lo, hi = f["l_eg_ci_mm"]
            rows.append({"scene": d.name, "l_eg_true_mm": round(truth, 3),
                         "l_eg_fit_mm": round(f["l_eg_mm"], 3),
                         "err_pct": round(100 * (f["l_eg_mm"] / truth - 1), 2),
                         "ci95_mm": f"[{lo:.3f}, {hi:.3f}]", "truth_in_ci": lo <= truth <= hi,
                         "frames": f"{f['n_frames']}/{len(res.measurements)}",
                         "residual_px": round(f["residual_px"], 2),
                         "cpu_s_per_frame": round(dt / len(res.measurements), 2)})
    return pd.DataFrame(rows)


def main(root: str = "sample_frames") -> None:
    cv2.setNumThreads(1)
    root = Path(root)
    pd.set_option("display.width", 200)
    pd.set_option("display.max_colwidth", 40)
    print("side view (fold count, per-fold length gap + b)")
    print(bench_side(root).to_string(index=False))
    print("\ntop view (sector angle)")
    print(bench_top(root).to_string(index=False))
    print("\nl_eg from fold shapes, sweep samples without [sheet]")
    print(bench_shape_l_eg(root).to_string(index=False))


if __name__ == "__main__":
    import sys

    main(*sys.argv[1:])
