"""``run_scene``: a Scene in, its output folder written; each stage a named function below.

The stages run in the order of the plan (:mod:`.plan`). A fold scene: read_frames ->
measure_fold -> calibrate -> scale_by_l_eg -> report_timing -> write_measurements ->
write_centerlines -> last_stable -> draw_overlays -> write_summary. A cantilever scene:
read_frames -> measure_cantilever -> calibrate -> report_timing -> write_measurements ->
write_centerlines -> (results, compare_l_eg) -> draw_overlays -> write_summary. Everything
that can be checked before any work is checked first (the scene, the kind's kernel, the
frame source), so a scene that cannot run writes nothing at all.
"""
from __future__ import annotations

import logging
import math
import platform
import time
from collections import Counter
from dataclasses import dataclass
from datetime import date, datetime, timezone
from datetime import time as dtime
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import pandas as pd

from .. import __version__
from .. import columns as C
from ..cantilever.result import CantileverFrameResult
from ..io import (FrameSequence, to_gray_float, write_csv_atomic, write_image_atomic,
                  write_json_atomic)
from ..qa import fold_overlay, pick_frames
from ..scene import Scene, load_scene
from . import cantilever as cant
from .fold import Calibration, calibrate, fold_results, scale_by_l_eg
from .loop import FrameRecord, FrameSource, default_jobs, measure_frames
from .outdir import MARKER, OutputFolder
from .plan import Plan, plan_scene, resolve_kernel

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunResult:
    """What a run wrote, also in memory: the plan, both tables and the summary."""

    out: Path
    plan: Plan
    measurements: pd.DataFrame
    centerlines: pd.DataFrame
    summary: dict


def frame_source(scene: Scene) -> FrameSource:
    """How the scene's frames are opened (unpacked from the Scene: kernels never see it)."""
    return FrameSource(folder=scene.folder, pattern=scene.frames,
                       timestamps=scene.camera.timestamps, fps=scene.camera.fps)


def read_frames(scene: Scene) -> FrameSequence:
    """Stage: open the scene's frames (lazily); raises FrameSourceError if there are none."""
    return frame_source(scene).open()


def measure_fold(frames: FrameSequence, source: FrameSource, kernel: Callable, plan: Plan,
                 cal: Calibration, *, jobs: int = 1, progress=None) -> list[FrameRecord]:
    """Stage: the fold kernel on every frame, asked for the plan's outputs only."""
    kwargs = {"want": plan.kernel_want, "l_eg_px": cal.l_eg_px}
    log.info("measuring %d frames with %s (jobs=%d)", len(frames), plan.kernel, jobs)
    return measure_frames(frames, source, kernel, kwargs, jobs=jobs, progress=progress)


def measure_cantilever(frames: FrameSequence, source: FrameSource, kernel: Callable, plan: Plan,
                       opts: cant.CantileverOptions, *, jobs: int = 1,
                       progress=None) -> list[FrameRecord]:
    """Stage: the cantilever kernel on every frame, with the Scene's clamp and sheet."""
    kwargs = opts.kernel_kwargs(plan.measured)
    log.info("measuring %d frames with %s (jobs=%d)", len(frames), plan.kernel, jobs)
    return measure_frames(frames, source, kernel, kwargs, jobs=jobs, progress=progress,
                          expect=CantileverFrameResult)


def _read_only(frames: FrameSequence) -> list[FrameRecord]:
    """When nothing per-frame is wanted, frames are still read, so each row says if it could be."""
    return [FrameRecord(f.index, f.name, f.timestamp_s, f.status, f.message) for f in frames]


def report_timing(frames: FrameSequence) -> dict:
    """Stage: nominal frame rate against per-frame timestamps (dropped frames, jitter)."""
    report = frames.timing_report()
    if not report.agree or report.dropped_frames or report.duplicated_frames:
        log.warning("%s: %s", frames.source, report.message)
    return report.as_dict()


def write_measurements(folder: OutputFolder, table: pd.DataFrame) -> Path:
    """Stage: measurements.csv, one row per input frame."""
    return write_csv_atomic(folder.path("measurements.csv"), table, float_format="%.10g")


def write_centerlines(folder: OutputFolder, table: pd.DataFrame) -> Path:
    """Stage: centerlines.csv, long format (frames with status ok only)."""
    return write_csv_atomic(folder.path("centerlines.csv"), table, float_format="%.8g")


def _caption(row: pd.Series) -> str:
    lines = [f"{row['file']}  (frame {int(row['frame'])})  status: {row['status']}"]
    vals = []
    for name, label in (("H_mm", "H"), ("b_mm", "b"), ("delta_mm", "delta")):
        if name in row and np.isfinite(row[name]):
            e = row.get(C.err(name), math.nan)
            vals.append(f"{label} = {row[name]:.2f}" + (f" +- {e:.2f}" if np.isfinite(e) else "")
                        + " mm")
    if vals:
        lines.append("   ".join(vals))
    if row["status"] != "ok" and row["message"]:
        msg = str(row["message"])
        lines.append(msg if len(msg) <= 100 else msg[:97] + "...")
    return "\n".join(lines)


