"""Stack scenes: the plan, kernel results -> tables, and the scene's fold count.

The kernel (:func:`foldvision.stack.measure_stack_frame`) is called with ``view`` from
``[stack] view`` ("side" by default). Per frame, measurements.csv holds the count and the
view's own columns (:data:`foldvision.columns.STACK`); a side view also writes folds.csv,
one row per U-turn (:data:`foldvision.columns.FOLD_LENGTHS`).

summary.json ``results.fold_count`` (the contract the report reads)::

    {"status", "success", "message", "n_folds", "view", "method",
     "L_over_l" | None, "R_over_l" | None, "sector_angle_deg" | None,
     "per_fold_lengths_mm": [...], "theory_bounds": {...} | None, ...}

``n_folds`` is the count every ok frame agrees on (status ``ok``); frames that disagree
give status ``frames_disagree`` with the most common count; no ok frame gives
``no_ok_frames`` and ``n_folds`` None. ``L_over_l`` is the strip's length ([sheet]
length_m, a stack hides most of it) over l_eg; ``R_over_l`` the disc's radius (measured on
the arc; [sheet] radius_m when nothing was measured) over l_eg; both None without l_eg.
``theory_bounds`` (:mod:`foldvision.theory.stacking`, when l_eg is known): ``lower`` and
``upper`` the continuous bounds, ``n_min`` and ``n_max`` the integers, ``admits`` whether
the count lies between them.
"""
from __future__ import annotations

import logging
import math
import time
from collections import Counter
from typing import Callable

import cv2
import numpy as np
import pandas as pd

from .. import columns as C
from ..qa import LIFTOFF_COLOUR, TOUCHDOWN_COLOUR, _caption, _pts, to_rgb8, _SHIFT, _ONE
from ..scene import OUTPUTS, Scene
from ..stack import StackFrameResult
from ..theory.stacking import disc_fold_bounds, strip_fold_bounds
from .loop import FrameRecord, FrameSource, measure_frames
from .plan import Plan, Stage, _kernel_name

log = logging.getLogger(__name__)


def plan_stack(scene: Scene, *, overlays: int, n_frames: int | None, timed: bool,
               kernels) -> Plan:
    view = scene.stack_view or "side"
    want = set(scene.want)
    measured = set(want)
    if "fold_lengths" in measured:
        measured.add("fold_count")       # lengths are per U-turn: the U-turns are found first
    if view == "top":
        measured.discard("fold_lengths")
    measured_t = tuple(o for o in OUTPUTS["stack"] if o in measured)
    kernel = _kernel_name("stack", kernels)
    l_eg = scene.sheet.l_eg_mm
    frames = f"{n_frames} files" if n_frames is not None else "every file"
    pattern = f"matching {scene.frames!r}" if scene.frames else "with an image extension"
    size = (scene.sheet.length_m if view == "side" else scene.sheet.radius_m)
    S = Stage
    how = ("U-turns: holes closed by the sheet above the table" if view == "side" else
           "sector angle between the two edges; n = log2(2 pi / angle)")
    stages = [
        S("read_frames", True, f"{frames} {pattern} in {scene.folder}, natural order; every "
                               f"one gets a row, readable or not"),
        S("measure_stack", bool(measured), f"per-frame kernel {kernel}, view = {view!r} "
                                           f"([stack] view): {how}" if measured else
          "nothing requested ([outputs] want is empty)"),
        S("fold_lengths", "fold_lengths" in measured,
          "gap + b of every U-turn, contacts by cubic onsets" if "fold_lengths" in measured
          else ("a top view shows no U-turns to measure" if view == "top" and
                "fold_lengths" in want else "fold_lengths not requested"), "measure_stack"),
        S("calibrate", bool(measured), f"px -> mm at {scene.camera.mm_per_px:g} mm/px "
                                       f"([camera] mm_per_px)"),
        S("theory_bounds", bool(l_eg and "fold_count" in measured),
          f"fold-count bounds of theory.stacking for {'L' if view == 'side' else 'R'} / l_eg, "
          f"l_eg = {l_eg:.6g} mm ({scene.sheet.l_eg_source})" if l_eg else
          "no l_eg: give [sheet] l_eg_mm, or youngs_modulus_Pa, thickness_m and density_kg_m3"),
        S("report_timing", timed, "the frames have times" if timed else
          "stills without fps or timestamps"),
        S("write_measurements", True, "measurements.csv: one row per frame, status and message"),
        S("write_folds", "fold_lengths" in measured, "folds.csv: one row per U-turn"
          if "fold_lengths" in measured else "no per-fold lengths measured"),
        S("draw_overlays", overlays > 0 and bool(measured),
          f"QA images of {overlays} frame(s) in overlays/" if overlays > 0 and measured
          else "--overlays 0" if overlays <= 0 else "nothing measured to draw"),
        S("write_summary", True, "summary.json: results.fold_count, the Scene, the plan; "
                                 "written last, it marks the run complete"),
    ]
    if view == "side" and size is None and l_eg:
        stages[4] = S("theory_bounds", False, "no [sheet] length_m: the strip's length is "
                                              "needed for L / l_eg")
    if view == "top" and l_eg and size is None:
        stages[4] = S("theory_bounds", stages[4].runs, stages[4].reason +
                      "; R measured on the arc")
    return Plan(kind="stack", scene=str(scene.path), want=tuple(scene.want),
                measured=measured_t, kernel=kernel, kernel_want=frozenset(measured),
                stages=tuple(stages))


