"""Frame sources: an image folder in natural order, or one video file, read lazily.

:func:`open_frames` returns a :class:`FrameSequence`, a sequence in the pims sense: ``len``,
integer indexing (negative too), slicing and index lists that return lazy sub-sequences,
iteration, and a context manager that releases a video handle. Nothing is decoded until a
frame is asked for, and a decoded frame is never cached: memory does not grow with the
number of frames.

Every file that matches is a frame. One that cannot be read comes back as a :class:`Frame`
with ``image=None``, a ``status`` code and a ``message`` naming the file and what was
expected; reading it never raises, so one bad frame never stops a folder nor disappears
from its table.
"""
from __future__ import annotations

import collections.abc
import fnmatch
import logging
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from ._readers import FolderReader, FrameSourceError, VideoReader
from .timing import TimestampError, TimingReport, read_timestamps, timing_report

logger = logging.getLogger(__name__)

IMAGE_EXTENSIONS = (".png", ".tif", ".tiff", ".jpg", ".jpeg", ".bmp")
VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv", ".m4v")
#: every value :attr:`Frame.status` takes
STATUSES = ("ok", "unreadable", "empty_file", "truncated", "not_an_image", "size_mismatch",
            "decode_error")
#: never frames, whatever the pattern: the scene's own files (matched case-insensitively)
SKIPPED = ("scene.toml", "truth*.csv")

_EXPECTED = {
    "unreadable": "expected a file this process can read",
    "empty_file": "expected image data (was the file still being written?)",
    "truncated": "expected a complete file (was it still being written, or cut short by a copy?)",
    "not_an_image": "expected PNG, TIFF, JPEG or BMP data",
    "decode_error": "expected an image OpenCV can decode",
}


def natural_key(name: str) -> tuple:
    """Sort key putting ``frame_10`` after ``frame_9``: digit runs compare as numbers.

    Text compares case-insensitively; the name itself breaks ties (``a01`` before ``a1``),
    so the order never depends on the file system.

    >>> sorted(["frame_10.png", "frame_9.png", "Frame_1.png", "frame_2.png"], key=natural_key)
    ['Frame_1.png', 'frame_2.png', 'frame_9.png', 'frame_10.png']
    """
    parts = re.split(r"(\d+)", name)
    # re.split with a group alternates text, digits, text ...: positions never mix types
    return tuple(int(p) if i % 2 else p.casefold() for i, p in enumerate(parts)), name


@dataclass(frozen=True, eq=False, repr=False)
class Frame:
    """One frame: its place in the source, the pixels as stored, and whether it is usable.

    ``index`` counts from 0 in the opened source (a sub-sequence keeps the source's numbers);
    ``image`` is uint8/uint16 (as stored), grey HxW or RGB HxWx3, None unless ``status`` is
    ``"ok"`` or ``"size_mismatch"``; ``message`` is "" for a good frame; ``timestamp_s`` is
    None when the time is unknown.
    """
    index: int
    name: str
    path: Path
    image: np.ndarray | None
    status: str
    message: str
    timestamp_s: float | None

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def __repr__(self) -> str:
        pixels = (f"shape={self.image.shape}, dtype={self.image.dtype}"
                  if self.image is not None else "image=None")
        return (f"Frame(index={self.index}, name={self.name!r}, status={self.status!r}, "
                f"{pixels}, timestamp_s={self.timestamp_s})")


