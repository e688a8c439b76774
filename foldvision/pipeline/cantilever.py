"""Cantilever scenes (Peirce test): the kernel's options from the Scene, results -> tables.

The kernel (:func:`foldvision.cantilever.measure_cantilever_frame`) is called with
``mm_per_px`` from ``[camera]``, ``clamp_side``, ``clamp_angle_deg`` and (when both
``x_px`` and ``y_px`` are given) ``clamp_xy_px`` from ``[clamp]``, ``areal_weight`` from
``[sheet] areal_weight_N_m2`` when rigidities are wanted, and ``fit_elastica`` when l_eg (or
the rigidity, which is W l_eg^3) is wanted. Its lengths come out in mm already (it is given
the calibration); this module turns them into the rows of measurements.csv and the
centrelines into the clamp frame of centerlines.csv: origin where the strip leaves the
clamp, x along the overhang (away from the clamp, whichever side it is on), y up, theta the
tangent's angle from the horizontal (positive up) and kappa_per_mm = d theta / d s, both
from the kernel's centreline spline.

Scene-level results (summary.json) are means over the frames with status ok, each with an
uncertainty (:data:`ESTIMATE_RULE`); for a single frame they are that frame's values.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import cv2
import numpy as np
import pandas as pd

from ..qa import (_ONE, _SHIFT, CENTERLINE_COLOUR, LIFTOFF_COLOUR, TIP_COLOUR, _caption,
                  _finite, _pts, to_rgb8)
from ..scene import Scene, SceneError
from .fold import value_stats
from .loop import FrameRecord

log = logging.getLogger(__name__)

ESTIMATE_RULE = (
    "value: the mean over the frames with status ok that measured it (for one frame, that "
    "frame's value). err: one sigma; for one frame its own error where the kernel gives one "
    "(none for Peirce); for several, the larger of the standard error of the mean (the "
    "frames' scatter) and the frames' own errors propagated into the mean, "
    "sqrt(sum err_i^2) / n.")

#: per-frame quantities summarised over the ok frames in summary.json
_STATS = ("L_mm", "tip_x_mm", "tip_y_mm", "chord_angle_deg", "thickness_mm",
          "peirce_bending_length_mm", "peirce_rigidity_N_m", "l_eg_mm", "L_over_l",
          "elastica_rms_mm", "elastica_rigidity_N_m")
#: the scene-level estimates, with their per-frame error column (None: the kernel gives none)
_ESTIMATES = (("l_eg_mm", "l_eg_err_mm"), ("elastica_rigidity_N_m", "elastica_rigidity_err_N_m"),
              ("peirce_bending_length_mm", None), ("peirce_rigidity_N_m", None))

CLAMP_COLOUR = LIFTOFF_COLOUR
CHORD_COLOUR = (90, 170, 255)


@dataclass(frozen=True)
class CantileverOptions:
    """What the cantilever kernel needs from the Scene, unpacked once (kernels never see it)."""

    mm_per_px: float
    clamp_side: str = "left"
    clamp_angle_deg: float = 0.0
    clamp_xy_px: tuple[float, float] | None = None
    areal_weight_N_m2: float | None = None

    @classmethod
    def from_scene(cls, scene: Scene) -> CantileverOptions:
        """Raises SceneError if ``[clamp]`` gives only one of ``x_px`` and ``y_px``."""
        c = scene.clamp
        xy = None
        if c is not None and (c.x_px is not None or c.y_px is not None):
            if c.x_px is None or c.y_px is None:
                given, missing = ("x_px", "y_px") if c.y_px is None else ("y_px", "x_px")
                raise SceneError(f"{scene.path}: [clamp] gives {given} but not {missing}; the "
                                 f"clamp point needs both (image column and row, px), or "
                                 f"neither for a clamp on the image edge")
            xy = (float(c.x_px), float(c.y_px))
        return cls(mm_per_px=scene.camera.mm_per_px,
                   clamp_side=c.side if c is not None else "left",
                   clamp_angle_deg=c.angle_deg if c is not None else 0.0, clamp_xy_px=xy,
                   areal_weight_N_m2=scene.sheet.areal_weight_N_m2)

    def clamp_text(self) -> str:
        where = (f"at ({self.clamp_xy_px[0]:g}, {self.clamp_xy_px[1]:g}) px ([clamp] x_px, y_px)"
                 if self.clamp_xy_px is not None else f"on the image's {self.clamp_side} edge")
        return f"clamp {where}, at {self.clamp_angle_deg:g} deg"

    def kernel_kwargs(self, measured) -> dict:
        """Keyword arguments of the kernel for the plan's measured outputs."""
        rig = "rigidity" in measured and self.areal_weight_N_m2 is not None
        return {"mm_per_px": self.mm_per_px, "clamp_side": self.clamp_side,
                "clamp_angle_deg": self.clamp_angle_deg, "clamp_xy_px": self.clamp_xy_px,
                "areal_weight": self.areal_weight_N_m2 if rig else None,
                "fit_elastica": "l_eg" in measured}


