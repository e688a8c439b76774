"""Unfold scenes, the clip-level stages after tracking: the rows in mm in the table frame,
the velocity and the peak speed, the chronophotograph and the overlays' captions."""
from __future__ import annotations

import io
import math

import numpy as np
import pandas as pd

from .. import columns as C
from ..io import FrameSequence, atomic_write_bytes, to_gray_float
from ..kernels import Table
from ..speed import tip_velocity
from ..theory.material import G
from ..track import MEASURED
from ..track.clock import regular_clock
from .loop import FrameRecord

#: frames overlaid in the chronophotograph
CHRONO_FRAMES = 12
CHRONO_NAME = "chronophotograph.png"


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
               # how t* was placed: the top's vertex, or (False) no maximum inside its band;
               # whether the clip starts on the top; what the interval reaches over for that
               t_star_vertex=bool(peak.t_star_vertex), t_star_cut=bool(peak.t_star_cut),
               t_star_span_s=[_num(v) for v in peak.t_star_span],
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