class _Source:
    """What all views of one opened source share: the reader, the clock, the expected size."""

    def __init__(self, reader, where: Path, pattern: str | None, times, fps, fps_source):
        self.reader, self.where, self.pattern = reader, where, pattern
        self.times, self.fps, self.fps_source = times, fps, fps_source
        # The first readable frame sets the expected size. Frames below _frontier are known
        # unreadable, so sequential reading finds the reference without decoding twice.
        self._reference = (0, reader.shape) if reader.shape else None
        self._frontier = 0

    def time(self, i: int) -> float | None:
        if self.times is not None:
            t = self.times[i]
            return float(t) if np.isfinite(t) else None
        return i / self.fps if self.fps else None

    def _expected_shape(self, i: int, shape: tuple[int, int]) -> tuple[int, tuple[int, int]]:
        while self._reference is None and self._frontier < i:
            image, status, _ = self.reader.read(self._frontier)
            if status == "ok":
                self._reference = (self._frontier, image.shape[:2])
            else:
                self._frontier += 1
        if self._reference is None:       # nothing readable before i: frame i sets the size
            self._reference = (i, shape)
        return self._reference

    def frame(self, i: int) -> Frame:
        image, status, detail = self.reader.read(i)
        name = self.reader.names[i]
        if status == "ok":
            ref, expected = self._expected_shape(i, image.shape[:2])
            if image.shape[:2] != expected:
                status = "size_mismatch"
                message = (f"{name} is {image.shape[0]}x{image.shape[1]} (height x width) but the "
                           f"first readable frame, {self.reader.names[ref]}, is "
                           f"{expected[0]}x{expected[1]}; expected every frame to have one size.")
            else:
                message = ""
        else:
            if self._reference is None and i == self._frontier:
                self._frontier += 1
            message = f"{name} {detail}; {_EXPECTED[status]}."
            logger.debug("%s", message)
        return Frame(index=i, name=name, path=self.reader.paths[i], image=image, status=status,
                     message=message, timestamp_s=self.time(i))


class FrameSequence:
    """A lazy sequence of :class:`Frame` from one folder or video; see :func:`open_frames`.

    Indexing with an int returns a Frame; with a slice or a list of ints, a FrameSequence
    over the same source, still unread. Frames keep their index in the opened source.
    """

    def __init__(self, source: _Source, indices: Sequence[int]):
        self._source = source
        self._indices = indices

    def __len__(self) -> int:
        return len(self._indices)

    def __getitem__(self, key):
        if isinstance(key, slice):
            return FrameSequence(self._source, self._indices[key])
        if isinstance(key, (int, np.integer)):
            n = len(self)
            if not -n <= key < n:
                raise IndexError(f"frame {key} is out of range for a sequence of {n} frames")
            return self._source.frame(self._indices[int(key)])
        if isinstance(key, (list, tuple, np.ndarray)) and not isinstance(key, str):
            picks = np.asarray(key)
            if picks.ndim > 1 or (picks.size and not np.issubdtype(picks.dtype, np.integer)):
                raise TypeError(f"frames are picked by integer positions; got {picks.dtype} "
                                f"array of shape {picks.shape}")
            picks = picks.astype(np.int64).ravel()
            n = len(self)
            if ((picks < -n) | (picks >= n)).any():
                raise IndexError(f"positions {picks.tolist()} go out of range for {n} frames")
            return FrameSequence(self._source, tuple(self._indices[int(k)] for k in picks))
        raise TypeError(f"frames are indexed by int, slice or a list of ints, not "
                        f"{type(key).__name__}")

    def __iter__(self) -> Iterator[Frame]:
        for i in self._indices:
            yield self._source.frame(i)

    def __enter__(self) -> FrameSequence:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release the video handle, if any (shared by all views; a later read reopens it)."""
        self._source.reader.close()

    def __repr__(self) -> str:
        what = f"{self._source.where}" + (f" matching {self._source.pattern!r}"
                                          if self._source.pattern else "")
        return f"<FrameSequence of {len(self)} frames from {what}>"

    @property
    def indices(self) -> tuple[int, ...]:
        """Each frame's index in the opened source."""
        return tuple(self._indices)

    @property
    def names(self) -> list[str]:
        """Each frame's name (file name; ``clip.avi#12`` for a video), without reading pixels."""
        return [self._source.reader.names[i] for i in self._indices]

    @property
    def paths(self) -> list[Path]:
        return [self._source.reader.paths[i] for i in self._indices]

    @property
    def source(self) -> Path:
        """The folder or video file opened."""
        return self._source.where

    @property
    def is_video(self) -> bool:
        return isinstance(self._source.reader, VideoReader)

    @property
    def fps(self) -> float | None:
        """The nominal frame rate: as given, else a video's container rate, else None."""
        return self._source.fps

    @property
    def timestamps_s(self) -> np.ndarray:
        """Each frame's time (s), NaN where unknown; no pixels are read."""
        return np.array([np.nan if (t := self._source.time(i)) is None else t
                         for i in self._indices], dtype=float)

    def timing_report(self) -> TimingReport:
        """Nominal rate against per-frame timestamps: see :class:`TimingReport`."""
        s = self._source
        times = None if s.times is None else s.times[list(self._indices)]
        return timing_report(times, self._indices, nominal_fps=s.fps, fps_source=s.fps_source,
                             container_fps=s.reader.container_fps)