def _row(rec: FrameRecord) -> dict:
    row = {"frame": rec.index, "file": rec.name, "status": rec.status, "message": rec.message,
           "t_s": math.nan if rec.t_s is None else rec.t_s,
           "elastica_status": "not_run", "elastica_message": ""}
    r = rec.result
    if r is None:
        return row
    mm = float(r.mm_per_px)
    tip_mm = tuple(map(float, r.tip_mm))
    row.update(L_mm=float(r.length_mm), L_err_mm=float(r.tip_err_px) * mm,
               tip_x_mm=tip_mm[0], tip_y_mm=tip_mm[1],
               chord_angle_deg=float(r.chord_angle_deg),
               clamp_err_mm=float(r.clamp_err_px) * mm, thickness_mm=float(r.thickness_px) * mm,
               scatter_mm=float(r.scatter_px) * mm,
               polarity={1: "bright", -1: "dark"}.get(int(r.polarity), ""),
               peirce_bending_length_mm=float(r.peirce_bending_length_mm),
               peirce_rigidity_N_m=float(r.peirce_rigidity_N_m),
               l_eg_mm=float(r.l_eg_mm), l_eg_err_mm=float(r.l_eg_stderr_mm),
               elastica_rms_mm=float(r.fit_rms_residual_mm),
               elastica_status=("ok" if r.fit_status == 0 else
                                "not_run" if r.fit_status == -1 else "failed"),
               elastica_message=str(r.fit_message),
               elastica_rigidity_N_m=float(r.rigidity_N_m),
               elastica_rigidity_err_N_m=float(r.rigidity_stderr_N_m))
    row["L_over_l"] = row["L_mm"] / row["l_eg_mm"] if row["l_eg_mm"] > 0 else math.nan
    for name, xy in (("clamp", r.clamp_xy), ("tip", r.tip_xy)):
        row[f"{name}_x_px"], row[f"{name}_y_px"] = float(xy[0]), float(xy[1])
    if not rec.ok:                  # a frame the kernel said no to has no elastica either
        row["elastica_status"], row["elastica_message"] = "not_run", ""
    return row


def centerline_table(frame: int, xy_mm, s_mm, theta=None, kappa_per_mm=None) -> pd.DataFrame:
    """One frame's centreline in the clamp frame -> the long table, with theta and kappa.

    ``theta`` and ``kappa_per_mm`` are the kernel's (from its spline) when it gives them;
    otherwise finite differences along s (second order, also at the ends) of the points.

    >>> s = np.linspace(0.0, 1.0, 51)
    >>> t = centerline_table(0, np.column_stack([np.sin(s), np.cos(s) - 1.0]), s)
    >>> bool(np.allclose(t.theta, -s, atol=1e-3)), bool(np.allclose(t.kappa_per_mm, -1, atol=1e-2))
    (True, True)
    """
    xy = np.asarray(xy_mm, float)
    s = np.asarray(s_mm, float)
    n = len(xy)
    if xy.ndim != 2 or xy.shape[1] != 2 or s.shape != (n,):
        raise ValueError(f"centerline has shape {xy.shape} and arc length {s.shape}, expected "
                         f"(n, 2) and (n,)")
    if theta is None or kappa_per_mm is None:
        theta = kappa_per_mm = np.full(n, np.nan)
        if n >= 3 and np.all(np.diff(s) > 0):
            dx = np.gradient(xy[:, 0], s, edge_order=2)
            dy = np.gradient(xy[:, 1], s, edge_order=2)
            theta = np.unwrap(np.arctan2(dy, dx))
            kappa_per_mm = np.gradient(theta, s, edge_order=2)
    theta, kappa_per_mm = np.asarray(theta, float), np.asarray(kappa_per_mm, float)
    if theta.shape != (n,) or kappa_per_mm.shape != (n,):
        raise ValueError(f"theta {theta.shape} and kappa {kappa_per_mm.shape} do not match the "
                         f"centerline's {n} points")
    return pd.DataFrame({"frame": np.full(n, frame, dtype=np.int64), "s_mm": s,
                         "x_mm": xy[:, 0], "y_mm": xy[:, 1], "theta": theta,
                         "kappa_per_mm": kappa_per_mm})


