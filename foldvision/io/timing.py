"""When each frame was taken: per-frame timestamps, the nominal rate, and how they agree.

High-speed cameras are set to a nominal rate (``[camera] fps``) and many also write a
per-frame timestamp. The two are kept apart, as pims does: the timestamps say when frames
were taken, the nominal rate says what was intended, and :class:`TimingReport` says where
they disagree (a rate off by more than 1%, dropped frames, repeated timestamps, jitter).
"""
from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

#: relative disagreement between nominal and measured rate that is reported
RATE_TOLERANCE = 0.01
#: an interval longer than this many nominal intervals means frames were dropped
GAP_FACTOR = 1.5


class TimestampError(ValueError):
    """A timestamps file or array that cannot be matched to the frames."""


def read_timestamps(timestamps, names: Sequence[str], *, by_name: bool = True) -> np.ndarray:
    """Per-frame times (s) for a sequence of ``len(names)`` frames, NaN where unknown.

    Parameters
    ----------
    timestamps : path or array_like
        A CSV with columns ``frame, t_s`` (``frame`` a 0-based index, or a frame's file name
        with or without its extension), or one time per frame.
    names : sequence of str
        The frames' names, in sequence order.
    by_name : bool
        Whether ``frame`` may hold names (False for a video, whose frames have only numbers).
    """
    n = len(names)
    if not isinstance(timestamps, (str, os.PathLike)):
        try:
            times = np.array(timestamps, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TimestampError(f"timestamps must be numbers (s), one per frame: {exc}") from None
        if times.shape != (n,):
            raise TimestampError(f"timestamps has shape {times.shape}; expected one time per "
                                 f"frame, shape ({n},)")
        return times
    path = Path(timestamps)
    try:
        table = pd.read_csv(path, skipinitialspace=True)
    except FileNotFoundError:
        raise TimestampError(f"{path}: no such timestamps file (expected a CSV with columns "
                             f"frame, t_s)") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise TimestampError(f"{path}: not a readable CSV ({exc}); expected columns frame, t_s") from None
    table.columns = [str(c).strip() for c in table.columns]
    if not {"frame", "t_s"} <= set(table.columns):
        raise TimestampError(f"{path}: timestamps need columns frame, t_s; found "
                             f"{', '.join(table.columns) or 'none'}")
    t = pd.to_numeric(table["t_s"], errors="coerce").to_numpy(float)
    for row in np.flatnonzero(np.isnan(t) & table["t_s"].notna().to_numpy()):
        raise TimestampError(f"{path}: row {row + 2}: t_s = {table['t_s'].iloc[row]!r} is not a "
                             f"number (expected seconds)")
    frames = table["frame"]
    if pd.api.types.is_integer_dtype(frames):
        where = frames.to_numpy(np.int64)
        for row in np.flatnonzero((where < 0) | (where >= n)):
            raise TimestampError(f"{path}: row {row + 2}: frame {where[row]} is out of range; "
                                 f"the sequence has {n} frames (0 to {n - 1})")
    else:
        if not by_name:
            raise TimestampError(f"{path}: the frames of a video have numbers, not names; "
                                 f"expected integer frame indices in the frame column")
        lookup = {name: i for i, name in enumerate(names)}
        stems = [Path(name).stem for name in names]
        for i, stem in enumerate(stems):       # a stem shared by two files is not a name
            if stems.count(stem) == 1:
                lookup.setdefault(stem, i)
        where = np.array([lookup.get(str(f).strip(), -1) for f in frames], dtype=np.int64)
        if len(where) and (where < 0).all():
            raise TimestampError(f"{path}: no row names a frame of this sequence (first frame "
                                 f"column value {frames.iloc[0]!r}, first frame {names[0]!r})")
        keep = where >= 0     # rows for files outside the sequence (another pattern) are ignored
        where, t = where[keep], t[keep]
    counts = np.bincount(where, minlength=n)
    for i in np.flatnonzero(counts > 1):
        raise TimestampError(f"{path}: frame {names[i]!r} has {counts[i]} rows; expected one")
    times = np.full(n, np.nan)
    times[where] = t
    return times


@dataclass(frozen=True)
class TimingReport:
    """How the frame times of a sequence hold together.

    Intervals are taken between consecutive frames that have a timestamp, in units of the
    frames' index difference (so a slice ``[::2]`` is judged against two nominal intervals).
    Dropped frames are judged against the nominal interval when a nominal rate is known (what
    the camera was set to), else against the median; jitter is the largest deviation of a
    regular interval from the median interval, so that a rate that is merely off shows up
    once, as a rate disagreement, and not as jitter on every frame.
    """
    n_frames: int
    n_timestamps: int                 # frames with a per-frame timestamp
    nominal_fps: float | None
    fps_source: str | None            # "given", "video container" or None
    container_fps: float | None       # the rate a video file claims (often a playback rate)
    median_fps: float | None          # from the per-frame timestamps
    max_jitter_s: float | None
    dropped_frames: int               # estimated frames missing in the gaps
    duplicated_frames: int            # intervals with dt <= 0
    gaps_after: tuple[int, ...]       # frame indices followed by a gap
    duplicates_at: tuple[int, ...]    # frame indices whose time does not advance
    agree: bool                       # nominal and median rate within 1% (True if either is unknown)
    message: str

    def as_dict(self) -> dict:
        return asdict(self)


def timing_report(times: np.ndarray | None, indices: Sequence[int], *, nominal_fps: float | None,
                  fps_source: str | None = None, container_fps: float | None = None) -> TimingReport:
    """Compare per-frame ``times`` (s, NaN unknown; None if there are none) with the nominal rate.

    Examples
    --------
    >>> t = [0.00, 0.01, 0.02, 0.04, 0.05, 0.05, 0.06]
    >>> r = timing_report(t, range(7), nominal_fps=100.0)
    >>> r.dropped_frames, r.duplicated_frames, r.gaps_after, r.duplicates_at
    (1, 1, (2,), (5,))
    """
    idx = np.asarray(list(indices), dtype=np.int64)
    known = np.zeros(len(idx), bool) if times is None else np.isfinite(np.asarray(times, float))
    order = np.argsort(idx[known], kind="stable")
    frame = idx[known][order]
    t = np.asarray(times, float)[known][order] if times is not None else np.empty(0)
    notes = []
    median_fps = jitter = None
    dropped, gaps, dups = 0, [], []
    if len(t) >= 2:
        steps = np.diff(frame).astype(float)
        dt = np.diff(t)
        keep = steps > 0                       # one frame listed twice (fancy indexing)
        steps, dt, after = steps[keep], dt[keep], frame[:-1][keep]
        per = dt / steps
        positive = per > 0
        if positive.any():
            t_med = float(np.median(per[positive]))
            median_fps = 1.0 / t_med
            t_ref = 1.0 / nominal_fps if nominal_fps else t_med
            is_gap = dt > (steps + GAP_FACTOR - 1.0) * t_ref
            is_dup = dt <= 0
            missing = np.rint(dt[is_gap] / t_ref) - steps[is_gap]
            dropped = int(np.maximum(missing, 1).sum())
            gaps = [int(a) for a in after[is_gap]]
            regular = ~is_gap & ~is_dup
            if regular.any():
                jitter = float(np.abs(dt[regular] - steps[regular] * t_med).max())
        dups = [int(f) for f in frame[1:][keep][dt <= 0]]

    agree = True
    if median_fps is None:
        if nominal_fps:
            notes.append(f"nominal rate {nominal_fps:g} fps ({fps_source or 'given'}); no "
                         f"per-frame timestamps to check it against")
        else:
            notes.append("no timing: neither a frame rate nor per-frame timestamps were given, "
                         "so frame times are unknown")
    elif nominal_fps:
        off = median_fps / nominal_fps - 1.0
        agree = abs(off) <= RATE_TOLERANCE
        if agree:
            notes.append(f"timestamps agree with the nominal {nominal_fps:g} fps (median "
                         f"{median_fps:.6g} fps)")
        else:
            notes.append(f"the timestamps give a median {median_fps:.6g} fps but the nominal rate "
                         f"is {nominal_fps:g} fps ({off:+.1%}); frame times follow the timestamps, "
                         f"check the camera settings")
    else:
        notes.append(f"no nominal rate given; the timestamps give a median {median_fps:.6g} fps")
    if container_fps and nominal_fps and fps_source == "given" \
            and abs(container_fps / nominal_fps - 1.0) > RATE_TOLERANCE:
        notes.append(f"the video file says {container_fps:g} fps and the given {nominal_fps:g} "
                     f"fps is used (high-speed cameras often write a playback rate into the file)")
    if fps_source == "video container":
        notes.append("the rate comes from the video file, which for a high-speed camera is often "
                     "the playback rate, not the capture rate: give fps to be sure")
    if gaps:
        notes.append(f"{dropped} dropped frame(s): gaps longer than {GAP_FACTOR:g} intervals after "
                     f"frame(s) {_some(gaps)}")
    if dups:
        notes.append(f"{len(dups)} duplicated timestamp(s): time does not advance at frame(s) "
                     f"{_some(dups)}")
    if jitter is not None:
        notes.append(f"max jitter {jitter:.3g} s")
    if len(t) and len(t) < len(idx):
        notes.append(f"{len(idx) - len(t)} of {len(idx)} frames have no timestamp")
    return TimingReport(
        n_frames=len(idx), n_timestamps=int(len(t)), nominal_fps=nominal_fps,
        fps_source=fps_source, container_fps=container_fps, median_fps=median_fps,
        max_jitter_s=jitter, dropped_frames=dropped, duplicated_frames=len(dups),
        gaps_after=tuple(gaps), duplicates_at=tuple(dups), agree=agree,
        message="; ".join(notes) + ".")


def _some(items: list[int], limit: int = 8) -> str:
    shown = ", ".join(str(i) for i in items[:limit])
    return shown + (f" and {len(items) - limit} more" if len(items) > limit else "")