def _row(rec: FrameRecord, mpp: float) -> dict:
    row = {"frame": rec.index, "file": rec.name, "status": rec.status, "message": rec.message,
           "t_s": math.nan if rec.t_s is None else rec.t_s, "n_folds": -1, "method": ""}
    r: StackFrameResult | None = rec.result
    if r is None:
        return row
    row.update(n_folds=int(r.n_folds), method=r.method)
    if r.view == "top":
        deg = math.degrees
        row.update(sector_angle_deg=deg(r.sector_angle_rad),
                   sector_angle_err_deg=deg(r.sector_angle_err_rad),
                   sector_angle_area_deg=deg(r.sector_angle_area_rad),
                   n_folds_continuous=r.n_continuous, n_folds_continuous_err=r.n_continuous_err,
                   radius_mm=r.radius_px * mpp, radius_err_mm=r.radius_err_px * mpp,
                   apex_x_px=float(r.apex_xy[0]), apex_y_px=float(r.apex_xy[1]))
    else:
        row["thickness_mm"] = r.thickness_px * mpp
        lengths = [f.length_px * mpp for f in r.folds if np.isfinite(f.length_px)]
        if lengths:
            row.update(fold_length_mean_mm=float(np.mean(lengths)),
                       fold_length_min_mm=min(lengths), fold_length_max_mm=max(lengths))
    return row


def _folds(rec: FrameRecord, mpp: float, l_eg: float | None) -> pd.DataFrame | None:
    r = rec.result
    if r is None or not rec.ok or not r.folds:
        return None
    t = r.table
    rows = []
    for f in r.folds:
        x_of = (lambda u: u / math.hypot(1.0, t.slope)) if t is not None else (lambda u: u)
        row = {"frame": rec.index, "fold": f.index, "end": f.end, "gap_mm": f.gap_px * mpp,
               "b_mm": f.b_px * mpp, "fold_length_mm": f.length_px * mpp,
               "fold_length_err_mm": f.length_err * mpp, "H_mm": f.height_px * mpp,
               "liftoff_x_px": x_of(f.liftoff_u), "liftoff_err_mm": f.liftoff_err * mpp,
               "touchdown_x_px": x_of(f.touchdown_u), "touchdown_err_mm": f.touchdown_err * mpp}
        if l_eg:
            row["fold_length_over_l"] = row["fold_length_mm"] / l_eg
        rows.append(row)
    return pd.DataFrame(rows)


def _bounds(view: str, ratio: float | None, n: int | None) -> dict | None:
    if ratio is None:
        return None
    b = strip_fold_bounds(ratio) if view == "side" else disc_fold_bounds(ratio)
    return {"lower": b.lower, "upper": b.upper, "n_min": b.n_min, "n_max": b.n_max,
            "admits": None if n is None else b.admits(n),
            "rule": "theory.stacking." + ("strip_fold_bounds" if view == "side"
                                          else "disc_fold_bounds")}