def draw_overlays(folder: OutputFolder, frames: FrameSequence, records: list[FrameRecord],
                  table: pd.DataFrame, k: int, *, draw: Callable = fold_overlay,
                  caption: Callable[[pd.Series], str] = _caption) -> list[str]:
    """Stage: QA pictures of ``k`` frames spread over the scene; returns the files written.

    ``draw(gray, result, caption_text)`` makes one picture (the kind's overlay), ``caption``
    its text from the frame's row. Frames with no pixels (unreadable files) have nothing to
    draw on and are left out.
    """
    where = folder.path("overlays")
    where.mkdir()
    written = []
    for pos in pick_frames(len(records), k):
        rec = records[pos]
        image = frames[pos].image
        if image is None:
            continue
        try:
            gray = to_gray_float(image)
        except ValueError:
            continue
        row = table.iloc[pos]
        # a size_mismatch frame is drawn without the (unmeasured) geometry
        pic = draw(gray, rec.result, caption(row))
        name = f"frame_{rec.index:05d}.png"
        write_image_atomic(where / name, pic)
        written.append(f"overlays/{name}")
    return written


def _versions() -> dict:
    import cv2

    return {"foldvision": __version__, "python": platform.python_version(),
            "numpy": np.__version__, "pandas": pd.__version__, "opencv": cv2.__version__}


def _plain(obj):
    """TOML dates and times (allowed in [meta]) as ISO text; JSON has no such values."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (datetime, date, dtime)):
        return obj.isoformat()
    return obj


def write_summary(folder: OutputFolder, summary: dict) -> Path:
    """Stage: summary.json into the staging folder (committed last: the completion marker)."""
    return write_json_atomic(folder.path(MARKER), summary)


def run_scene(scene, out, *, jobs: int | None = 1, overlays: int = 4,
              kernels: Mapping[str, Callable] | None = None,
              progress: Callable[[int, int], None] | None = None,
              command: str | None = None) -> RunResult:
    """Analyze one scene into folder ``out``.

    Parameters
    ----------
    scene : Scene or path
        A Scene, or a scene folder / scene.toml to load.
    out : path
        Output folder (created; files of an earlier run in it are replaced together).
    jobs : int
        Worker processes; 1 runs in this process, 0 or None uses every CPU.
    overlays : int
        QA overlays to draw (0: none).
    kernels : mapping, optional
        ``kind -> kernel`` to use instead of the package's own (tests, experiments). A fold
        kernel is called ``kernel(gray, *, want=frozenset, l_eg_px=float | None)`` and
        returns a :class:`~foldvision.kernels.FoldFrameResult`; a cantilever kernel is called
        with the options of :meth:`.cantilever.CantileverOptions.kernel_kwargs` and returns a
        :class:`~foldvision.cantilever.CantileverFrameResult`.
    progress : callable, optional
        ``progress(done, total)`` after each frame (the CLI draws a bar with it).
    command : str, optional
        The command line, recorded in summary.json.

    Raises
    ------
    SceneError, FrameSourceError, UnsupportedKindError (all ValueError)
        Before anything is written.
    """
    t0 = time.perf_counter()
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    jobs = default_jobs(jobs)
    if overlays < 0:
        raise ValueError(f"overlays must be 0 or more frames, got {overlays}")
    kernel = resolve_kernel(scene.kind, kernels)
    source = frame_source(scene)
    frames = source.open()
    plan = plan_scene(scene, overlays=overlays, n_frames=len(frames), kernels=kernels,
                      timed=bool(scene.camera.fps or scene.camera.timestamps or frames.is_video))
    stages = _cantilever_stages if plan.kind == "cantilever" else _fold_stages
    if plan.kind == "unfold":
        from .unfold import unfold_stages as stages
    if plan.kind == "stack":
        from .stack import stack_stages as stages

    with OutputFolder(out) as folder:
        done = stages(folder, scene, plan, kernel, frames, source, jobs=jobs,
                      overlays=overlays, progress=progress)
        records, table = done.records, done.table
        counts = Counter(table["status"])
        kernel_ms = np.array([r.kernel_ms for r in records], float)
        kernel_ms = kernel_ms[np.isfinite(kernel_ms)]
        summary = {
            "complete": True,
            "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "versions": _versions(),
            "command": command,
            "scene": _plain(scene.as_dict()),
            "plan": plan.as_dict(),
            "frames": {"total": len(records), "ok": counts.get("ok", 0),
                       "by_status": dict(sorted(counts.items())), "source": str(frames.source),
                       "is_video": frames.is_video},
            "results": done.results,
            "timing": done.timing,
            "run": {"jobs": jobs, "measure_s": done.t_measured - t0,
                    "kernel_ms_median": float(np.median(kernel_ms)) if kernel_ms.size else None,
                    "kernel_ms_total": float(kernel_ms.sum())},
            "columns": {"measurements.csv": list(table.columns),
                        **({"centerlines.csv": list(C.CENTERLINE_COLUMNS)}
                           if plan.runs("write_centerlines") else {})},
            "overlays": done.overlays,
            "outputs": folder.listing(),
        }
        summary["run"]["elapsed_s"] = time.perf_counter() - t0
        write_summary(folder, summary)
        folder.commit()
    bad = {k: v for k, v in counts.items() if k != "ok"}
    if bad:
        log.warning("%d of %d frames not ok (%s); see the status and message columns of %s",
                    sum(bad.values()), len(records),
                    ", ".join(f"{v} {k}" for k, v in sorted(bad.items())),
                    Path(out) / "measurements.csv")
    log.info("analyzed %d frames in %.1f s -> %s", len(records), time.perf_counter() - t0, out)
    return RunResult(out=Path(out), plan=plan, measurements=table, centerlines=done.centerlines,
                     summary=summary)


@dataclass(frozen=True)
class _Done:
    """What a kind's stages produced, for the summary."""

    records: list[FrameRecord]
    table: pd.DataFrame
    centerlines: pd.DataFrame
    results: dict
    timing: dict | None
    overlays: list[str]
    t_measured: float


