"""The frame loop: every frame through the kernel, in order, in one process or several.

Each frame comes back as a :class:`FrameRecord`, whatever happened to it: a file that cannot
be read keeps the reader's status (``empty_file``, ``truncated``, ``size_mismatch``, ...), a
kernel that says no keeps the kernel's status, and a kernel that raises is caught and
recorded as ``kernel_error`` with the exception in the message. One bad frame never stops
the folder and never disappears from it.

With ``jobs > 1`` the frames are cut into contiguous chunks and each worker process opens
the frame source itself (decoding runs in parallel, and no pixels are pickled); results
are put back in frame order, so the table does not depend on ``jobs``.
"""
from __future__ import annotations

import logging
import math
import multiprocessing
import os
import pickle
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..io import Frame, FrameSequence, open_frames, to_gray_float
from ..kernels import FoldFrameResult

log = logging.getLogger(__name__)

#: progress is logged every this fraction of the frames, for runs of PROGRESS_MIN frames or
#: more, and at most once every PROGRESS_INTERVAL_S seconds (a fast run logs one line)
PROGRESS_STEP = 0.05
PROGRESS_MIN = 50
PROGRESS_INTERVAL_S = 2.0


@dataclass(frozen=True)
class FrameSource:
    """How to open a scene's frames again (in a worker process): what ``open_frames`` takes."""

    folder: Path
    pattern: str | None = None
    timestamps: str | None = None
    fps: float | None = None

    def open(self) -> FrameSequence:
        return open_frames(self.folder, self.pattern, timestamps=self.timestamps, fps=self.fps)


@dataclass(frozen=True)
class FrameRecord:
    """One input frame and what became of it (``result`` None if the kernel never ran; the
    kind's result type: a FoldFrameResult, a CantileverFrameResult, ...)."""

    index: int
    name: str
    t_s: float | None
    status: str
    message: str
    result: Any = None
    kernel_ms: float = math.nan

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def measure_one(frame: Frame, kernel: Callable, kwargs: dict, *,
                expect: type = FoldFrameResult) -> FrameRecord:
    """Run ``kernel`` on one frame; never raises for anything the frame or kernel does.

    A result that is not an ``expect`` (the kind's result type) is a ``kernel_error``."""
    base = dict(index=frame.index, name=frame.name, t_s=frame.timestamp_s)
    if frame.status != "ok":
        return FrameRecord(status=frame.status, message=frame.message, **base)
    try:
        gray = to_gray_float(frame.image)
    except ValueError as exc:
        return FrameRecord(status="bad_image", message=f"{frame.name}: {exc}", **base)
    return guarded_call(frame, lambda: kernel(gray, **kwargs), expect=expect)


def guarded_call(frame: Frame, call: Callable[[], Any], *, expect: type,
                 what: str = "kernel") -> FrameRecord:
    """Run ``call()`` for one readable frame, timed; whatever it raises or returns that is not
    an ``expect`` becomes the frame's ``kernel_error`` (named, with where it was raised)."""
    base = dict(index=frame.index, name=frame.name, t_s=frame.timestamp_s)
    t0 = time.perf_counter()
    try:
        result = call()
    except Exception as exc:   # noqa: BLE001 - any kernel failure is this frame's outcome
        where = traceback.extract_tb(exc.__traceback__)[-1]
        message = (f"{frame.name}: the {what} raised {type(exc).__name__}: {exc} "
                   f"(at {Path(where.filename).name}:{where.lineno})")
        log.warning("%s", message)
        log.debug("%s traceback for %s", what, frame.name, exc_info=True)
        return FrameRecord(status="kernel_error", message=message,
                           kernel_ms=1e3 * (time.perf_counter() - t0), **base)
    ms = 1e3 * (time.perf_counter() - t0)
    if not isinstance(result, expect):
        return FrameRecord(status="kernel_error", kernel_ms=ms, **base,
                           message=f"{frame.name}: the {what} returned {type(result).__name__}, "
                                   f"expected a {expect.__name__}")
    return FrameRecord(status=str(result.status), message=str(result.message or ""),
                       result=result, kernel_ms=ms, **base)


@dataclass(frozen=True)
class _Chunk:
    source: FrameSource
    positions: tuple[int, ...]      # positions in the sequence
    names: tuple[str, ...]          # the names the main process saw there
    kernel: Callable
    kwargs: dict
    expect: type = FoldFrameResult


def _run_chunk(chunk: _Chunk) -> list[FrameRecord]:
    """Worker: open the source, check it still lists the same files, measure the chunk."""
    with chunk.source.open() as frames:
        out = []
        seen = frames.names
        for pos, name in zip(chunk.positions, chunk.names):
            if pos >= len(seen) or seen[pos] != name:
                # a file appeared or vanished after the main process listed the folder
                out.append(FrameRecord(index=pos, name=name, t_s=None, status="source_changed",
                                       message=f"{name}: the folder changed while it was being "
                                               f"analyzed (expected {name} at position {pos})"))
                continue
            out.append(measure_one(frames[pos], chunk.kernel, chunk.kwargs,
                                   expect=chunk.expect))
        return out