collections.abc.Sequence.register(FrameSequence)   # isinstance works; no eager mixins


def _skipped(name: str, extra: set[str]) -> bool:
    folded = name.casefold()
    return (name.startswith(".") or folded in extra
            or any(fnmatch.fnmatchcase(folded, p) for p in SKIPPED))


def _list_folder(folder: Path, pattern: str | None, extra_skips: set[str]):
    """The folder's frame files in natural order, or one video; raise if there are none."""
    if pattern is not None and ("/" in pattern or os.sep in pattern):
        raise FrameSourceError(f"frames pattern {pattern!r} names a path; it matches file names "
                               f"in {folder} only (open a sub-folder by its own path)")
    images, videos, others = [], [], []
    with os.scandir(folder) as entries:
        for entry in entries:
            if _skipped(entry.name, extra_skips) or entry.is_dir():
                continue                  # a broken link is not a dir: it stays, as unreadable
            suffix = Path(entry.name).suffix.lower()
            if pattern is not None and not fnmatch.fnmatchcase(entry.name.casefold(),
                                                                 pattern.casefold()):
                others.append(entry.name)
            elif suffix in VIDEO_EXTENSIONS:
                videos.append(entry.name)
            elif pattern is not None or suffix in IMAGE_EXTENSIONS:
                images.append(entry.name)
            else:
                others.append(entry.name)
    wanted = (f"files matching {pattern!r} (case-insensitive)" if pattern is not None else
              f"images ({' '.join(IMAGE_EXTENSIONS)}, any case) or one video "
              f"({' '.join(VIDEO_EXTENSIONS)})")
    if images and videos and pattern is None:
        # camera software often exports a preview clip beside the frames: the frames win
        logger.info("%s: reading the %d images; ignoring video file(s) %s", folder, len(images),
                    ", ".join(sorted(videos)))
    elif images and videos:
        raise FrameSourceError(f"{folder}: {wanted} include both images and video files "
                               f"({', '.join(sorted(videos))}); give a pattern that picks one")
    elif len(videos) > 1:
        raise FrameSourceError(f"{folder}: {len(videos)} video files ({', '.join(sorted(videos))}); "
                               f"give a pattern naming the one to read")
    elif videos:
        return folder / videos[0]
    if not images:
        seen = sorted(others, key=natural_key)
        holds = (f"it holds {len(seen)} other file(s): {', '.join(seen[:6])}"
                 f"{' ...' if len(seen) > 6 else ''}" if seen else "it holds no files")
        raise FrameSourceError(f"no frames in {folder}: looked for {wanted}, skipping sub-folders, "
                               f"hidden files, scene.toml and truth*.csv; {holds}")
    return [folder / name for name in sorted(images, key=natural_key)]


