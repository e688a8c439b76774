"""Error against run time for the report: the benches' CSVs, and a small inline theory run.

Every bench writes its own table; :func:`read_bench` turns each known one into rows of
one long table (``BENCH_COLUMNS``), one figure panel per ``panel``:

- ``bench_theory.csv`` (``foldvision bench theory``), or any CSV with the columns method,
  label, time_s, max_rel_err: the fold thresholds' largest relative error;
- ``bench_vision.csv`` (``foldvision bench vision``): the fold kernel, one point per
  option set, its median CPU ms per frame against the 90th percentile of the b and delta
  errors (% of l_eg) on frames with exact truth;
- ``dynamics_bench.csv`` (``foldvision bench dynamics``): |C - C_ref| of the unfolding
  simulation (and PyElastica's, when installed) against CPU seconds;
- ``bench_track_accuracy.csv`` (``foldvision bench track``): each clip's |v* error| in % of
  the true v* against the tracker's ms per frame (wall time: that bench measures no CPU time).

A folder given with ``--bench`` contributes every known table in it. The inline run is the
spectral half of ``foldvision bench theory`` (every fold threshold from a fresh state at a few
Chebyshev resolutions, against n = 128), timed in CPU time (``time.process_time``, single-
threaded BLAS where it can be limited); it is used unless a theory table is given.
"""
from __future__ import annotations

import time
from pathlib import Path

import pandas as pd

COLUMNS = ("method", "label", "time_s", "max_rel_err")
BENCH_COLUMNS = ("panel", "method", "label", "time_s", "error", "error_is", "source")
#: every table's time is CPU time unless its row says otherwise (column time_is)
INLINE_N = (16, 24, 32, 48, 64)
THEORY_PANEL = "fold thresholds (theory)"
KNOWN_FILES = ("bench_theory.csv", "bench_vision.csv", "dynamics_bench.csv",
               "bench_track_accuracy.csv")


def _theory(df: pd.DataFrame) -> pd.DataFrame:
    return pd.DataFrame({"panel": THEORY_PANEL, "method": df["method"], "label": df["label"],
                         "time_s": df["time_s"], "error": df["max_rel_err"],
                         "error_is": "max relative error of the thresholds",
                         **({"n": df["n"]} if "n" in df else {})})


def _vision(df: pd.DataFrame) -> pd.DataFrame:
    # one method per option set (alternatives, not a sequence), b and delta as two series
    parts = []
    for q in ("b", "delta"):
        parts.append(pd.DataFrame({
            "panel": "fold kernel (bench vision)", "method": df["options"], "series": q,
            "label": df["options"], "time_s": df["kernel_cpu_ms_med"] * 1e-3,
            "error": df[f"{q}_p90_pct"],
            "error_is": "b (filled), delta (open): 90th pct. error, % of l_eg"}))
    return pd.concat(parts, ignore_index=True)


def _dynamics(df: pd.DataFrame) -> pd.DataFrame:
    ok = df[df["status"] == 0] if "status" in df else df
    nan = pd.Series([float("nan")] * len(ok), index=ok.index)
    label = [f"n={int(n)}" + (f", dt={dt:g}" if pd.notna(dt) else f", r={r:g}")
             for n, dt, r in zip(ok["n_free"], ok.get("dt", nan), ok.get("radius", nan))]
    return pd.DataFrame({"panel": "unfolding simulation (bench dynamics)",
                         "method": ok["solver"], "label": label, "time_s": ok["cpu_s"],
                         "error": ok["error"], "error_is": "|C - C_ref|"})


def _track(df: pd.DataFrame) -> pd.DataFrame:
    sets = df["clip_set"] if "clip_set" in df else pd.Series(["clips"] * len(df), index=df.index)
    return pd.DataFrame({"panel": "tip tracker (bench track)", "method": sets,
                         "label": df["clip"], "time_s": df["track_ms_per_frame"] * 1e-3,
                         "error": df["peak_err_pct"].abs(), "error_is": "|v* error|, % of v*",
                         # bench track times the tracker with perf_counter: wall, not CPU
                         "time_is": "wall time"})


#: how each table is recognised (its columns) and converted
FORMATS = (
    (set(COLUMNS), _theory),
    ({"options", "kernel_cpu_ms_med", "b_p90_pct", "delta_p90_pct"}, _vision),
    ({"solver", "n_free", "cpu_s", "error"}, _dynamics),
    ({"clip", "peak_err_pct", "track_ms_per_frame"}, _track),
)


def _files(paths) -> list[Path]:
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            found = [p / n for n in KNOWN_FILES if (p / n).is_file()]
            if not found:
                raise ValueError(f"{p}: no benchmark table in it (looked for "
                                 f"{', '.join(KNOWN_FILES)})")
            out += found
        else:
            out.append(p)
    return out


def read_bench(paths) -> pd.DataFrame:
    """The benchmark tables (files, or folders holding them) as one long table."""
    frames = []
    for p in _files(paths):
        try:
            df = pd.read_csv(p)
        except (OSError, ValueError) as exc:
            raise ValueError(f"{p}: cannot read the benchmark table: {exc}") from exc
        for needs, convert in FORMATS:
            if needs <= set(df.columns):
                frames.append(convert(df).assign(source=p.name))
                break
        else:
            raise ValueError(f"{p}: not a benchmark table this report knows: a table needs the "
                             f"columns {list(COLUMNS)}, or is one of {', '.join(KNOWN_FILES)}")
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
                     "max_rel_err": err, "all_success": ok})
    tb._fresh_state()
    return _theory(pd.DataFrame(rows)).assign(source="inline")