def _fold_stages(folder: OutputFolder, scene: Scene, plan: Plan, kernel: Callable,
                 frames: FrameSequence, source: FrameSource, *, jobs: int, overlays: int,
                 progress) -> _Done:
    cal = Calibration.from_scene(scene)
    if not plan.runs("scale_by_l_eg"):
        cal = Calibration(cal.mm_per_px, None, cal.width_mm)
    cols = C.fold_columns(plan.measured, l_eg=cal.l_eg_mm is not None,
                          width=cal.width_mm is not None, timed=plan.runs("report_timing"))
    if plan.runs("measure_fold"):
        records = measure_fold(frames, source, kernel, plan, cal, jobs=jobs, progress=progress)
    else:
        records = _read_only(frames)
    t_measured = time.perf_counter()
    mm_cols = [c for c in cols if "_over_l" not in c]
    if not plan.runs("calibrate"):    # nothing was measured: the rows hold statuses only
        records = [FrameRecord(r.index, r.name, r.t_s, r.status, r.message) for r in records]
    table, centerlines = calibrate(records, cal, mm_cols,
                                   centerlines=plan.runs("write_centerlines"))
    table = scale_by_l_eg(table, cal.l_eg_mm, cols) if plan.runs("scale_by_l_eg") else table
    timing = report_timing(frames) if plan.runs("report_timing") else None
    l_eg_fit = None
    if plan.runs("fit_l_eg"):
        from .shape_fit import fit_l_eg_stage

        h = getattr(scene.sheet, "thickness_m", None) if scene.sheet is not None else None
        table, l_eg_fit = fit_l_eg_stage(table, centerlines, mm_per_px=cal.mm_per_px,
                                         stated_thickness_mm=None if h is None else 1e3 * h)
    write_measurements(folder, table)
    if plan.runs("write_centerlines"):
        write_centerlines(folder, centerlines)
    results = fold_results(table, cal, plan)
    if l_eg_fit is not None:
        results["l_eg_fit"] = l_eg_fit
    drawn = draw_overlays(folder, frames, records, table, overlays) \
        if plan.runs("draw_overlays") else []
    return _Done(records, table, centerlines, results, timing, drawn, t_measured)


def _cantilever_stages(folder: OutputFolder, scene: Scene, plan: Plan, kernel: Callable,
                       frames: FrameSequence, source: FrameSource, *, jobs: int, overlays: int,
                       progress) -> _Done:
    opts = cant.CantileverOptions.from_scene(scene)
    cols = C.cantilever_columns(plan.measured, areal_weight=plan.runs("rigidity"),
                                timed=plan.runs("report_timing"))
    if plan.runs("measure_cantilever"):
        records = measure_cantilever(frames, source, kernel, plan, opts, jobs=jobs,
                                     progress=progress)
    else:
        records = _read_only(frames)
    t_measured = time.perf_counter()
    table, centerlines = cant.calibrate(records, cols,
                                        centerlines=plan.runs("write_centerlines"))
    timing = report_timing(frames) if plan.runs("report_timing") else None
    write_measurements(folder, table)
    if plan.runs("write_centerlines"):
        write_centerlines(folder, centerlines)
    results = cant.results(table, opts, plan, scene)

    def draw(gray, result, text):
        return cant.overlay(gray, result, text, opts.clamp_angle_deg)

    drawn = draw_overlays(folder, frames, records, table, overlays, draw=draw,
                          caption=cant.caption) if plan.runs("draw_overlays") else []
    return _Done(records, table, centerlines, results, timing, drawn, t_measured)
