"""Paired A/B of the fold kernel against another checkout's on the random study's frames.

The study's statuses and errors move with any change to the trace, and its CPU times with
the machine's load; both kernels measured on the same frames, alternately in one process,
say what a change does frame by frame. Each frame is drawn and rendered as ``foldvision
bench vision --study N --seed S`` does (the same frames), its table found once, and both
kernels measure it on that table: CPU time (minimum of ``--reps`` alternating runs, one
thread), the kernel's and the trace's alone, the trace's RMS distance to the true
centreline, status, and H, b, delta errors (% of l_eg)::

    OMP_NUM_THREADS=1 python -m foldvision.bench.study_ab --ref /work/main --n 200 --seed 0
    ... --patch foldvision.centerline.WEAK_DENSITY_MAX=0.2  # a module constant, this tree only

Renders take ~0.6 s a frame; the whole 200-frame study ~4 min on one core.
"""
from __future__ import annotations

import argparse
import importlib
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..centerline import trace_loop
from ..io.atomic import write_csv_atomic
from ..measure import measure_fold_frame
from ..segment import find_table
from .kernel_ab import reference_kernel
from .vision import WANT, rms_to_truth
from .vision_study import draw_case, render_case

QUANTITIES = ("H", "b", "delta")


def apply_patch(spec: str) -> None:
    """Set ``package.module.NAME=VALUE`` (VALUE a Python number or True/False) in this tree."""
    target, _, value = spec.partition("=")
    module, _, name = target.rpartition(".")
    if not module or not value:
        raise SystemExit(f"--patch: expected package.module.NAME=VALUE, got {spec!r}")
    mod = importlib.import_module(module)
    if not hasattr(mod, name):
        raise SystemExit(f"--patch: {module} has no {name}")
    old = getattr(mod, name)
    setattr(mod, name, type(old)(float(value)) if not isinstance(old, str) else value)


def _timed(fn, reps, *args, **kw):
    best, out = np.inf, None
    for _ in range(reps):
        t0 = time.process_time()
        out = fn(*args, **kw)
        best = min(best, time.process_time() - t0)
    return 1e3 * best, out


def frame_row(k: int, f: dict, kernels: dict, traces: dict, reps: int) -> dict:
    truth, mpp = f["truth"], f["mpp"]
    l_eg = float(truth.l_eg_mm)
    table, _ = find_table(f["gray"])
    row = {"case": k, "thickness_px": float(truth.thickness_px)}
    if table is None:
        return {**row, "ref_status": "no_table", "new_status": "no_table"}
    for name in ("ref", "new"):
        row[f"{name}_ms"], r = _timed(kernels[name], reps, f["gray"], want=WANT, table=table)
        row[f"{name}_trace_ms"], (trace, _) = _timed(traces[name], reps, f["gray"], table)
        row[f"{name}_trace_rms"] = rms_to_truth(f["centreline"], None if trace is None else trace.xy)
        row[f"{name}_status"] = r.status
        for q in QUANTITIES:
            err = 100 * (getattr(r, f"{q}_px") * mpp - getattr(truth, f"{q}_mm")) / l_eg
            row[f"{name}_{q}"] = err if r.ok else np.nan
    return row


def summary(df: pd.DataFrame) -> list[str]:
    lines = []
    moved = df[df.ref_status != df.new_status]
    lines.append(f"frames {len(df)}, status changes {len(moved)}")
    lines += [f"  case {r.case}: {r.ref_status} -> {r.new_status}" for r in moved.itertuples()]
    ok = df[(df.ref_status == "ok") & (df.new_status == "ok")]
    for q in QUANTITIES:
        a, b = ok[f"ref_{q}"].abs(), ok[f"new_{q}"].abs()
        lines.append(f"{q} |error| % of l_eg: median {a.median():.3f} -> {b.median():.3f}, "
                     f"p90 {a.quantile(0.9):.3f} -> {b.quantile(0.9):.3f}, max {a.max():.3f} -> "
                     f"{b.max():.3f}; frames changed {int((np.abs(b - a) > 1e-9).sum())}")
    a, b = df.ref_trace_rms, df.new_trace_rms
    moved = (a - b).abs() > 1e-12
    if moved.any():
        lines.append(f"trace RMS to the truth (px), {int(moved.sum())} frames moved: median "
                     f"{a[moved].median():.3f} -> {b[moved].median():.3f}, closer on "
                     f"{int((b[moved] < a[moved]).sum())}")
    ran = df[df.ref_status == "ok"]
    for part in ("", "trace_"):
        ratio = ran[f"new_{part}ms"] / ran[f"ref_{part}ms"]
        lines.append(f"{part or 'kernel_'}CPU ms median {ran[f'ref_{part}ms'].median():.2f} -> "
                     f"{ran[f'new_{part}ms'].median():.2f}, paired ratio median {ratio.median():.3f}")
    lines.append(f"kernel within 20 ms: {int((ran.ref_ms <= 20).sum())} -> "
                 f"{int((ran.new_ms <= 20).sum())} of {len(ran)} ok frames")
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--ref", required=True, help="git checkout holding the reference kernel")
    p.add_argument("--commit", default="HEAD")
    p.add_argument("--n", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reps", type=int, default=2)
    p.add_argument("--patch", action="append", default=[], help="package.module.NAME=VALUE")
    p.add_argument("--out", type=Path, help="per-frame CSV")
    a = p.parse_args(argv)
    cv2.setNumThreads(1)
    for spec in a.patch:
        apply_patch(spec)
    ref = reference_kernel(a.ref, a.commit)
    ref_trace = importlib.import_module("foldvision_ref.centerline").trace_loop
    kernels, traces = {"ref": ref, "new": measure_fold_frame}, {"ref": ref_trace, "new": trace_loop}
    rng = np.random.default_rng(a.seed)
    rows, k = [], 0
    while k < a.n:
        f = render_case(draw_case(rng))
        if f is None:
            continue
        rows.append(frame_row(k, f, kernels, traces, a.reps))
        k += 1
    df = pd.DataFrame(rows)
    if a.out:
        write_csv_atomic(a.out, df)
    print("\n".join(summary(df)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
