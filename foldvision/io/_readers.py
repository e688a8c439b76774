"""Readers behind a FrameSequence: one per kind of source, each turning index -> pixels.

A reader knows its frames' ``names`` and ``paths``, the frame ``shape`` if the source fixes
it (a video does; a folder does not), a ``container_fps`` (a video's own claim, else None),
and ``read(i) -> (image, status, detail)``, which never raises for a bad frame.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ._decode import decode_image

# a forward jump this short is read through rather than seeked: a seek in a long-GOP video
# restarts decoding at the previous key frame, which costs more than a few reads
_READ_AHEAD = 16


class FrameSourceError(ValueError):
    """No frames where frames were expected; the message says what was looked for, and where."""


class FolderReader:
    """Image files; a frame's bytes are read when it is asked for."""

    def __init__(self, paths: list[Path]):
        self.paths = paths
        self.names = [p.name for p in paths]
        self.shape = None                 # unknown until a frame decodes
        self.container_fps = None

    def read(self, i: int) -> tuple[np.ndarray | None, str, str]:
        try:
            data = self.paths[i].read_bytes()
        except OSError as exc:
            return None, "unreadable", f"could not be read ({exc.strerror or exc})"
        return decode_image(data)

    def close(self) -> None:
        pass


class VideoReader:
    """One video file through cv2.VideoCapture; seeks only when a read is not the next frame."""

    def __init__(self, path: Path):
        self.path = path
        self._cap = None
        self._next = -1                   # index the capture returns on its next read
        cap = self._open()
        fps = cap.get(cv2.CAP_PROP_FPS)
        self.container_fps = float(fps) if fps and np.isfinite(fps) and fps > 0 else None
        height, width = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.shape = (height, width) if height > 0 and width > 0 else None
        count = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0))
        if count <= 0:                    # some streams do not say: count them once
            count = 0
            while cap.grab():
                count += 1
            self.close()                  # at the end now; the next read reopens at frame 0
        if count == 0:
            self.close()
            raise FrameSourceError(f"{path}: the video holds no frames that OpenCV can read")
        self.names = [f"{path.name}#{i}" for i in range(count)]
        self.paths = [path] * count

    def _open(self):
        if self._cap is None:
            cap = cv2.VideoCapture(str(self.path))
            if not cap.isOpened():
                raise FrameSourceError(f"{self.path}: OpenCV could not open this video; expected "
                                       f"a {self.path.suffix} file its FFmpeg backend can read")
            self._cap, self._next = cap, 0
        return self._cap

    def read(self, i: int) -> tuple[np.ndarray | None, str, str]:
        try:
            cap = self._open()
        except FrameSourceError as exc:   # the file went away after opening: a bad frame
            return None, "unreadable", f"could not be reopened ({exc})"
        ahead = i - self._next
        if self._next < 0 or not 0 <= ahead <= _READ_AHEAD:
            cap.set(cv2.CAP_PROP_POS_FRAMES, i)
        else:
            for _ in range(ahead):
                cap.grab()
        ok, bgr = cap.read()
        if not ok or bgr is None:
            self._next = -1               # position unknown now: seek next time
            return None, "decode_error", (f"could not be decoded (frame {i} of {len(self.names)}; "
                                          f"the video may end early or be corrupt)")
        self._next = i + 1
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), "ok", ""

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap, self._next = None, -1
