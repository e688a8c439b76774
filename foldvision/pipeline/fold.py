"""Fold scenes: kernel results in pixels -> calibrated tables, and the sweep's last stable frame.

This is where physical units appear (DESIGN.md: pixels stay inside the kernels). Lengths are
multiplied by ``[camera] mm_per_px``, areas by its square; ``_over_l`` columns divide by
l_eg from ``[sheet]`` (given, or computed from the material by :mod:`foldvision.scene`).
Positions on the frame (lift-off, touch-down, tip) stay in pixels, for QA only.

Centrelines go to the table frame of each frame's own lower-layer line (:class:`~foldvision
.kernels.Table`): ``x`` along the line from the lift-off point (positive along +image column),
``y`` the height above the lower layer's centreline, as the theory's x, y.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .. import columns as C
from ..scene import Scene
from .loop import FrameRecord

log = logging.getLogger(__name__)

LAST_STABLE_RULE = (
    "Frames are taken in order; only frames with status ok and a measured gap take part (a "
    "frame that could not be read or measured says nothing about stability, so it neither "
    "ends the sweep nor counts). The sweep lasts while the gap does not grow: a frame whose "
    "gap exceeds the previous taking-part frame's by more than 3 combined sigma (0 when "
    "uncertainties are unknown) ends it. The last stable frame is the last taking-part frame "
    "before that end, or the last one if the gap never grows.")


@dataclass(frozen=True)
class Calibration:
    """The numbers that turn pixels into physical units, unpacked from the Scene."""

    mm_per_px: float
    l_eg_mm: float | None = None      # None: no _over_l columns
    width_mm: float | None = None     # None: no volume

    @classmethod
    def from_scene(cls, scene: Scene) -> Calibration:
        w = scene.sheet.width_m
        return cls(mm_per_px=scene.camera.mm_per_px, l_eg_mm=scene.sheet.l_eg_mm,
                   width_mm=None if w is None else 1e3 * w)

    @property
    def l_eg_px(self) -> float | None:
        return None if self.l_eg_mm is None else self.l_eg_mm / self.mm_per_px


def _row(rec: FrameRecord, cal: Calibration) -> dict:
    row = {"frame": rec.index, "file": rec.name, "status": rec.status, "message": rec.message,
           "t_s": math.nan if rec.t_s is None else rec.t_s}
    r = rec.result
    if r is None:
        return row
    mm, mm2 = cal.mm_per_px, cal.mm_per_px ** 2
    row.update(H_mm=r.H_px * mm, H_err_mm=r.H_err * mm, b_mm=r.b_px * mm, b_err_mm=r.b_err * mm,
               delta_mm=r.delta_px * mm, delta_err_mm=r.delta_err * mm,
               area_mm2=r.area_px2 * mm2, area_err_mm2=r.area_err * mm2,
               end_angle_deg=r.end_angle_deg, dead_length_mm=r.dead_length_px * mm,
               liftoff_err_mm=r.liftoff_err * mm, touchdown_err_mm=r.touchdown_err * mm,
               contact_method=r.contact_method)
    for name, xy in (("liftoff", r.liftoff_xy), ("touchdown", r.touchdown_xy), ("tip", r.tip_xy)):
        row[f"{name}_x_px"], row[f"{name}_y_px"] = float(xy[0]), float(xy[1])
    if cal.width_mm is not None:
        row["volume_mm3"] = row["area_mm2"] * cal.width_mm
        row["volume_err_mm3"] = row["area_err_mm2"] * cal.width_mm
    if r.table is not None:
        row["table_tilt_deg"] = math.degrees(math.atan(r.table.slope))
        row["thickness_mm"] = r.table.thickness_px * mm
    return row


def _centerline(rec: FrameRecord, cal: Calibration) -> pd.DataFrame | None:
    r = rec.result
    if r is None or not rec.ok or r.centerline is None or r.table is None:
        return None
    xy = np.asarray(r.centerline, float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"centerline has shape {xy.shape}, expected (n, 2) x, y")
    n = len(xy)
    along = r.table.along(xy)
    lift = np.asarray(r.liftoff_xy, float)
    x0 = float(r.table.along(lift)) if np.all(np.isfinite(lift)) else float(along[0])
    if r.s_px is not None:
        s = np.asarray(r.s_px, float)
    else:                                 # the kernel should give it; the polyline's own length
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])

    def per_point(a, scale=1.0):
        if a is None:
            return np.full(n, np.nan)
        a = np.asarray(a, float)
        if a.shape != (n,):
            raise ValueError(f"a per-point array has shape {a.shape}, expected ({n},) like the "
                             f"centerline")
        return a * scale

    return pd.DataFrame({"frame": np.full(n, rec.index, dtype=np.int64),
                         "s_mm": per_point(s, cal.mm_per_px),
                         "x_mm": (along - x0) * cal.mm_per_px,
                         "y_mm": r.table.height(xy) * cal.mm_per_px,
                         "theta": per_point(r.theta),
                         "kappa_per_mm": per_point(r.kappa_per_px, 1.0 / cal.mm_per_px)})


def calibrate(records: list[FrameRecord], cal: Calibration, columns: list[str], *,
              centerlines: bool) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Stage: kernel results -> (measurements in mm with ``columns``, centrelines long table).

    A result that cannot be calibrated (a kernel returning malformed arrays) turns its frame
    into a ``kernel_error`` row instead of stopping the run.
    """
    return tabulate(records, lambda rec: _row(rec, cal), lambda rec: _centerline(rec, cal),
                    columns, centerlines=centerlines, verb="calibrated")


