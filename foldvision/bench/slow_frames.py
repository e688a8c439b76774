"""Where the random study's slow frames spend their kernel time
(``python -m foldvision.bench.slow_frames --n 200 --seed 0 --out DIR``).

The study (:mod:`foldvision.bench.vision_study`) times one call per frame; here every frame
is re-drawn from the same rng, timed over a few calls (the least CPU time, after one warm
call that pays the caches), and each frame above ``--limit`` ms is profiled once more
with cProfile to split its time into the kernel's stages. The stages are the cumulative
time of one function each; they nest (``fit_onset`` and ``small_lm`` run inside
``resting_end``, ``band_tip`` and the lift-off), so the row's ``top`` names the largest of
the disjoint ones (:data:`TOP_LEVEL`) and, when it is one of the contact fits, the nested
fit it spends its time in. cProfile's overhead weighs on Python-level loops, so the
stage times are shares, not CPU times; ``cpu_ms`` is unprofiled.

``--ref CHECKOUT`` also times that checkout's kernel on every frame, alternating with this
one in the same process (``ref_ms``; a ratio on a shared machine means more than either
time), and lists the result fields whose numbers differ (as
:mod:`foldvision.bench.kernel_ab` does on the range frames).
"""
from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..io.atomic import write_csv_atomic
from ..measure import measure_fold_frame
from ..segment import find_table
from . import vision_study as vs
from .kernel_ab import _differences, reference_kernel
from .vision import WANT

#: stage -> (module file's tail, function name); the cumulative time of that function
STAGES = {
    "trace": ("centerline.py", "trace_loop"),
    "band_liftoff": ("band_onset.py", "band_liftoff"),
    "liftoff_elastica": ("liftoff.py", "liftoff_elastica"),
    "layer_reference": ("layer_level.py", "layer_reference"),
    "column_heights": ("contacts.py", "column_heights"),
    "band_tip": ("band_tip.py", "band_tip"),
    "tip_step": ("tip_step.py", "fit_tip_step"),
    "resting_end": ("resting_end.py", "resting_end"),
    "tip_check": ("tip_check.py", "check_tip"),
    "smoothing": ("centerline.py", "smooth_centreline"),
    # nested in the ones above
    "fit_onset": ("contacts.py", "fit_onset"),
    "fit_band_onset": ("band_onset.py", "fit_band_onset"),
    "small_lm": ("small_lm.py", "small_lm"),
    "elastica_touchdown": ("onset.py", "fit_elastica_touchdown"),
}
#: stages called one after the other by measure_fold_frame (layer_reference also runs
#: inside the lift-off; counted here at its tip-side call only through the difference)
TOP_LEVEL = ("trace", "band_liftoff", "liftoff_elastica", "column_heights", "band_tip", "tip_step",
             "resting_end", "tip_check", "smoothing")
NESTED = ("fit_onset", "fit_band_onset", "elastica_touchdown")


def stage_ms(stats: pstats.Stats, calls: int) -> dict[str, float]:
    """Cumulative ms per kernel call of every stage in :data:`STAGES`."""
    out = dict.fromkeys(STAGES, 0.0)
    for (path, _line, name), (_cc, _nc, _tt, ct, _callers) in stats.stats.items():
        for stage, (tail, fn) in STAGES.items():
            if name == fn and path.replace("\\", "/").endswith("/" + tail):
                out[stage] += 1e3 * ct / calls
    return out


