"""``build_report``: scenes in, ``OUT/report.html`` (+ figures as PNG and CSV, fits.json) out.

Layout of OUT::

    scenes/<name>/       each scene's analyze output and its fingerprint.json
    figures/<fig>.png    every figure, with <fig>.csv (its points) and <fig>_theory.csv
    fits.json            the fit result objects; comparisons.csv, scenes.csv: the tables
    report.html          self-contained, written last

Atomicity: the report's own files are made in ``OUT/.staging-<pid>-<token>/`` and moved
into place only when all of them exist, report.html last; a staging folder left by an
interrupted run is never read, and the next run removes it. Scene folders are committed by
analyze itself (see :mod:`foldvision.pipeline.outdir`).
"""
from __future__ import annotations

import logging
import os
import secrets
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pandas as pd

from ..io import atomic_write_bytes, atomic_write_text, write_csv_atomic, write_json_atomic
from . import figures as F
from . import sections as S
from .collect import ReportData, collect
from .compare import comparisons
from .gather import AnalyzedScene, analyze_scene, find_scenes

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReportResult:
    out: Path
    html: Path
    data: ReportData
    comparisons: pd.DataFrame

    @property
    def failed(self) -> list[AnalyzedScene]:
        return [s for s in self.data.scenes if not s.ok]


def _clean_staging(out: Path) -> None:
    for p in out.glob(".staging-*"):
        try:
            pid = int(p.name.split("-")[1])
            os.kill(pid, 0)
            if pid != os.getpid():
                continue                     # another live run is staging here
        except (ValueError, IndexError, ProcessLookupError, PermissionError):
            pass
        shutil.rmtree(p, ignore_errors=True)


def _publish(stage: Path, out: Path, names: list[str]) -> None:
    """Move the staged entries into ``out``; report.html last."""
    order = sorted(names, key=lambda n: n == "report.html")
    for name in order:
        src, dst = stage / name, out / name
        if src.is_dir():
            old = out / f".old-{secrets.token_hex(4)}"
            if dst.exists():
                os.replace(dst, old)
            os.replace(src, dst)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(src, dst)
    shutil.rmtree(stage, ignore_errors=True)


def _write_figures(data: ReportData, fig_dir: Path, bench_df) -> dict[str, bytes]:
    import matplotlib
    matplotlib.use("Agg")

    fig_dir.mkdir()
    pngs = {}

    def put(name, axes, points=None, theory=None):
        png = F.save(axes)
        atomic_write_bytes(fig_dir / f"{name}.png", png)
        if points is not None:
            write_csv_atomic(fig_dir / f"{name}.csv", points, index=False, float_format="%.10g")
        if theory is not None:
            write_csv_atomic(fig_dir / f"{name}_theory.csv", theory, index=False,
                             float_format="%.10g")
        pngs[name] = png

    mu = data.fits["mu"]
    axes, theory = F.fold_shapes(data.folds, mu)
    put("fig2c_fold_shapes", axes, data.folds, theory)
    put("fig2d_thresholds", F.thresholds(data.sweeps, mu), data.sweeps,
        pd.DataFrame([F.theory_points()]))
    axes, theory = F.fold_counts(data.stacks)
    put("fig3cd_fold_counts", axes, data.stacks, theory)
    ax, theory = F.peak_speed(data.clips, data.speed_groups(), data.dynamics)
    put("fig4b_peak_speed", ax, data.clips, theory)
    if bench_df is not None and len(bench_df):
        put("bench_error_vs_time", F.bench(bench_df), bench_df)
    return pngs


def _bench(bench):
    """(table, note): the given bench tables, with the inline theory run unless one is given."""
    from .bench import THEORY_PANEL, inline_theory_bench, read_bench

    if bench is False:
        return None, "benchmarks skipped (--no-bench)"
    given = read_bench(bench) if bench else None
    notes = []
    if given is not None:
        notes.append("read from " + ", ".join(str(b) for b in bench))
    if given is None or not (given.panel == THEORY_PANEL).any():
        inline = inline_theory_bench()
        given = inline if given is None else pd.concat([inline, given], ignore_index=True)
        notes.append("fold thresholds: inline, the spectral part of `foldvision bench theory`, "
                     "CPU time")
    if bench is None:
        notes.append("pass bench CSVs or their folder with --bench (`foldvision bench vision "
                     "--out D`, then --bench D) for the fold kernel, the tracker and the "
                     "unfolding simulation")
    return given, "; ".join(notes)


def build_report(paths, out, *, force: bool = False, jobs: int = 1, overlays: int = 4,
                 sweep_end: str = "slip", bench=None, kernels=None, command: str | None = None,
                 progress: Callable[[int, int, str], None] | None = None,
                 frame_progress: Callable[[int, int], None] | None = None) -> ReportResult:
    """Analyze (where needed) every scene under ``paths`` and write the report into ``out``.

    ``sweep_end``: how a sweep whose last frame is stable with nothing after it ended --
    "slip" (filming stopped because the next step slipped: the last gap measures the
    threshold) or "stable" (it simply stopped: the gap only bounds mu from below).
    ``bench``: None runs the small inline benchmark, a list of CSV paths reads them, False
    skips it. ``progress(done, total, scene_name)`` is called before the first scene and
    after each one, ``frame_progress(done, total)`` after each frame analyze measures.
    """
    refs = find_scenes(paths)
    out = Path(out)
    scenes_dir = out / "scenes"
    scenes_dir.mkdir(parents=True, exist_ok=True)
    _clean_staging(out)
    analyzed = []
    for i, ref in enumerate(refs):
        if progress:
            progress(i, len(refs), ref.name)
        analyzed.append(analyze_scene(ref, scenes_dir, force=force, jobs=jobs, overlays=overlays,
                                      kernels=kernels, progress=frame_progress))
        log.info("[%d/%d] %s: %s%s", i + 1, len(refs), ref.name, analyzed[-1].status,
                 f" ({analyzed[-1].reason})" if analyzed[-1].reason else "")
        if progress:
            progress(i + 1, len(refs), ref.name)
    data = collect(analyzed, sweep_end=sweep_end)
    table = comparisons(data)
    bench_df, bench_note = _bench(bench)

    stage = out / f".staging-{os.getpid()}-{secrets.token_hex(4)}"
    stage.mkdir()
    try:
        pngs = _write_figures(data, stage / "figures", bench_df)
        fits = {k: v.as_dict() for k, v in data.fits.items()}
        fits["l_eg"] = {k: v.as_dict() for k, v in sorted(data.l_eg.items())}
        fits["l_eg_measured"] = {k: v.as_dict() for k, v in sorted(data.measured_l_eg.items())}
        fits["dynamics"] = data.dynamics
        fits["sweep_end"] = sweep_end
        write_json_atomic(stage / "fits.json", fits)
        write_csv_atomic(stage / "comparisons.csv", table, index=False, float_format="%.10g")
        write_csv_atomic(stage / "scenes.csv", S.scene_table(data), index=False)
        html = S.render(data, table, pngs, bench_note=bench_note, sweep_end=sweep_end,
                        command=command)
        atomic_write_text(stage / "report.html", html)
        _publish(stage, out, ["figures", "fits.json", "comparisons.csv", "scenes.csv",
                              "report.html"])
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return ReportResult(out, out / "report.html", data, table)
