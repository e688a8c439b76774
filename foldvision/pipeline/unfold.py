"""Unfold scenes: the tip tracked through the clip, its speed, the peak speed, the figure.

Stages, in order: read_frames -> find_table (the lower layer's line, once for the clip, on a
few frames spread over it) -> find_liftoff (the x origin) -> track_tip (every frame, in order:
each frame's search starts from what the previous frames predict) -> calibrate (px -> mm, in
the table frame) -> differentiate (velocity and speed, :mod:`foldvision.speed`) ->
peak_speed -> scale_by_l_eg -> report_timing -> write_measurements -> draw_chronophotograph
-> draw_overlays -> write_summary.

Tracking is sequential by nature. With ``jobs > 1`` the clip is cut into contiguous chunks,
one or two per worker; each worker opens the frames itself and starts its chunk a few
frames early (``WARM_UP``, tracked but not recorded) so that its first recorded frame is
already tracked rather than searched. The measured positions then differ from a one-process
run only by the convergence tolerance of the fits (below 1e-3 px).

The kernel (:func:`foldvision.track.locate_tip`, or a stand-in with its signature) is driven
by a :class:`~foldvision.track.TipTracker`; the rows hold the tracker's statuses
(``ok``, ``reacquired``, ``tip_on_layer``, ``tip_out_of_frame``, ``duplicate_frame``, ...)
or the reader's, and ``duplicate_time`` for a measured frame whose timestamp does not
advance (its position is kept; it has no velocity).
"""
from __future__ import annotations

import io
import logging
import math
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from .. import columns as C
from ..io import FrameSequence, atomic_write_bytes, to_gray_float
from ..kernels import FoldFrameResult, Table
from ..scene import OUTPUTS, Scene
from ..speed import peak_speed, tip_velocity
from ..theory.material import G
from ..track import (MEASURED, TipResult, TipTracker, default_liftoff, estimate_liftoff,
                     find_unfold_table)
from ..track.clock import regular_clock
from .loop import FrameRecord, FrameSource, Progress, worker_context
from .plan import Plan, Stage, _kernel_name

log = logging.getLogger(__name__)

#: frames tracked (not recorded) before a worker's chunk, so its first frame is tracked
WARM_UP = 3
#: frames the lower layer is looked for on (spread over the clip: its first and last among them)
TABLE_FRAMES = 3
#: frames overlaid in the chronophotograph
CHRONO_FRAMES = 12
CHRONO_NAME = "chronophotograph.png"


# ------------------------------------------------------------------------------------- plan

