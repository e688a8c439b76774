"""The ``io`` stage: frames in, files out.

- :func:`open_frames` -> :class:`FrameSequence` of :class:`Frame`: an image folder in natural
  order or a video file, read lazily; bad files are frames with a status, never exceptions
  (``frames.py``, decoding checks in ``_decode.py``).
- Timestamps kept apart from the nominal rate, and :class:`TimingReport` on how they agree
  (``timing.py``).
- :func:`to_gray_float`: any stored frame -> float32 grey in [0, 1] (``convert.py``).
- Atomic writes of text, bytes, CSV, JSON and images (``atomic.py``).

The image kernels (segment, centerline, measure) never open files: they take the arrays
this stage returns.
"""
from .atomic import (atomic_open, atomic_write_bytes, atomic_write_text, to_jsonable,
                     write_csv_atomic, write_image_atomic, write_json_atomic)
from .convert import LUMA_WEIGHTS, to_gray_float
from .frames import (IMAGE_EXTENSIONS, STATUSES, VIDEO_EXTENSIONS, Frame, FrameSequence,
                     FrameSourceError, natural_key, open_frames)
from .timing import TimestampError, TimingReport, read_timestamps, timing_report

__all__ = [
    "open_frames", "FrameSequence", "Frame", "FrameSourceError", "natural_key",
    "IMAGE_EXTENSIONS", "VIDEO_EXTENSIONS", "STATUSES",
    "TimingReport", "TimestampError", "read_timestamps", "timing_report",
    "to_gray_float", "LUMA_WEIGHTS",
    "atomic_open", "atomic_write_text", "atomic_write_bytes", "write_csv_atomic",
    "write_json_atomic", "write_image_atomic", "to_jsonable",
]
