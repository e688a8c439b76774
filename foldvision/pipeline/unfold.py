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

The per-frame loop (the layer, the lift-off, tracking) is in :mod:`.unfold_track`, the
clip-level stages after it (calibration, speed, figure) in :mod:`.unfold_motion`; this
module plans the stages and runs them in order.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd

from .. import columns as C
from ..io import FrameSequence
from ..kernels import FoldFrameResult
from ..scene import OUTPUTS, Scene
from ..speed import peak_speed
from ..track import MEASURED
from ..track.tracker import check_neighbours
from .loop import FrameRecord, FrameSource
from .plan import Plan, Stage, _kernel_name
from .unfold_motion import (CHRONO_FRAMES, CHRONO_NAME, _impacts, _median_err, _num,
                            _overlay_caption, calibrate_stage, chronophotograph_stage,
                            differentiate_stage, peak_results)
from .unfold_track import (TABLE_FRAMES, WARM_UP, find_liftoff_stage, find_table_stage,
                           track_stage)

__all__ = ["CHRONO_FRAMES", "CHRONO_NAME", "TABLE_FRAMES", "WARM_UP", "UnfoldDone",
           "calibrate_stage", "chronophotograph_stage", "differentiate_stage",
           "find_liftoff_stage", "find_table_stage", "peak_results", "plan_unfold",
           "track_stage", "unfold_stages"]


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
    if table is not None:
        # a tip far off the motion through its neighbours (a fibre at the end): uncertain
        out = check_neighbours(out, cols=("tip_x_mm", "tip_y_mm", "tip_x_err_mm",
                                          "tip_y_err_mm"), search="tip_search", unit="mm")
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