def tabulate(records, row_of, centerline_of, columns: list[str], *, centerlines: bool,
             verb: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Rows and centreline tables from kernel results, for any scene kind.

    ``row_of(record)`` and ``centerline_of(record)`` are the kind's own converters; a record
    they cannot convert becomes a ``kernel_error`` row ("could not be <verb>"), never a gap.
    """
    rows, lines = [], []
    for rec in records:
        try:
            row = row_of(rec)
            cl = centerline_of(rec) if centerlines else None
        except (ValueError, TypeError, IndexError, AttributeError) as exc:
            msg = f"{rec.name}: the kernel's result could not be {verb}: {exc}"
            log.warning("%s", msg)
            failed = FrameRecord(rec.index, rec.name, rec.t_s, "kernel_error", msg)
            row, cl = row_of(failed), None
        rows.append(row)
        if cl is not None:
            lines.append(cl)
    table = pd.DataFrame(rows).reindex(columns=columns) if rows else C.empty_table(columns)
    table["frame"] = table["frame"].astype("int64")
    cls = pd.concat(lines, ignore_index=True) if lines else C.empty_table(C.CENTERLINE_COLUMNS)
    return table, cls


def scale_by_l_eg(table: pd.DataFrame, l_eg_mm: float, columns: list[str]) -> pd.DataFrame:
    """Stage: add the ``_over_l`` columns named in ``columns`` (lengths / l_eg, areas / l_eg^2)."""
    out = table.copy()
    for name in columns:
        if name.endswith("_over_l2"):
            out[name] = out[name.removesuffix("_over_l2") + "_mm2"] / l_eg_mm ** 2
        elif name.endswith("_over_l"):
            out[name] = out[name.removesuffix("_over_l") + "_mm"] / l_eg_mm
    return out.reindex(columns=columns)


def last_stable(table: pd.DataFrame) -> dict:
    """Stage: the last stable frame of a sweep of decreasing gaps (rule: :data:`LAST_STABLE_RULE`).

    >>> t = pd.DataFrame({"frame": [0, 1, 2, 3, 4], "file": list("abcde"),
    ...                   "status": ["ok", "ok", "truncated", "ok", "no_fold"],
    ...                   "delta_mm": [30.0, 25.0, np.nan, 20.0, np.nan],
    ...                   "delta_err_mm": [0.1] * 5})
    >>> r = last_stable(t)
    >>> r["frame"], r["delta_mm"], r["followed_by"]
    (3, 20.0, {'frame': 4, 'file': 'e', 'status': 'no_fold'})
    """
    out = {"rule": LAST_STABLE_RULE, "status": "no_ok_frames", "frame": None, "file": None,
           "delta_mm": None, "delta_err_mm": None, "n_frames_in_sweep": 0, "ended_by": None,
           "followed_by": None}
    if "delta_mm" not in table:
        out["message"] = "no gap was measured"
        return out
    ok = table[(table["status"] == "ok") & np.isfinite(table["delta_mm"].astype(float))]
    if ok.empty:
        out["message"] = "no frame with status ok has a measured gap"
        return out
    err = ok["delta_err_mm"].astype(float).fillna(0.0).to_numpy() if "delta_err_mm" in ok \
        else np.zeros(len(ok))
    d = ok["delta_mm"].astype(float).to_numpy()
    end = len(ok)
    for k in range(1, len(ok)):
        if d[k] - d[k - 1] > 3.0 * math.hypot(err[k], err[k - 1]):
            end = k
            break
    last = ok.iloc[end - 1]
    out.update(status="ok", frame=int(last["frame"]), file=str(last["file"]),
               n_frames_in_sweep=end)
    for col in ("delta_mm", "delta_err_mm", "delta_over_l", "delta_err_over_l"):
        if col in last:
            out[col] = _num(last[col])
    later = table[table["frame"] > last["frame"]]
    if len(later):
        nxt = later.iloc[0]
        out["followed_by"] = {"frame": int(nxt["frame"]), "file": str(nxt["file"]),
                              "status": str(nxt["status"])}
    if end < len(ok):
        grew = ok.iloc[end]
        out["ended_by"] = {"frame": int(grew["frame"]), "delta_mm": float(grew["delta_mm"])}
        out["message"] = (f"the gap grows at frame {int(grew['frame'])} ({grew['delta_mm']:.4g} mm "
                          f"after {d[end - 1]:.4g} mm): the sweep ends before it, and "
                          f"{len(ok) - end} ok frame(s) from there on are not part of it")
    else:
        out["message"] = f"{end} ok frame(s) with decreasing gaps"
    return out


def _num(v):
    v = float(v)
    return v if math.isfinite(v) else None


#: per-frame quantities summarised over the ok frames in summary.json
_STATS = ("H_mm", "b_mm", "delta_mm", "area_mm2", "volume_mm3", "end_angle_deg",
          "dead_length_mm", "H_over_l", "b_over_l", "delta_over_l", "area_over_l2")


def value_stats(v: np.ndarray) -> dict:
    """n, mean, std, sem, min, max of finite per-frame values (std and sem need two)."""
    if not v.size:
        return {"n": 0}
    sd = float(v.std(ddof=1)) if v.size > 1 else None
    return {"n": int(v.size), "mean": float(v.mean()), "std": sd,
            "sem": None if sd is None else sd / math.sqrt(v.size),
            "min": float(v.min()), "max": float(v.max())}


def fold_results(table: pd.DataFrame, cal: Calibration, plan) -> dict:
    """Scene-level results of a fold scene for summary.json."""
    ok = table[table["status"] == "ok"]
    stats = {}
    for col in _STATS:
        if col not in table:
            continue
        v = ok[col].astype(float).to_numpy()
        stats[col] = value_stats(v[np.isfinite(v)])
        if not stats[col]["n"]:
            continue
        e = C.err(col) if not col.endswith("_deg") else None
        if e in ok:
            errs = ok[e].astype(float).to_numpy()
            errs = errs[np.isfinite(errs)]
            stats[col]["median_err"] = float(np.median(errs)) if errs.size else None
    results = {
        "calibration": {"mm_per_px": cal.mm_per_px, "l_eg_mm": cal.l_eg_mm,
                        "width_mm": cal.width_mm},
        "per_frame_stats": {
            "note": "over frames with status ok; mean, std and sem describe one state filmed "
                    "repeatedly, and only the range is meaningful for a sweep of gaps",
            **stats},
    }
    if plan.runs("last_stable"):
        results["last_stable"] = last_stable(table)
    if "l_eg" in plan.want:
        results["l_eg_fit"] = {"status": "not_available",
                               "message": "l_eg is given by the scene; the whole-shape fit runs "
                                          "only when it is not (foldvision report checks the "
                                          "given value against the fold shapes)"}
    return results