def _centerline(rec: FrameRecord) -> pd.DataFrame | None:
    r = rec.result
    if r is None or not rec.ok or r.centerline_mm is None or r.s_px is None:
        return None
    mm = float(r.mm_per_px)
    kappa = None if r.kappa_per_px is None else np.asarray(r.kappa_per_px, float) / mm
    return centerline_table(rec.index, r.centerline_mm, np.asarray(r.s_px, float) * mm,
                            r.theta, kappa)


def calibrate(records: list[FrameRecord], columns: list[str], *,
              centerlines: bool) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Stage: kernel results -> (measurements with ``columns``, centrelines long table).

    A result that cannot be tabulated (a kernel returning malformed arrays) turns its frame
    into a ``kernel_error`` row instead of stopping the run.
    """
    from .fold import tabulate

    return tabulate(records, _row, _centerline, columns, centerlines=centerlines,
                    verb="tabulated")


def _finite_values(frame: pd.DataFrame, col: str) -> np.ndarray:
    v = frame[col].astype(float).to_numpy()
    return v[np.isfinite(v)]


def estimate(ok: pd.DataFrame, col: str, err_col: str | None) -> dict:
    """Scene-level value of ``col`` over the ok frames, with its uncertainty (ESTIMATE_RULE).

    >>> t = pd.DataFrame({"x_mm": [10.0, 12.0], "x_err_mm": [0.1, 0.1]})
    >>> e = estimate(t, "x_mm", "x_err_mm")
    >>> e["value"], e["err"], e["err_from"]
    (11.0, 1.0, 'scatter')
    >>> estimate(t.iloc[:1], "x_mm", "x_err_mm")["err"]
    0.1
    """
    have = ok[np.isfinite(ok[col].astype(float))]
    v = have[col].astype(float).to_numpy()
    n = int(v.size)
    out = {"n": n, "value": None, "err": None, "err_from": None, "frames": []}
    if not n:
        return out
    out["frames"] = [int(f) for f in have["frame"]] if "frame" in have else []
    errs = have[err_col].astype(float).to_numpy() if err_col and err_col in have else None
    own = None
    if errs is not None and np.all(np.isfinite(errs)):
        own = float(math.sqrt(float(np.sum(errs ** 2)))) / n
    out["value"] = float(v.mean())
    if n == 1:
        out["err"], out["err_from"] = (own, "frame") if own is not None else (None, None)
        return out
    sem = float(v.std(ddof=1)) / math.sqrt(n)
    out["std"] = float(v.std(ddof=1))
    if own is not None and own > sem:
        out["err"], out["err_from"] = own, "frames' own errors"
    else:
        out["err"], out["err_from"] = sem, "scatter"
    return out


def results(table: pd.DataFrame, opts: CantileverOptions, plan, scene: Scene) -> dict:
    """Scene-level results of a cantilever scene for summary.json."""
    ok = table[table["status"] == "ok"]
    stats = {}
    for col in _STATS:
        if col not in table:
            continue
        stats[col] = value_stats(_finite_values(ok, col))
    estimates = {"rule": ESTIMATE_RULE}
    for col, err_col in _ESTIMATES:
        if col in table:
            estimates[col] = estimate(ok, col, err_col)
    out = {
        "calibration": {"mm_per_px": opts.mm_per_px,
                        "areal_weight_N_m2": opts.areal_weight_N_m2,
                        "clamp": {"side": opts.clamp_side, "angle_deg": opts.clamp_angle_deg,
                                  "xy_px": list(opts.clamp_xy_px) if opts.clamp_xy_px else None}},
        "estimates": estimates,
        "per_frame_stats": {
            "note": "over frames with status ok; frames of different overhangs measure the "
                    "same strip, so l_eg and the rigidities should agree between them, while "
                    "L, the tip and the chord angle differ by design",
            **stats},
    }
    if plan.runs("compare_l_eg") and "l_eg_mm" in estimates:
        e, given = estimates["l_eg_mm"], scene.sheet.l_eg_mm
        cmp = {"sheet_l_eg_mm": given, "source": scene.sheet.l_eg_source,
               "measured_l_eg_mm": e["value"], "ratio": None, "pull": None}
        if e["value"] is not None:
            cmp["ratio"] = e["value"] / given
            if e["err"]:
                cmp["pull"] = (e["value"] - given) / e["err"]
        out["l_eg_vs_sheet"] = cmp
    return out


def caption(row: pd.Series) -> str:
    """The QA caption of one frame: its status and values, in physical units."""
    lines = [f"{row['file']}  (frame {int(row['frame'])})  status: {row['status']}"]

    def has(name):
        return name in row and np.isfinite(row[name])

    if has("L_mm"):
        text = f"L = {row['L_mm']:.2f}"
        if has("L_err_mm"):
            text += f" +- {row['L_err_mm']:.2g}"
        text += f" mm   tip ({row['tip_x_mm']:.2f}, {row['tip_y_mm']:.2f}) mm"
        if has("chord_angle_deg"):
            text += f"   chord {row['chord_angle_deg']:.2f} deg"
        lines.append(text)
    vals = []
    if has("peirce_bending_length_mm"):
        vals.append(f"Peirce c = {row['peirce_bending_length_mm']:.2f} mm")
    if has("peirce_rigidity_N_m"):
        vals.append(f"G = {row['peirce_rigidity_N_m']:.4g} N m")
    if vals:
        lines.append("   ".join(vals))
    vals = []
    if has("l_eg_mm"):
        e = f" +- {row['l_eg_err_mm']:.2g}" if has("l_eg_err_mm") else ""
        vals.append(f"elastica l_eg = {row['l_eg_mm']:.2f}{e} mm")
    if has("elastica_rigidity_N_m"):
        vals.append(f"W l_eg^3 = {row['elastica_rigidity_N_m']:.4g} N m")
    if has("elastica_rms_mm"):
        vals.append(f"rms {row['elastica_rms_mm']:.3g} mm")
    if vals:
        lines.append("   ".join(vals))
    if row["status"] != "ok" and row["message"]:
        msg = str(row["message"])
        lines.append(msg if len(msg) <= 100 else msg[:97] + "...")
    return "\n".join(lines)


def overlay(gray: np.ndarray, result, caption_text: str,
            clamp_angle_deg: float = 0.0) -> np.ndarray:
    """Draw a cantilever result (pixels) on ``gray``: the centreline (orange), the chord
    clamp -> tip (light blue), the clamp point with the clamp's tangent (green) and the free
    end (magenta), over the caption; returns uint8 RGB (H, W, 3).

    >>> from foldvision.cantilever import CantileverFrameResult
    >>> res = CantileverFrameResult("ok", "", centerline=np.array([[0.0, 10.0], [40.0, 30.0]]),
    ...                             clamp_xy=(0.0, 10.0), tip_xy=(40.0, 30.0))
    >>> overlay(np.full((50, 60), 0.5, np.float32), res, "frame 0: ok").shape
    (50, 60, 3)
    """
    img = to_rgb8(gray)
    # the caption first: the clamp often sits in the top-left corner, and must stay visible
    _caption(img, caption_text, ok=result is not None and result.ok)
    h, w = img.shape[:2]
    lw = max(1, round(min(h, w) / 400))
    radius = max(3, 3 * lw)
    if result is not None and result.centerline is not None:
        cl = np.asarray(result.centerline, float)
        if cl.ndim == 2 and cl.shape[1] == 2:
            cl = cl[np.all(np.isfinite(cl), axis=1)]
            if len(cl) >= 2:
                cv2.polylines(img, [_pts(cl)], False, CENTERLINE_COLOUR, lw, cv2.LINE_AA, _SHIFT)
    if result is not None and _finite(result.clamp_xy) and _finite(result.tip_xy):
        cv2.line(img, tuple(_pts(result.clamp_xy)[0, 0]), tuple(_pts(result.tip_xy)[0, 0]),
                 CHORD_COLOUR, max(1, lw // 2), cv2.LINE_AA, _SHIFT)
    if result is not None and _finite(result.clamp_xy):
        a = math.radians(clamp_angle_deg)
        sign = -1.0 if result.clamp_side == "right" else 1.0
        d = np.array([sign * math.cos(a), -math.sin(a)]) * 4 * radius
        c = np.asarray(result.clamp_xy, float)
        cv2.line(img, tuple(_pts(c - d)[0, 0]), tuple(_pts(c + d)[0, 0]), CLAMP_COLOUR, lw,
                 cv2.LINE_AA, _SHIFT)
        cv2.circle(img, tuple(_pts(c)[0, 0]), radius * _ONE, CLAMP_COLOUR, lw, cv2.LINE_AA, _SHIFT)
    if result is not None and _finite(result.tip_xy):
        cv2.circle(img, tuple(_pts(result.tip_xy)[0, 0]), radius * _ONE, TIP_COLOUR, lw,
                   cv2.LINE_AA, _SHIFT)
    return img
