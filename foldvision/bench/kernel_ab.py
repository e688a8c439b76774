"""A/B of the fold kernel against another checkout's, frame by frame, in one process.

The machine a benchmark runs on is often shared, and a single CPU time then says little;
two kernels timed alternately on the same frames in the same process, as a ratio, do. The
other checkout's package (``git archive`` of a commit) is imported under another name, both
kernels measure every frame with its table given, and each frame's CPU time (the minimum of
``--reps`` alternating runs, one thread) and every differing number are printed::

    OMP_NUM_THREADS=1 python -m foldvision.bench.kernel_ab --ref /work/main --reps 3
    OMP_NUM_THREADS=1 python -m foldvision.bench.kernel_ab --ref /work/main sample_frames/sweep_*

Without scene folders it renders the range frames of ``foldvision bench vision``.
"""
from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from ..measure import measure_fold_frame
from ..segment import find_table
from .vision import WANT, bench_range, load_frames

#: the result fields compared between the two kernels
FIELDS = ("status", "H_px", "b_px", "delta_px", "area_px2", "H_err", "b_err", "delta_err",
          "end_angle_deg", "dead_length_px", "liftoff_err", "touchdown_err")


def reference_kernel(repo: str, commit: str = "HEAD", workdir: Path | None = None):
    """measure_fold_frame of ``repo`` at ``commit``, imported as the package foldvision_ref."""
    root = Path(workdir or tempfile.mkdtemp(prefix="kernel_ab_"))
    tar = subprocess.run(["git", "-C", repo, "archive", commit, "foldvision"], check=True,
                         capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(root)], input=tar, check=True)
    (root / "foldvision").rename(root / "foldvision_ref")
    sys.path.insert(0, str(root))
    return importlib.import_module("foldvision_ref.measure").measure_fold_frame


def _differences(a, b) -> dict:
    out = {}
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        if isinstance(x, str) or isinstance(y, str):
            if x != y:
                out[f] = f"{x} -> {y}"
        elif not (x == y or (np.isnan(x) and np.isnan(y))):
            out[f] = f"{y - x:+.3g}"
    return out


def compare(frames, ref_kernel, reps: int = 3) -> list[dict]:
    rows = []
    for f in frames:
        table = find_table(f["gray"])[0]
        t_ref, t_new = [], []
        for _ in range(reps):
            t0 = time.process_time()
            r_ref = ref_kernel(f["gray"], want=WANT, table=table)
            t_ref.append(time.process_time() - t0)
            t0 = time.process_time()
            r_new = measure_fold_frame(f["gray"], want=WANT, table=table)
            t_new.append(time.process_time() - t0)
        rows.append({"scene": f["scene"], "frame": f["frame"], "ref_ms": 1e3 * min(t_ref),
                     "new_ms": 1e3 * min(t_new), "diff": _differences(r_ref, r_new)})
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("scenes", nargs="*", help="fold scene folders (default: the range frames)")
    p.add_argument("--ref", required=True, help="git checkout holding the reference kernel")
    p.add_argument("--commit", default="HEAD")
    p.add_argument("--reps", type=int, default=3)
    a = p.parse_args(argv)
    cv2.setNumThreads(1)
    ref = reference_kernel(a.ref, a.commit)
    scenes = [Path(s) for s in a.scenes] or bench_range(Path(tempfile.mkdtemp(prefix="kernel_ab_scenes_")))
    frames = [f for s in scenes for f in load_frames(s)]
    # one warm-up each (tables built on first use), not timed
    table0 = find_table(frames[0]["gray"])[0]
    ref(frames[0]["gray"], want=WANT, table=table0)
    measure_fold_frame(frames[0]["gray"], want=WANT, table=table0)
    rows = compare(frames, ref, a.reps)
    for r in rows:
        d = " ".join(f"{k}:{v}" for k, v in r["diff"].items()) or "same numbers"
        print(f"{r['scene']:28s} {r['frame']:3d}  ref {r['ref_ms']:6.1f}  new {r['new_ms']:6.1f} CPU ms  "
              f"ratio {r['new_ms'] / r['ref_ms']:.3f}  {d}")
    ref_ms = np.array([r["ref_ms"] for r in rows])
    new_ms = np.array([r["new_ms"] for r in rows])
    print(f"{len(rows)} frames, CPU ms (min of {a.reps}, one thread): median ref {np.median(ref_ms):.1f}, "
          f"new {np.median(new_ms):.1f}; median ratio {np.median(new_ms / ref_ms):.3f}; "
          f"frames whose numbers differ: {sum(bool(r['diff']) for r in rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