def fold_count_results(table: pd.DataFrame, folds: pd.DataFrame, scene: Scene, plan: Plan,
                       method: str) -> dict:
    """results.fold_count for summary.json (module docstring)."""
    view = scene.stack_view or "side"
    l_eg = scene.sheet.l_eg_mm
    ok = table[table["status"] == "ok"]
    counts = Counter(int(v) for v in ok["n_folds"]) if len(ok) else Counter()
    out = {"status": "no_ok_frames", "success": False, "n_folds": None, "view": view,
           "method": method, "L_over_l": None, "R_over_l": None, "sector_angle_deg": None,
           "sector_angle_err_deg": None, "per_fold_lengths_mm": [],
           "per_fold_lengths_err_mm": [], "theory_bounds": None, "n_frames_ok": len(ok),
           "counts_by_frame": {str(int(f)): int(n) for f, n in zip(ok["frame"], ok["n_folds"])}}
    if not counts:
        bad = Counter(table["status"])
        out["message"] = ("no frame could be counted (" + ", ".join(
            f"{v} {k}" for k, v in sorted(bad.items())) + ")")
    else:
        n, k = counts.most_common(1)[0]
        out["n_folds"] = int(n)
        if len(counts) == 1:
            out.update(status="ok", success=True,
                       message=f"{n} fold(s), agreed by {k} ok frame(s)")
        else:
            out.update(status="frames_disagree", success=False,
                       message=f"the ok frames disagree: " + ", ".join(
                           f"{c} fold(s) in {m}" for c, m in sorted(counts.items())) +
                       f"; {n} is the most common")
    if view == "top":
        sel = ok[ok["n_folds"] == out["n_folds"]] if out["n_folds"] is not None else ok
        if len(sel) and "sector_angle_deg" in sel:
            a = sel["sector_angle_deg"].astype(float).to_numpy()
            e = sel["sector_angle_err_deg"].astype(float).to_numpy()
            out["sector_angle_deg"] = float(a.mean())
            out["sector_angle_err_deg"] = float(max(np.sqrt(np.sum(e ** 2)) / len(e),
                                                    a.std(ddof=1) / math.sqrt(len(a))
                                                    if len(a) > 1 else 0.0))
        R = float(sel["radius_mm"].mean()) if len(sel) and "radius_mm" in sel else None
        if R is None and scene.sheet.radius_m:
            R = scene.sheet.radius_m * 1e3
        out["radius_mm"] = R
        if l_eg and R:
            out["R_over_l"] = R / l_eg
        out["theory_bounds"] = _bounds("top", out["R_over_l"], out["n_folds"]) \
            if plan.runs("theory_bounds") else None
    else:
        if len(folds):
            # per-fold lengths of the first ok frame with the agreed count (one stack state)
            first = ok[ok["n_folds"] == out["n_folds"]]["frame"]
            if len(first):
                f = folds[folds["frame"] == int(first.iloc[0])]
                out["per_fold_lengths_mm"] = [float(v) for v in f["fold_length_mm"]]
                out["per_fold_lengths_err_mm"] = [float(v) for v in f["fold_length_err_mm"]]
        if l_eg and scene.sheet.length_m:
            out["L_over_l"] = scene.sheet.length_m * 1e3 / l_eg
        out["theory_bounds"] = _bounds("side", out["L_over_l"], out["n_folds"]) \
            if plan.runs("theory_bounds") else None
    return out


