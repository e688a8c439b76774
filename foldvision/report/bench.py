"""Error against run time for the report: bench CSVs if given, else a small inline run.

The inline run is the spectral half of ``foldvision bench theory`` (every fold threshold
from a fresh state at a few Chebyshev resolutions, against n = 128), timed in CPU time
(``time.process_time``, single-threaded BLAS where it can be limited) so that a loaded
machine does not distort it. ``foldvision bench theory`` adds the solve_bvp baseline; pass
its ``bench_theory.csv`` (or any CSV with the columns below) with ``--bench``.
"""
from __future__ import annotations

import time
from pathlib import Path

import pandas as pd

COLUMNS = ("method", "label", "time_s", "max_rel_err")
INLINE_N = (16, 24, 32, 48, 64)


def read_bench(paths) -> pd.DataFrame:
    """Concatenate bench CSVs; each must have the columns method, label, time_s, max_rel_err."""
    frames = []
    for p in paths:
        p = Path(p)
        try:
            df = pd.read_csv(p)
        except (OSError, ValueError) as exc:
            raise ValueError(f"{p}: cannot read the benchmark table: {exc}") from exc
        missing = [c for c in COLUMNS if c not in df]
        if missing:
            raise ValueError(f"{p}: a benchmark table needs the columns {list(COLUMNS)}; "
                             f"missing {missing}")
        frames.append(df[list(COLUMNS)].assign(source=p.name))
    return pd.concat(frames, ignore_index=True)


def inline_theory_bench(ns=INLINE_N, reference_n: int = 128, repeats: int = 3) -> pd.DataFrame:
    """Spectral thresholds at resolutions ``ns``: max relative error and CPU seconds."""
    from ..bench import theory as tb

    tb._single_thread()
    tb._fresh_state()
    ref, _ = tb.spectral_values(reference_n)
    rows = []
    for n in ns:
        tb._setup_time(n, 1)      # Chebyshev matrices built and kept, as the full bench does
        dt = float("inf")
        for _ in range(repeats):  # best of a few: the CPU time of a shared machine still jitters
            tb._fresh_state()
            t0 = time.process_time()
            vals, ok = tb.spectral_values(n)
            dt = min(dt, time.process_time() - t0)
        err = max(abs(vals[k] - ref[k]) / abs(ref[k]) for k in ref)
        rows.append({"method": "spectral (inline, CPU time)", "label": f"n={n}", "n": n, "time_s": dt,
                     "max_rel_err": err, "all_success": ok, "source": "inline"})
    tb._fresh_state()
    return pd.DataFrame(rows)
