"""The memory: frame after frame, the tip predicted from the last ones and looked for there."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

from ..kernels import Table
from .full_search import BEYOND_FRACTION, sheet_beyond
from .layer import clip_table, with_fold_side
from .consistency import SIGMA, inconsistent_frames
from .result import MEASURED, NAN, TipResult
from .search import locate_tip


#: frames an end resting on the layer is only checked where it rests, before a full search
RECHECK_RESTING = 10


def landing_err(res: TipResult, table: Table) -> TipResult:
    """A tip in the air in the last frame and found lying on the table in this one: it
    landed during the interval, and the flat model puts it on the table's line, where the
    mid-exposure tip may still have been anything up to the clearance above it (below
    that, the free fit cannot tell it from the layer; measured: 1.6 px at a landing, 300
    fps, reported with the line's 0.26 px). Its height error becomes that of a height
    spread evenly over the clearance, and the message says so."""
    clear = 0.5 * table.thickness_px + 2.0 * table.blur_px + 1.0
    floor = clear / math.sqrt(12.0)
    ex, ey = res.err
    return dataclasses.replace(
        res, err=(ex, float(math.hypot(ey, floor))),
        lateral_err=float(math.hypot(res.lateral_err, floor)),
        message=(res.message + "; " if res.message else "") + (
            f"landed during this interval: height from the table's line, the mid-exposure "
            f"tip up to {clear:.1f} px above it"))


class TipTracker:
    """Tracks the tip through consecutive frames; one :meth:`update` per frame, in order.

    Parameters
    ----------
    table : Table
        The clip's lower-layer line.
    locate : callable
        The per-frame kernel, :func:`locate_tip` by default (a stand-in has its signature).
    liftoff_col : float, optional
        Lift-off column (tells the sheet's ends apart in a full search).
    history : int
        Frames the prediction uses (a quadratic in time through the last three measured).
    """

    def __init__(self, table: Table, *, locate=None, liftoff_col: float | None = None,
                 history: int = 8):
        self.table = table
        self.locate = locate or locate_tip
        self.liftoff_col = liftoff_col
        # (time, tip, direction, on the table)
        self._hist: list[tuple[float, np.ndarray, np.ndarray, bool]] = []
        self._levels: list[float] = []
        self._miss: list[float] = []      # recent prediction misses (px)
        self._n = history
        self._last_image = None
        self._last_index = None
        self._on_table = False
        self._resting = None       # (where the end rests on the layer, direction, frames since)
        self._out = 0              # consecutive frames with the tip out of the frame

    @property
    def level(self) -> float | None:
        return float(np.median(self._levels)) if self._levels else None

    def predict(self, t: float | None):
        """``(xy, direction, radius, spread)`` for time ``t``, or None to search the frame."""
        H = [hp for hp in self._hist if t is not None and hp[0] < t]
        if not H:
            return None
        # an impact (or a take-off) is a jump in the velocity: the motion before it says
        # nothing of the motion after (carried across a landing, the fall's deceleration
        # put the next guess 7 px above a sheet at rest), so only the frames since the tip
        # last came down on the table, or left it, are used
        flat = H[-1][3]
        k = len(H)
        while k > 0 and H[k - 1][3] == flat:
            k -= 1
        # a take-off starts where the tip lay (the position is continuous, the velocity not)
        H = H[k - 1 if k > 0 and not flat else k:]
        if len(H) == 1:
            # one frame to go by: near where it was, its speed unknown (just landed: where it
            # lies). Searching the frame instead took an end just off the layer for one
            # resting on it, every other frame, on a slow lift-off (1280 x 1024 clip)
            t_px = float(self.table.thickness_px)
            return H[-1][1].copy(), H[-1][2], 4.0 + 0.5 * t_px if flat else 3 * t_px + 10, 0.0
        (t1, p1, _, _), (t2, p2, d2, _) = H[-2], H[-1]
        if not t2 > t1:
            return None
        v = (p2 - p1) / (t2 - t1)
        dt = t - t2
        pred = p2 + v * dt
        if len(H) >= 3:
            t0, p0, _, _ = H[-3]
            if t1 > t0:
                a = 2.0 * ((p2 - p1) / (t2 - t1) - (p1 - p0) / (t1 - t0)) / (t2 - t0)
                pred = pred + 0.5 * a * dt * (dt + (t2 - t1))
        step = float(np.hypot(*(v * dt)))
        miss = float(np.max(self._miss[-5:])) if self._miss else 0.0
        t_px = float(self.table.thickness_px)
        radius = 4.0 + 0.5 * t_px + 0.3 * step + 3.0 * miss
        spread = float(np.hypot(*(v * (t2 - t1))))
        return pred, d2, radius, spread

    def _check_resting(self, image) -> TipResult | None:
        """While the end rests on the lower layer (before release), only the window where it
        rests is looked at: it is still there unless an end clear of the layer shows in it.
        A full search confirms every RECHECK_RESTING frames, and at once when the end that
        shows is not plainly one (None is returned: search the frame)."""
        xy, d, age = self._resting
        t, sg = float(self.table.thickness_px), float(self.table.blur_px)
        r = self.locate(image, self.table, guess=xy, direction=d, radius=3 * t + 10,
                        liftoff_col=self.liftoff_col)
        # clear of the layer when the end's band and the layer's no longer overlap (as for
        # a bounce, :func:`~.search.locate_tip`)
        clear = 0.5 * t + 2.0 * sg + 1.0
        if r.ok and r.search != "flat" and r.height_px >= clear:
            # it has left the layer, if what shows is an end: a tip leaving the layer starts
            # from rest, so its step is sharp (the optics' blur and a little smear), and the
            # sheet does not go on past it. Where the background filter fades the sheet near
            # the layer, a wide faint step shows on a sheet still at rest (seen: 14 px up the
            # sheet from its end, 2.9 px wide at 4% of the sheet's level, at 300 fps)
            sharp = r.edge_px <= 1.5 * sg + 1.0
            if sharp and not sheet_beyond(image, self.table, r, 0.0, mask_layer=True) \
                    > BEYOND_FRACTION:
                return r
            return None
        self._resting = (xy, d, age + 1)
        return TipResult("tip_on_layer", f"the sheet's end still rests on the lower layer near "
                         f"({xy[0]:.0f}, {xy[1]:.0f}) (looked for where it rested)",
                         search="tracked", extras={"rests_at": tuple(xy),
                                                   "direction": tuple(d)})

    def update(self, image: np.ndarray, t: float | None, *, index: int | None = None) -> TipResult:
        """The tip in this frame (``t`` its time, s; None if unknown)."""
        if self._last_image is not None and image.shape == self._last_image.shape \
                and np.array_equal(image, self._last_image):
            prev = "" if self._last_index is None else f" ({self._last_index})"
            return TipResult("duplicate_frame", f"its pixels are identical to those of the "
                             f"previous frame{prev}; a camera that repeats a frame: not measured")
        self._last_image, self._last_index = image, index
        pred = self.predict(t)
        lift = self.liftoff_col
        res = None
        if pred is None and self._resting is not None and self._resting[2] < RECHECK_RESTING:
            res = self._check_resting(image)
        if pred is None and res is None:
            res = self.locate(image, self.table, liftoff_col=lift)
        elif pred is not None:
            xy, d, radius, spread = pred
            res = self.locate(image, self.table, guess=xy, direction=d, radius=radius,
                              spread=spread, level=self.level, liftoff_col=lift,
                              on_table=self._on_table)
            if res.ok:
                self._miss.append(float(np.hypot(*(np.array(res.xy) - xy))))
            elif res.status not in ("tip_out_of_frame",):
                why = res.message
                full = self.locate(image, self.table, liftoff_col=lift, spread=spread)
                if full.ok:
                    res = dataclasses.replace(full, status="reacquired", message=(
                        f"track lost ({why}); found again by a full-frame search"))
                else:
                    res = dataclasses.replace(full, message=(
                        f"track lost ({why}); full-frame search: {full.message}"))
                self._hist.clear()
                self._miss.clear()
        if res.ok and self._out and res.status == "ok":
            res = dataclasses.replace(res, status="reacquired", message=(
                f"back in the frame after {self._out} frame(s) out of it; found by a "
                f"{'full-frame search' if res.search == 'full' else 'search near its exit'}"))
        if res.ok and res.search == "flat" and not self._on_table and self._hist:
            res = landing_err(res, self.table)
        self._out = self._out + 1 if res.status == "tip_out_of_frame" else 0
        self._on_table = res.ok and res.search == "flat"
        if res.status == "tip_on_layer" and res.search == "full" and "rests_at" in res.extras:
            self._resting = (np.array(res.extras["rests_at"]), np.array(res.extras["direction"]),
                             0)
        elif res.status != "tip_on_layer":
            self._resting = None
        if res.ok:
            self._hist.append((t if t is not None else NAN, np.array(res.xy, float),
                               np.array(res.direction, float), res.search == "flat"))
            del self._hist[:-self._n]
            if res.search != "flat" and np.isfinite(res.level):
                self._levels.append(res.level)
                del self._levels[:-10]
        elif res.status != "lost":
            self._hist.clear()
        return res


def track_tip(frames, *, table: Table | None = None, liftoff_col: float | None = None,
              locate=None) -> pd.DataFrame:
    """Track the tip through a sequence of frames: one row per frame, in pixels.

    ``frames`` is a :class:`~foldvision.io.FrameSequence` (or any sequence of objects with
    ``index``, ``name``, ``image``, ``status``, ``message``, ``timestamp_s``); unreadable
    frames keep their reader's status. Columns: frame, file, status, message, t_s, x_px,
    y_px, x_err_px, y_err_px, height_px, search.
    """
    if table is None:
        table, why, _ = clip_table(frames)
        if table is None:
            raise ValueError(f"no lower layer found in the frames: {why}")
    else:
        # which side the fold lies on, and its foot, from these frames (a line found on a
        # few frames cannot tell where the layer ends: see layer.fold_foot)
        table = with_fold_side(table, frames)
    tracker = TipTracker(table, locate=locate, liftoff_col=liftoff_col)
    rows = []
    for f in frames:
        row = {"frame": f.index, "file": f.name, "status": f.status, "message": f.message,
               "t_s": NAN if f.timestamp_s is None else f.timestamp_s}
        if f.ok:
            # without a clock, the frame index is the time (the prediction needs one)
            when = f.timestamp_s if f.timestamp_s is not None else float(f.index)
            r = tracker.update(f.image, when, index=f.index)
            row.update(status=r.status, message=r.message, x_px=r.xy[0], y_px=r.xy[1],
                       x_err_px=r.err[0], y_err_px=r.err[1], height_px=r.height_px,
                       search=r.search)
        rows.append(row)
    cols = ["frame", "file", "status", "message", "t_s", "x_px", "y_px", "x_err_px",
            "y_err_px", "height_px", "search"]
    return check_neighbours(pd.DataFrame(rows).reindex(columns=cols))


def check_neighbours(df: pd.DataFrame, *, cols=("x_px", "y_px", "x_err_px", "y_err_px"),
                     search: str = "search", unit: str = "px",
                     sigma: float = SIGMA) -> pd.DataFrame:
    """Frames tracked in flight whose tip lies more than ``sigma`` of the combined error off
    the cubic through their neighbours (:mod:`.consistency`: a fibre or a speck at the end
    moved the fitted step) become ``tip_uncertain``: position kept, its error grown to
    cover the miss, the message says by how much. ``cols`` name x, y and their errors
    (the pipeline's table has them in mm), ``search`` the column telling "flat" frames."""
    cx, cy, cex, cey = cols
    measured = df["status"].isin(MEASURED).to_numpy()
    flat = measured & (df[search] == "flat").to_numpy()
    t = df["t_s"].to_numpy(float)
    if not np.isfinite(t[measured]).all():
        t = df["frame"].to_numpy(float)        # no clock: frame indices (as the prediction)
    # only frames tracked from a prediction take part: one found by a full search after a
    # loss (a frame out of order, a jump in the clock) starts a new track, which the
    # motion of the frames around it does not describe
    tracked = (df["status"] == "ok").to_numpy() & (df[search] == "tracked").to_numpy()
    flagged = inconsistent_frames(t, df[cx].to_numpy(float), df[cy].to_numpy(float),
                                  df[cex].to_numpy(float), df[cey].to_numpy(float),
                                  tracked, segment=np.cumsum(flat | ~measured), sigma=sigma)
    if not flagged:
        return df
    df = df.copy()
    for k, (dx, dy) in flagged.items():
        i = df.index[k]
        df.loc[i, cex] = math.hypot(df.at[i, cex], dx)
        df.loc[i, cey] = math.hypot(df.at[i, cey], dy)
        df.loc[i, "status"] = "tip_uncertain"
        note = (f"the end lies {math.hypot(dx, dy):.3g} {unit} off the smooth motion through "
                f"its neighbours, beyond its stated error (a fibre or speck at the end?); its "
                f"error grown to cover that, not measured")
        msg = df.at[i, "message"]
        df.loc[i, "message"] = f"{msg}; {note}" if isinstance(msg, str) and msg else note
    return df