def _overlay(gray, result, caption: str):
    img = to_rgb8(gray)
    h, w = img.shape[:2]
    lw = max(1, round(min(h, w) / 400))
    r = result
    if r is not None and r.view == "side" and r.table is not None:
        t = r.table
        cv2.line(img, (0, int(round(t.row0))), (w - 1, int(round(t.row0 + t.slope * (w - 1)))),
                 (80, 200, 80), lw, cv2.LINE_AA)
        c = 1.0 / math.hypot(1.0, t.slope)
        for f in r.folds:
            for u, v, col in ((f.liftoff_u, f.base_v, LIFTOFF_COLOUR),
                              (f.touchdown_u, f.base_v + r.thickness_px, TOUCHDOWN_COLOUR)):
                if np.isfinite(u):
                    x = u * c - v * t.slope * c
                    y = t.row0 + t.slope * x - v / c
                    cv2.circle(img, tuple(_pts((x, y))[0, 0]), 4 * _ONE, col, lw,
                               cv2.LINE_AA, _SHIFT)
    if r is not None and r.view == "top" and np.all(np.isfinite(r.apex_xy)):
        cx, cy = r.apex_xy
        cv2.circle(img, tuple(_pts((cx, cy))[0, 0]), 5 * _ONE, LIFTOFF_COLOUR, lw,
                   cv2.LINE_AA, _SHIFT)
        if np.isfinite(r.radius_px):
            cv2.circle(img, tuple(_pts((cx, cy))[0, 0]), int(r.radius_px * _ONE),
                       TOUCHDOWN_COLOUR, lw, cv2.LINE_AA, _SHIFT)
    _caption(img, caption, ok=r is not None and r.ok)
    return img


def _caption_of(row: pd.Series) -> str:
    lines = [f"{row['file']}  (frame {int(row['frame'])})  status: {row['status']}",
             f"folds: {int(row['n_folds']) if row['n_folds'] >= 0 else '-'}"]
    if "sector_angle_deg" in row and np.isfinite(row["sector_angle_deg"]):
        lines[-1] += (f"   sector {row['sector_angle_deg']:.2f} +- "
                      f"{row['sector_angle_err_deg']:.2f} deg")
    if row["status"] != "ok" and row["message"]:
        lines.append(str(row["message"])[:100])
    return "\n".join(lines)


def stack_stages(folder, scene: Scene, plan: Plan, kernel: Callable, frames, source: FrameSource,
                 *, jobs: int, overlays: int, progress):
    """The stack scene's stages, in the plan's order."""
    from .fold import tabulate
    from .run import _Done, _read_only, draw_overlays, report_timing, write_measurements

    view = scene.stack_view or "side"
    mpp = scene.camera.mm_per_px
    l_eg = scene.sheet.l_eg_mm
    cols = C.stack_columns(plan.measured, view=view, timed=plan.runs("report_timing"))
    if plan.runs("measure_stack"):
        log.info("measuring %d frames with %s (jobs=%d)", len(frames), plan.kernel, jobs)
        records = measure_frames(frames, source, kernel, {"view": view}, jobs=jobs,
                                 progress=progress, expect=StackFrameResult)
    else:
        records = _read_only(frames)
    t_measured = time.perf_counter()
    table, _ = tabulate(records, lambda rec: _row(rec, mpp), lambda rec: None, cols,
                        centerlines=False, verb="tabulated")
    if "n_folds" in table:
        table["n_folds"] = table["n_folds"].fillna(-1).astype("int64")
    fcols = C.fold_length_columns(l_eg=bool(l_eg))
    parts = [f for f in (_folds(r, mpp, l_eg) for r in records) if f is not None] \
        if plan.runs("fold_lengths") else []
    folds = pd.concat(parts, ignore_index=True).reindex(columns=fcols) if parts \
        else C.empty_table(fcols)
    timing = report_timing(frames) if plan.runs("report_timing") else None
    write_measurements(folder, table)
    if plan.runs("write_folds"):
        from ..io import write_csv_atomic
        write_csv_atomic(folder.path("folds.csv"), folds, float_format="%.10g")
    method = next((r.result.method for r in records if r.result is not None
                   and r.result.method), "")
    results = {"calibration": {"mm_per_px": mpp, "l_eg_mm": l_eg,
                               "l_eg_source": scene.sheet.l_eg_source}}
    if "fold_count" in plan.measured:
        results["fold_count"] = fold_count_results(table, folds, scene, plan, method)
    drawn = draw_overlays(folder, frames, records, table, overlays, draw=_overlay,
                          caption=_caption_of) if plan.runs("draw_overlays") else []
    return _Done(records, table, C.empty_table(C.CENTERLINE_COLUMNS), results, timing, drawn,
                 t_measured)