def plan_unfold(scene: Scene, *, overlays: int, n_frames: int | None, timed: bool,
                kernels) -> Plan:
    """The stages an unfold scene needs for its ``[outputs] want``."""
    want = set(scene.want)
    measured = set(want)
    if measured & {"speed", "peak_speed", "chronophotograph"}:
        measured |= {"tip", "speed"}      # the figure is coloured by speed
    if "peak_speed" in want:
        measured.add("speed")
    measured_t = tuple(o for o in OUTPUTS["unfold"] if o in measured)
    kernel = _kernel_name("unfold", kernels)
    l_eg, mpp, fps = scene.sheet.l_eg_mm, scene.camera.mm_per_px, scene.camera.fps
    frames = f"{n_frames} files" if n_frames is not None else "every file"
    pattern = f"matching {scene.frames!r}" if scene.frames else "with an image extension"
    clock = ("per-frame timestamps from " + scene.camera.timestamps if scene.camera.timestamps
             else f"index / fps at {fps:g} fps")
    tip = "tip" in measured
    speed = "speed" in measured
    S = Stage
    stages = [
        S("read_frames", True, f"{frames} {pattern} in {scene.folder}, natural order; every "
                               f"one gets a row, readable or not; times: {clock}"),
        S("find_table", tip, f"the lower layer's line, once for the clip (on up to "
                             f"{TABLE_FRAMES} frames spread over it): heights, the table frame"),
        S("find_liftoff", tip, "the x origin: where the sheet leaves the lower layer (cubic "
                               "onset of its height)"),
        S("track_tip", tip, f"per-frame kernel {kernel} driven by a tracker: a window around "
                            f"the predicted tip, a full-frame search when the track is lost"),
        S("calibrate", tip, f"px -> mm at {mpp:g} mm/px ([camera] mm_per_px), in the table "
                            f"frame (x along it from the lift-off, y up)"),
        S("differentiate", speed, "velocity by local quadratics on the frames' times, the "
                                  "window chosen from the data" if speed else
          "speed not requested"),
        S("peak_speed", bool(want & {"peak_speed", "chronophotograph"}) and speed,
          "v* and its time, with bootstrap intervals" + ("" if "peak_speed" in want else
                                                          " (marked on the chronophotograph)")
          if want & {"peak_speed", "chronophotograph"} else "peak_speed not requested"),
        S("scale_by_l_eg", bool(l_eg and tip),
          f"_over_l columns and C = v*/sqrt(g l_eg) with l_eg = {l_eg:.6g} mm "
          f"({scene.sheet.l_eg_source})" if l_eg else
          "no l_eg: give [sheet] l_eg_mm, or youngs_modulus_Pa, thickness_m and density_kg_m3"),
        S("report_timing", timed, "nominal rate against per-frame timestamps (dropped and "
                                  "repeated frames, jitter)" if timed else "no clock"),
        S("write_measurements", True, "measurements.csv: one row per frame, status and message"),
        S("draw_chronophotograph", "chronophotograph" in want and speed,
          f"{CHRONO_NAME}: {CHRONO_FRAMES} frames overlaid, the trajectory coloured by speed, "
          f"the speed-time plot with the peak" if "chronophotograph" in want else
          "chronophotograph not requested"),
        S("draw_overlays", overlays > 0 and tip, f"QA images of {overlays} frame(s) in overlays/"
          if overlays > 0 else "--overlays 0"),
        S("write_summary", True, "summary.json: v*, its interval and time, l_eg and C, the "
                                 "timing report, the Scene, the plan; written last"),
    ]
    return Plan(kind="unfold", scene=str(scene.path), want=tuple(scene.want),
                measured=measured_t, kernel=kernel, kernel_want=frozenset(measured),
                stages=tuple(stages))


# ---------------------------------------------------------------------------------- stages

@dataclass(frozen=True)
class UnfoldDone:
    """What the unfold stages produced (the fields run_scene's summary reads)."""

    records: list
    table: pd.DataFrame
    centerlines: pd.DataFrame
    results: dict
    timing: dict | None
    overlays: list
    t_measured: float


def find_table_stage(frames: FrameSequence) -> tuple[Table | None, str, list[int]]:
    """Stage: the lower layer's line on up to TABLE_FRAMES readable frames spread over the
    clip (an unreadable pick is replaced by the next readable frame after it)."""
    n = len(frames)
    images, used = [], []
    for p in sorted({int(round(v)) for v in np.linspace(0, n - 1, min(n, TABLE_FRAMES))}):
        for q in range(p, min(n, p + 10)):
            if q in used:
                continue
            f = frames[q]
            if f.ok:
                images.append(f.image)
                used.append(q)
                break
    table, why = find_unfold_table(images)
    return table, why, used


