"""Unfold scenes, the per-frame loop: the lower layer and the lift-off found once for the
clip, then every frame through a :class:`~foldvision.track.TipTracker`, in order (in
contiguous chunks on worker processes when ``jobs > 1``; see :mod:`.unfold`)."""
from __future__ import annotations

import logging
import math
from concurrent.futures import ProcessPoolExecutor, as_completed
import dataclasses
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..io import FrameSequence
from ..kernels import Table
from ..track import TipResult, TipTracker, default_liftoff, estimate_liftoff
from ..track.layer import TABLE_FRAMES, clip_table
from .loop import FrameRecord, FrameSource, Progress, guarded_call, worker_context, worker_failed_records

log = logging.getLogger(__name__)

#: frames tracked (not recorded) before a worker's chunk, so its first frame is tracked
WARM_UP = 3


def find_table_stage(frames: FrameSequence) -> tuple[Table | None, str, list[int]]:
    """Stage: the lower layer's line on TABLE_FRAMES readable frames spread over the clip
    (:func:`~foldvision.track.layer.clip_table`: an unreadable pick, or one where no line is
    found on the layer, is replaced by a neighbour)."""
    return clip_table(frames, picks=TABLE_FRAMES)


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
    if frame.status != "ok":
        return FrameRecord(index=frame.index, name=frame.name, t_s=frame.timestamp_s,
                           status=frame.status, message=frame.message)
    rec = guarded_call(frame, lambda: tracker.update(frame.image, frame.timestamp_s,
                                                     index=frame.index),
                       expect=TipResult, what="tip kernel")
    if rec.result is not None and rec.message and rec.status != "ok":
        rec = dataclasses.replace(rec, message=f"{frame.name}: {rec.message}")
    return rec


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
            ("foldvision.track", "foldvision.pipeline.unfold_track"))) as pool:
        futures = {pool.submit(_track_chunk, c): c for c in chunks}
        for fut in as_completed(futures):
            chunk = futures[fut]
            try:
                got = fut.result()
            except Exception as exc:   # noqa: BLE001 - a dead worker's frames are still rows
                got = worker_failed_records(frames, chunk, exc, "tracking")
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