def open_frames(folder, pattern: str | None = None, *, timestamps=None,
                fps: float | None = None) -> FrameSequence:
    """Open an image folder (natural order) or a video file as a lazy :class:`FrameSequence`.

    Parameters
    ----------
    folder : path
        A folder of frames, a video file (.mp4 .avi .mov .mkv .m4v), or a single image file.
        A folder with no images but exactly one video reads that video.
    pattern : str, optional
        Glob on file names in the folder (``"*.png"``), matched case-insensitively. Default:
        every file with an image extension. Hidden files, sub-folders, ``scene.toml`` and
        ``truth*.csv`` are skipped either way; every other match is a frame, readable or not.
    timestamps : path or array_like, optional
        Per-frame times (s): a CSV with columns ``frame, t_s`` (``frame`` a 0-based index or a
        file name; a relative path is looked for beside the frames first), or one value per
        frame. When given, frame times follow it (NaN/missing rows give None) and ``fps``
        stays the nominal rate that :meth:`FrameSequence.timing_report` checks it against.
    fps : float, optional
        Nominal frame rate; without timestamps a frame's time is ``index / fps``. For a video
        it defaults to the file's own rate (often a playback rate for high-speed cameras).

    Raises
    ------
    FrameSourceError
        Nothing to read: no such path, no match (the message says what was looked for and
        where), an unopenable video, or timestamps that do not fit the frames.

    Examples
    --------
    >>> import tempfile
    >>> from foldvision.io import write_image_atomic
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     for i in (10, 9, 1):
    ...         _ = write_image_atomic(f"{folder}/frame_{i}.png", np.full((2, 3), i, np.uint8))
    ...     frames = open_frames(folder, fps=1000.0)
    ...     last = frames[-1]
    >>> frames.names
    ['frame_1.png', 'frame_9.png', 'frame_10.png']
    >>> last.index, last.status, last.image.shape, last.timestamp_s
    (2, 'ok', (2, 3), 0.002)
    """
    where = Path(folder)
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise FrameSourceError(f"fps must be a positive number of frames per second, got {fps!r}")
    if pattern is not None and not isinstance(pattern, str):
        raise TypeError(f"pattern must be a glob string like '*.png', got {type(pattern).__name__}")
    base = where if where.is_dir() else where.parent
    if isinstance(timestamps, (str, os.PathLike)) and not Path(timestamps).is_absolute() \
            and (base / timestamps).is_file():
        timestamps = base / timestamps
    if where.is_dir():
        skip = ({Path(timestamps).name.casefold()} if isinstance(timestamps, (str, os.PathLike))
                and Path(timestamps).resolve().parent == where.resolve() else set())
        found = _list_folder(where, pattern, skip)
    elif where.is_file():
        if pattern is not None:
            raise FrameSourceError(f"{where} is a file; a pattern applies to a folder of frames")
        if where.suffix.lower() in VIDEO_EXTENSIONS:
            found = where
        elif where.suffix.lower() in IMAGE_EXTENSIONS:
            found = [where]
        else:
            raise FrameSourceError(f"{where} is neither a folder of frames, an image "
                                   f"({' '.join(IMAGE_EXTENSIONS)}) nor a video "
                                   f"({' '.join(VIDEO_EXTENSIONS)}); for a scene, give its folder")
    else:
        raise FrameSourceError(f"{where}: no such folder or video file (expected a folder of "
                               f"frames or a {'/'.join(VIDEO_EXTENSIONS)} file)")
    reader = VideoReader(found) if isinstance(found, Path) else FolderReader(found)
    try:
        times = None if timestamps is None else read_timestamps(
            timestamps, reader.names, by_name=isinstance(reader, FolderReader))
    except TimestampError as exc:
        reader.close()
        raise FrameSourceError(str(exc)) from None
    fps_source = "given" if fps else None
    if fps is None and reader.container_fps:
        fps, fps_source = reader.container_fps, "video container"
    source = _Source(reader, where if isinstance(reader, FolderReader) else found, pattern,
                     times, fps, fps_source)
    return FrameSequence(source, range(len(reader.names)))