def find_liftoff_stage(frames: FrameSequence, table: Table, *, tries: int = 5) -> dict:
    """Stage: the lift-off column from the clip's first readable frames (the earliest
    estimates are the best: :func:`~foldvision.track.estimate_liftoff`), their median."""
    ests, w = [], None
    for f in frames[: max(tries, len(frames) // 10)]:
        if not f.ok:
            continue
        w = f.image.shape[1]
        ests.append(estimate_liftoff(f.image, table))
        if len(ests) >= tries:
            break
    good = [e for e in ests if e["status"] == "ok"]
    if not good:
        return {"status": "failed", "column": default_liftoff(table, w or 0),
                "err_px": float("nan"),
                "method": "end of the lower layer's band (no early frame showed the foot)",
                "message": "; ".join(e.get("message", "") for e in ests)}
    cols = np.array([e["column"] for e in good])
    errs = np.array([e["err_px"] for e in good])
    spread = float(np.std(cols, ddof=1)) if cols.size > 1 else float(errs[0])
    return {"status": "ok", "column": float(np.median(cols)),
            "err_px": float(max(spread, np.median(errs))), "frames": len(good),
            "method": good[0]["method"] + ", on the clip's first frames"}


@dataclass(frozen=True)
class _Chunk:
    source: FrameSource
    positions: tuple[int, ...]
    names: tuple[str, ...]
    locate: Callable
    table: Table
    liftoff_col: float


def _record(frame, tracker: TipTracker) -> FrameRecord:
    base = dict(index=frame.index, name=frame.name, t_s=frame.timestamp_s)
    if frame.status != "ok":
        return FrameRecord(status=frame.status, message=frame.message, **base)
    t0 = time.perf_counter()
    try:
        r = tracker.update(frame.image, frame.timestamp_s, index=frame.index)
    except Exception as exc:   # noqa: BLE001 - a kernel failure is this frame's outcome
        where = traceback.extract_tb(exc.__traceback__)[-1]
        msg = (f"{frame.name}: the tip kernel raised {type(exc).__name__}: {exc} "
               f"(at {Path(where.filename).name}:{where.lineno})")
        log.warning("%s", msg)
        return FrameRecord(status="kernel_error", message=msg,
                           kernel_ms=1e3 * (time.perf_counter() - t0), **base)
    ms = 1e3 * (time.perf_counter() - t0)
    if not isinstance(r, TipResult):
        return FrameRecord(status="kernel_error", kernel_ms=ms, **base,
                           message=f"{frame.name}: the tip kernel returned "
                                   f"{type(r).__name__}, expected a TipResult")
    msg = f"{frame.name}: {r.message}" if r.message and r.status != "ok" else r.message
    return FrameRecord(status=r.status, message=msg, result=r, kernel_ms=ms, **base)


def _track_chunk(chunk: _Chunk) -> list[FrameRecord]:
    """Worker: open the source, warm the tracker up on the frames before the chunk, track."""
    import cv2

    cv2.setNumThreads(1)     # one process per core: OpenCV's threads would only contend
    tracker = TipTracker(chunk.table, locate=chunk.locate, liftoff_col=chunk.liftoff_col)
    with chunk.source.open() as frames:
        seen = frames.names
        first = chunk.positions[0]
        for p in range(max(0, first - WARM_UP), first):
            f = frames[p]
            if f.ok:
                tracker.update(f.image, f.timestamp_s, index=f.index)
        out = []
        for pos, name in zip(chunk.positions, chunk.names):
            if pos >= len(seen) or seen[pos] != name:
                out.append(FrameRecord(index=pos, name=name, t_s=None, status="source_changed",
                                       message=f"{name}: the folder changed while it was being "
                                               f"analyzed (expected {name} at position {pos})"))
                continue
            out.append(_record(frames[pos], tracker))
        return out


def track_stage(frames: FrameSequence, source: FrameSource, locate: Callable, table: Table,
                liftoff_col: float, *, jobs: int = 1, progress=None) -> list[FrameRecord]:
    """Stage: every frame through the tracker, in order (contiguous chunks when jobs > 1)."""
    n = len(frames)
    tick = Progress(n, progress)
    if jobs <= 1 or n < 8 * WARM_UP * jobs:
        tracker = TipTracker(table, locate=locate, liftoff_col=liftoff_col)
        out = []
        for f in frames:
            out.append(_record(f, tracker))
            tick.advance()
        return out
    size = math.ceil(n / (2 * jobs))
    names = frames.names
    chunks = [_Chunk(source, tuple(range(a, min(a + size, n))), tuple(names[a:a + size]),
                     locate, table, liftoff_col) for a in range(0, n, size)]
    by_pos: dict[int, FrameRecord] = {}
    failed = 0
    # workers never forked from this process (loop.worker_context says why)
    with ProcessPoolExecutor(max_workers=jobs, mp_context=worker_context(
            ("foldvision.track", "foldvision.pipeline.unfold"))) as pool:
        futures = {pool.submit(_track_chunk, c): c for c in chunks}
        for fut in as_completed(futures):
            chunk = futures[fut]
            try:
                got = fut.result()
            except Exception as exc:   # noqa: BLE001 - a dead worker's frames are still rows
                why = f"{type(exc).__name__}: {exc}"
                log.error("a worker failed on frames %d-%d: %s", chunk.positions[0],
                          chunk.positions[-1], why)
                got = [FrameRecord(index=frames.indices[p], name=nm, t_s=None,
                                   status="worker_error",
                                   message=f"{nm}: the worker process tracking it failed ({why})")
                       for p, nm in zip(chunk.positions, chunk.names)]
                failed += 1
            for p, rec in zip(chunk.positions, got):
                by_pos[p] = rec
            tick.advance(len(got))
    if failed == len(chunks):
        # no worker ran at all (e.g. a main module that a fresh process cannot import, as
        # with a script piped to python): the clip is tracked here instead
        log.warning("no worker process could track; tracking the %d frames in this process", n)
        return track_stage(frames, source, locate, table, liftoff_col, jobs=1)
    return [by_pos[p] for p in range(n)]


def calibrate_stage(records: list[FrameRecord], table: Table | None, liftoff_col: float,
                    mm_per_px: float, columns: list[str]) -> pd.DataFrame:
    """Stage: px -> mm in the table frame (x along the line from the lift-off, y up)."""
    rows = []
    x0 = None
    if table is not None:
        x0 = float(table.along(np.array([liftoff_col, table.row0 + table.slope * liftoff_col])))
        a = math.atan(table.slope)
        ca, sa = math.cos(a), math.sin(a)
    for rec in records:
        row = {"frame": rec.index, "file": rec.name, "status": rec.status,
               "message": rec.message, "t_s": np.nan if rec.t_s is None else rec.t_s}
        r = rec.result
        if r is not None and table is not None and rec.status in MEASURED:
            xy = np.array(r.xy, float)
            ex, ey = r.err
            row.update(tip_x_mm=(float(table.along(xy)) - x0) * mm_per_px,
                       tip_y_mm=float(table.height(xy)) * mm_per_px,
                       tip_x_err_mm=math.hypot(ca * ex, sa * ey) * mm_per_px,
                       tip_y_err_mm=math.hypot(sa * ex, ca * ey) * mm_per_px,
                       tip_x_px=xy[0], tip_y_px=xy[1], tip_search=r.search)
        elif r is not None:
            row["tip_search"] = r.search
        rows.append(row)
    out = pd.DataFrame(rows).reindex(columns=columns) if rows else C.empty_table(columns)
    out["frame"] = out["frame"].astype("int64")
    return out


def differentiate_stage(table: pd.DataFrame, *, noise_floor_mm: float = 0.0,
                        nominal_fps: float | None = None):
    """Stage: velocity and speed (m/s) from tip_x_mm, tip_y_mm and t_s. A measured frame
    whose time does not advance becomes ``duplicate_time``; one whose position lies far off
    the motion fitted through its neighbours becomes ``outlier`` (both keep their position
    and have no velocity). The velocity is computed on the regular clock the stamps define
    (:func:`~foldvision.track.clock.regular_clock`: their jitter is not the frames'), or on
    the stamps themselves when they are too uneven for one. Returns (table, velocity, clock)."""
    clock = regular_clock(table["t_s"].to_numpy(float), nominal_fps=nominal_fps)
    t = clock.times
    measured = table["status"].isin(MEASURED).to_numpy() & np.isfinite(t)
    last, last_frame = -np.inf, None
    status, message = table["status"].copy(), table["message"].copy()
    for i in np.flatnonzero(measured):
        if not t[i] > last:
            status.iloc[i] = "duplicate_time"
            message.iloc[i] = (f"{table['file'].iloc[i]}: its time {t[i]:.9g} s does not advance "
                               f"past frame {last_frame}'s ({last:.9g} s); the tip is kept, "
                               f"with no velocity")
            measured[i] = False
        else:
            last, last_frame = t[i], int(table["frame"].iloc[i])
    if clock.success:
        # a frame after a gap in the regular clock says how many frames the camera dropped
        stamped = np.flatnonzero(np.isfinite(t))
        for i, gap in zip(stamped[1:], np.diff(clock.steps)):
            if gap > 1:
                note = f"{gap - 1} frame(s) dropped before this one (the clock skips {gap} intervals)"
                message.iloc[i] = f"{message.iloc[i]}; {note}" if message.iloc[i] else note
    contact = measured & (table["tip_search"] == "flat").to_numpy()
    # the tracker's own error per frame weighs its position (a speck on the end: larger)
    err = np.hypot(table["tip_x_err_mm"].to_numpy(float),
                   table["tip_y_err_mm"].to_numpy(float)) / math.sqrt(2.0)
    vel = tip_velocity(t, table["tip_x_mm"].to_numpy(float), table["tip_y_mm"].to_numpy(float),
                       valid=measured, contact=contact, noise_floor=noise_floor_mm, err=err)
    for i in np.flatnonzero(vel.outliers):
        status.iloc[i] = "outlier"
        message.iloc[i] = (f"{table['file'].iloc[i]}: its tip lies more than 6 sigma off the "
                           f"motion fitted through its neighbours (a distractor at the end?); "
                           f"kept, left out of the velocity")
    out = table.copy()
    out["status"], out["message"] = status, message
    out["tip_vx_m_s"], out["tip_vy_m_s"] = vel.vx / 1e3, vel.vy / 1e3
    out["tip_vx_err_m_s"], out["tip_vy_err_m_s"] = vel.vx_err / 1e3, vel.vy_err / 1e3
    out["tip_speed_m_s"], out["tip_speed_err_m_s"] = vel.speed / 1e3, vel.speed_err / 1e3
    return out.reindex(columns=table.columns), vel, clock


def _num(v):
    v = float(v)
    return v if math.isfinite(v) else None


def peak_results(vel, peak, table: pd.DataFrame, l_eg_mm: float | None) -> dict:
    """summary.json's peak speed, in m/s and s, with C = v*/sqrt(g l_eg) when l_eg is known."""
    out = {"status": peak.status, "success": peak.success, "message": peak.message,
           "method": peak.method, "window_frames": 2 * vel.window + 1,
           "noise_mm": [_num(v) for v in vel.noise], "ci_level": peak.level,
           "n_boot": peak.n_boot}
    if not peak.success:
        return out
    k = peak.index
    out.update(v_star_m_s=_num(peak.v_star / 1e3), v_star_err_m_s=_num(peak.v_star_err / 1e3),
               v_star_ci_m_s=[_num(v / 1e3) for v in peak.v_star_ci],
               v_star_bias_estimate_m_s=_num(peak.bias_estimate / 1e3),
               t_star_s=_num(peak.t_star), t_star_err_s=_num(peak.t_star_err),
               t_star_ci_s=[_num(v) for v in peak.t_star_ci],
               frame=int(table["frame"].iloc[k]), file=str(table["file"].iloc[k]))
    if l_eg_mm:
        root = math.sqrt(G * l_eg_mm * 1e-3)
        out.update(l_eg_mm=l_eg_mm, C=_num(peak.v_star / 1e3 / root),
                   C_ci=[_num(v / 1e3 / root) for v in peak.v_star_ci],
                   C_note="v* / sqrt(g l_eg); the interval does not include l_eg's uncertainty")
    return out


def _median_err(records) -> float | None:
    e = [np.hypot(*r.result.err) for r in records
         if r.result is not None and r.status in MEASURED]
    return float(np.median(e)) if e else None


def _impacts(table: pd.DataFrame) -> list[int]:
    flat = (table["tip_search"] == "flat").to_numpy() & table["status"].isin(MEASURED).to_numpy()
    meas = table["status"].isin(MEASURED).to_numpy()
    out, prev = [], None
    for i in np.flatnonzero(meas):
        if flat[i] and prev is not None and not flat[prev]:
            out.append(int(table["frame"].iloc[i]))
        prev = i
    return out


def chronophotograph_stage(folder, frames: FrameSequence, table: pd.DataFrame, vel, peak,
                           polarity: int, mm_per_px: float, title: str) -> str | None:
    """Stage: overlay frames at intervals, draw the figure, write chronophotograph.png."""
    from ..chrono import chronophotograph_figure, composite, pick_frames

    meas = table["status"].isin(MEASURED).to_numpy()
    t = table["t_s"].to_numpy(float)
    use = meas.copy()
    impacts = _impacts(table)
    if impacts:   # from the first measured frame to a little after the first impact
        k = int(np.flatnonzero(table["frame"].to_numpy() == impacts[0])[0])
        use[k + 3:] = False
    picks = pick_frames(t, use, CHRONO_FRAMES)

    def grays():            # one frame in memory at a time
        for p in picks:
            f = frames[p]
            if f.image is not None and f.ok:
                yield to_gray_float(f.image)

    try:
        img = composite(grays(), polarity=polarity)
    except ValueError:      # none of them could be read again
        return None
    xy = table[["tip_x_px", "tip_y_px"]].to_numpy(float)
    v = table["tip_speed_m_s"].to_numpy(float)
    kw = {}
    if peak is not None and peak.success:
        kw = dict(t_star=peak.t_star, v_star=peak.v_star / 1e3,
                  v_star_ci=np.array(peak.v_star_ci) / 1e3)
    fig = chronophotograph_figure(img, xy, t, v, mm_per_px=mm_per_px,
                                  speed_err=table["tip_speed_err_m_s"].to_numpy(float),
                                  flight=meas & ~vel.contact, title=title, **kw)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(folder.path(CHRONO_NAME), buf.getvalue())
    return CHRONO_NAME


def _overlay_caption(row: pd.Series) -> str:
    line = f"{row['file']}  (frame {int(row['frame'])})  status: {row['status']}"
    more = []
    if "tip_x_mm" in row and np.isfinite(row["tip_x_mm"]):
        more.append(f"tip x = {row['tip_x_mm']:.2f}, y = {row['tip_y_mm']:.2f} mm "
                    f"({row.get('tip_search', '')})")
    if "tip_speed_m_s" in row and np.isfinite(row["tip_speed_m_s"]):
        more.append(f"speed {row['tip_speed_m_s']:.3f} +- {row['tip_speed_err_m_s']:.3f} m/s")
    text = [line] + ["   ".join(more)] if more else [line]
    if row["status"] not in MEASURED and row["message"]:
        msg = str(row["message"])
        text.append(msg if len(msg) <= 100 else msg[:97] + "...")
    return "\n".join(text)


def unfold_stages(folder, scene: Scene, plan: Plan, kernel: Callable, frames: FrameSequence,
                  source: FrameSource, *, jobs: int, overlays: int, progress) -> UnfoldDone:
    """The unfold scene's stages, in the order of the module docstring."""
    from ..qa import fold_overlay
    from .run import draw_overlays, report_timing, write_measurements

    mpp = scene.camera.mm_per_px
    l_eg = scene.sheet.l_eg_mm if plan.runs("scale_by_l_eg") else None
    cols = C.unfold_columns(plan.measured, l_eg=l_eg is not None, timed=True)
    results: dict = {"calibration": {"mm_per_px": mpp, "l_eg_mm": scene.sheet.l_eg_mm,
                                     "l_eg_source": scene.sheet.l_eg_source}}
    table = None
    liftoff = {"status": "not_run", "column": float("nan")}
    if plan.runs("find_table"):
        table, why, used = find_table_stage(frames)
        if table is None:
            results["table"] = {"status": "no_table", "message": why}
        else:
            results["table"] = {"status": "ok", "row0_px": table.row0, "slope": table.slope,
                                "tilt_deg": math.degrees(math.atan(table.slope)),
                                "thickness_mm": table.thickness_px * mpp,
                                "polarity": "dark" if table.polarity < 0 else "bright",
                                "rms_px": table.rms_px, "frames": used}
            liftoff = find_liftoff_stage(frames, table)
            results["liftoff"] = {**liftoff, "x_err_mm": _num(liftoff["err_px"] * mpp)}
    if table is not None:
        records = track_stage(frames, source, kernel, table, liftoff["column"], jobs=jobs,
                              progress=progress)
    else:
        why = results.get("table", {}).get("message", "")
        records = [FrameRecord(f.index, f.name, f.timestamp_s, f.status if not f.ok else
                               ("no_table" if plan.runs("find_table") else "ok"),
                               f.message if not f.ok else
                               (f"{f.name}: no lower layer found in the clip ({why})"
                                if plan.runs("find_table") else "")) for f in frames]
    t_measured = time.perf_counter()
    out = calibrate_stage(records, table, liftoff["column"], mpp, [c for c in cols
                                                                    if "_over_l" not in c])
    vel = peak = None
    if plan.runs("differentiate") and table is not None:
        out, vel, clock = differentiate_stage(out, noise_floor_mm=0.05 * mpp,
                                              nominal_fps=scene.camera.fps)
        results["speed"] = {"method": vel.method, "window_frames": 2 * vel.window + 1,
                            "clock": clock.as_dict(),
                            "noise_mm": [_num(v) for v in vel.noise],
                            "segments": len(vel.segments), "impact_frames": _impacts(out)}
        if plan.runs("peak_speed"):
            peak = peak_speed(vel, rng=np.random.default_rng(0))
            results["peak_speed"] = peak_results(vel, peak, out, l_eg)
    if l_eg is not None:
        for c in ("tip_x", "tip_y"):
            if f"{c}_over_l" in cols:
                out[f"{c}_over_l"] = out[f"{c}_mm"] / l_eg
    out = out.reindex(columns=cols)
    if table is not None:
        meas = out["status"].isin(MEASURED)
        results["tracking"] = {
            "measured": int(meas.sum()),
            "by_search": {str(k): int(v) for k, v in out["tip_search"].value_counts().items()},
            "reacquired_frames": [int(f) for f in out["frame"][out["status"] == "reacquired"]],
            "median_tip_err_px": _median_err(records)}
    timing = report_timing(frames) if plan.runs("report_timing") else None
    write_measurements(folder, out)
    drawn = []
    if plan.runs("draw_chronophotograph"):
        name = None
        if vel is not None and out["status"].isin(MEASURED).any():
            name = chronophotograph_stage(folder, frames, out, vel, peak, table.polarity, mpp,
                                          f"{scene.folder.name}: tip trajectory coloured by speed")
        results["chronophotograph"] = name or {"status": "not_drawn",
                                               "message": "no frame has a measured tip"}
    if plan.runs("draw_overlays"):
        def draw(gray, result, text):
            ok = result is not None and result.status in MEASURED
            fake = FoldFrameResult("ok" if ok else str(getattr(result, "status", "none")), "",
                                   table=table, tip_xy=result.xy if ok else (np.nan, np.nan))
            return fold_overlay(gray, fake, text)

        drawn += draw_overlays(folder, frames, records, out, overlays, draw=draw,
                               caption=_overlay_caption)
    return UnfoldDone(records, out, C.empty_table(C.CENTERLINE_COLUMNS), results, timing,
                      drawn, t_measured)