def frame_row(gray, table, *, reps: int, limit: float, prof_calls: int = 2, ref=None) -> dict:
    measure_fold_frame(gray, want=WANT, table=table)             # warm: caches, first calls
    if ref is not None:
        ref(gray, want=WANT, table=table)
    cpu, cpu_ref = [], []
    for _ in range(reps):
        if ref is not None:
            t0 = time.process_time()
            r_ref = ref(gray, want=WANT, table=table)
            cpu_ref.append(1e3 * (time.process_time() - t0))
        t0 = time.process_time()
        r = measure_fold_frame(gray, want=WANT, table=table)
        cpu.append(1e3 * (time.process_time() - t0))
    row = {"status": r.status, "cpu_ms": min(cpu)}
    if ref is not None:
        diff = _differences(r_ref, r)
        row.update({"ref_ms": min(cpu_ref), "diff": " ".join(f"{k}:{v}" for k, v in diff.items())})
    if row["cpu_ms"] > limit:
        pr = cProfile.Profile()
        pr.enable()
        for _ in range(prof_calls):
            measure_fold_frame(gray, want=WANT, table=table)
        pr.disable()
        st = stage_ms(pstats.Stats(pr), prof_calls)
        total = sum(st[s] for s in TOP_LEVEL)
        row.update({f"{k}_ms": v for k, v in st.items()})
        top = max(TOP_LEVEL, key=lambda s: st[s])
        nested = max(NESTED, key=lambda s: st[s])
        # the contact stage's time is mostly one nested fit: name it
        if top in ("band_liftoff", "band_tip", "resting_end", "liftoff_elastica") and st[nested] > 0.5 * st[top]:
            top = f"{top}/{nested}"
        row.update({"top": top, "top_share": max(st[s] for s in TOP_LEVEL) / total if total > 0 else np.nan})
    return row


def run(out_dir, n: int, *, seed: int, reps: int, limit: float, ref=None) -> pd.DataFrame:
    cv2.setNumThreads(1)
    rng = np.random.default_rng(seed)
    rows = []
    while len(rows) < n:
        case = vs.draw_case(rng)
        f = vs.render_case(case)
        if f is None:
            continue
        table, msg = find_table(f["gray"])
        row = {"case": len(rows), "thickness_px": case["thickness_px"], "gap": case["gap"]}
        row.update({"status": msg.split(":")[0], "cpu_ms": np.nan} if table is None else
                   frame_row(f["gray"], table, reps=reps, limit=limit, ref=ref))
        rows.append(row)
    df = pd.DataFrame(rows)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_csv_atomic(out / "slow_frames.csv", df, index=False)
    k = df.cpu_ms.dropna()
    print(f"kernel CPU ms (least of {reps} warm calls): median {k.median():.1f}, p90 {k.quantile(0.9):.1f}, "
          f"max {k.max():.1f}; {int((k <= limit).sum())} of {len(k)} within {limit:g} ms")
    if ref is not None:
        kr = df.ref_ms.dropna()
        print(f"the reference kernel: median {kr.median():.1f}, p90 {kr.quantile(0.9):.1f}, max {kr.max():.1f}; "
              f"{int((kr <= limit).sum())} of {len(kr)} within {limit:g} ms; ratio new/ref median "
              f"{(df.cpu_ms / df.ref_ms).median():.3f}; frames whose numbers differ: "
              f"{int((df['diff'].fillna('') != '').sum())}")
    slow = df[df.cpu_ms > limit]
    if len(slow):
        by = slow.groupby("top").agg(frames=("case", "size"), cpu_median=("cpu_ms", "median"),
                                     cpu_max=("cpu_ms", "max"), share_median=("top_share", "median"),
                                     thickness_min=("thickness_px", "min"),
                                     thickness_max=("thickness_px", "max")).sort_values("frames", ascending=False)
        print(f"\nslow frames (> {limit:g} ms) by the stage taking the most time (share of the "
              f"profiled stages' sum):")
        print(by.to_string(float_format=lambda v: f"{v:.3g}"))
        cols = [f"{s}_ms" for s in STAGES]
        print("\nmedian ms per call over the slow frames that run the stage (under cProfile):")
        print(slow[cols].where(slow[cols] > 0).median().to_string(float_format=lambda v: f"{v:.2f}"))
    print(f"wrote {out / 'slow_frames.csv'}")
    return df


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reps", type=int, default=2, help="timed calls per frame (least is kept)")
    ap.add_argument("--limit", type=float, default=20.0, help="ms: frames above it are profiled")
    ap.add_argument("--out", required=True)
    ap.add_argument("--ref", help="git checkout whose kernel (HEAD) is timed and compared alongside")
    a = ap.parse_args(argv)
    ref = reference_kernel(a.ref) if a.ref else None
    if os.environ.get("OMP_NUM_THREADS") != "1":
        print("note: OMP_NUM_THREADS is not 1; numpy's BLAS may use more than one core")
    run(a.out, a.n, seed=a.seed, reps=a.reps, limit=a.limit, ref=ref)


if __name__ == "__main__":
    main()