class Progress:
    """Logs a line every few % of a long run, and calls ``callback(done, total)`` each frame."""

    def __init__(self, total: int, callback: Callable[[int, int], None] | None = None, *,
                 interval_s: float = PROGRESS_INTERVAL_S):
        self.total, self.callback, self.done = total, callback, 0
        self.interval_s = interval_s
        self.t0 = self._last = time.perf_counter()
        self._next = PROGRESS_STEP

    def advance(self, n: int = 1) -> None:
        self.done += n
        if self.callback is not None:
            self.callback(self.done, self.total)
        frac = self.done / self.total
        if self.total < PROGRESS_MIN or frac < self._next - 1e-12:
            return
        while self._next <= frac + 1e-12:
            self._next += PROGRESS_STEP
        now = time.perf_counter()
        if now - self._last < self.interval_s and self.done < self.total:
            return
        self._last = now
        elapsed = now - self.t0
        log.info("measured %d of %d frames (%.0f%%), %.1f s, about %.0f s to go",
                 self.done, self.total, 100 * frac, elapsed,
                 elapsed / self.done * (self.total - self.done))


def quiet_threads() -> None:
    """Worker initializer: one OpenCV thread per process (the processes share the cores)."""
    import cv2

    cv2.setNumThreads(1)


def worker_context(preload=("foldvision.pipeline.loop",)):
    """Start worker processes from a fresh server process ("forkserver"; "spawn" where there
    is none), never by forking this one: a fork taken while OpenCV's thread pool holds a lock
    (it has run here: the table search, a first frame) copies the lock held, and the worker
    hangs at its first OpenCV call."""
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(list(preload))   # imported once, in the server
    return ctx


def worker_failed_records(frames: FrameSequence, chunk, exc: BaseException, doing: str) -> list[FrameRecord]:
    """The rows of a chunk whose worker process failed: every frame is still a row, with
    status ``worker_error`` and the reason (``doing``: what the worker was doing to it)."""
    why = f"{type(exc).__name__}: {exc}"
    log.error("a worker failed on frames %d-%d: %s", chunk.positions[0], chunk.positions[-1], why)
    return [FrameRecord(index=frames.indices[p], name=nm, t_s=None, status="worker_error",
                        message=f"{nm}: the worker process {doing} it failed ({why})")
            for p, nm in zip(chunk.positions, chunk.names)]


def measure_frames(frames: FrameSequence, source: FrameSource, kernel: Callable, kwargs: dict, *,
                   jobs: int = 1, progress: Callable[[int, int], None] | None = None,
                   expect: type = FoldFrameResult) -> list[FrameRecord]:
    """Every frame of ``frames`` through ``kernel(gray, **kwargs)``, results in frame order.

    ``expect`` is the kind's result type; anything else the kernel returns is a
    ``kernel_error`` row.

    ``jobs=1`` runs in this process (and the kernel is called as given, unpickled); more
    spreads contiguous chunks over that many processes, which need ``kernel`` picklable
    (a module-level function or an instance of a module-level class).
    """
    n = len(frames)
    tick = Progress(n, progress)
    if jobs <= 1 or n <= 1:
        records = []
        for frame in frames:
            records.append(measure_one(frame, kernel, kwargs, expect=expect))
            tick.advance()
        return records
    jobs = min(jobs, n)
    try:
        pickle.dumps(kernel)
    except Exception as exc:   # noqa: BLE001 - pickling raises many types
        raise ValueError(f"jobs={jobs} sends the kernel to worker processes, but it cannot be "
                         f"pickled ({type(exc).__name__}: {exc}); use a module-level function, "
                         f"or jobs=1") from None
    # several chunks per worker keeps them all busy when frames differ in cost, while each
    # chunk still amortises opening the source (a video seeks once per chunk)
    size = max(1, math.ceil(n / (4 * jobs)))
    names = frames.names
    chunks = [_Chunk(source, tuple(range(a, min(a + size, n))), tuple(names[a:a + size]),
                     kernel, kwargs, expect) for a in range(0, n, size)]
    by_pos: dict[int, FrameRecord] = {}
    with ProcessPoolExecutor(max_workers=jobs, mp_context=worker_context(),
                             initializer=quiet_threads) as pool:
        futures = {pool.submit(_run_chunk, c): c for c in chunks}
        for fut in as_completed(futures):
            chunk = futures[fut]
            try:
                got = fut.result()
            except Exception as exc:   # noqa: BLE001 - BrokenProcessPool, or the source failing
                # a worker died (a crash in native code) or could not open the source: its
                # frames are still rows, with the reason
                got = worker_failed_records(frames, chunk, exc, "measuring")
            for p, rec in zip(chunk.positions, got):
                by_pos[p] = rec
            tick.advance(len(got))
    return [by_pos[p] for p in range(n)]


def default_jobs(jobs: int | None) -> int:
    """``None`` or 0 -> the CPUs this process may use; otherwise ``jobs``."""
    if not jobs:
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except AttributeError:            # not on Linux
            return os.cpu_count() or 1
    if jobs < 0:
        raise ValueError(f"--jobs must be a positive number of processes (or 0 for all CPUs), "
                         f"got {jobs}")
    return int(jobs)
