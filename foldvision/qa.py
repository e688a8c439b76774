"""QA overlays: what a kernel found, drawn in colour on the frame it found it in.

One picture per chosen frame: the lower layer's line (blue), the detected centreline
(orange), the lift-off (green), touch-down (red) and tip (magenta) points, and a caption
with the frame's status and values. These are for a person checking the measurement, so
they draw in pixels on the frame as stored; the caption text comes from the pipeline, in
physical units.

>>> import numpy as np
>>> from foldvision.kernels import FoldFrameResult, Table
>>> gray = np.full((60, 90), 0.8, np.float32)
>>> res = FoldFrameResult("ok", "", table=Table(50.0, 0.0, 2.0, 0.7, -1, 0.1),
...                       centerline=np.array([[60.0, 50.0], [45.0, 20.0], [30.0, 50.0]]),
...                       liftoff_xy=(60.0, 50.0), touchdown_xy=(30.0, 50.0), tip_xy=(30.0, 50.0))
>>> fold_overlay(gray, res, "frame 0: ok").shape
(60, 90, 3)
"""
from __future__ import annotations

import cv2
import numpy as np

from .kernels import FoldFrameResult

# RGB (write_image_atomic takes RGB)
TABLE_COLOUR = (40, 110, 255)
CENTERLINE_COLOUR = (255, 140, 0)
LIFTOFF_COLOUR = (0, 200, 0)
TOUCHDOWN_COLOUR = (230, 0, 0)
TIP_COLOUR = (230, 0, 230)
BAD_COLOUR = (255, 90, 90)        # caption text of a frame that is not ok (on a dark band)
_SHIFT = 4                                # sub-pixel drawing: coordinates in 1/16 px
_ONE = 1 << _SHIFT


def to_rgb8(gray: np.ndarray) -> np.ndarray:
    """A float grey frame in [0, 1] as uint8 RGB, contrast stretched to its 0.5-99.5 percentiles
    (a faint 12-bit frame is otherwise black)."""
    g = np.asarray(gray, np.float32)
    lo, hi = np.percentile(g, [0.5, 99.5])
    if hi <= lo:
        hi = lo + 1e-6
    u8 = (np.clip((g - lo) / (hi - lo), 0, 1) * 255).round().astype(np.uint8)
    return np.repeat(u8[..., None], 3, axis=2)


def _pts(xy) -> np.ndarray:
    return np.round(np.asarray(xy, float) * _ONE).astype(np.int32).reshape(-1, 1, 2)


def _finite(xy) -> bool:
    return xy is not None and bool(np.all(np.isfinite(np.asarray(xy, float))))


def fold_overlay(gray: np.ndarray, result: FoldFrameResult | None, caption: str) -> np.ndarray:
    """Draw ``result`` (pixels) on ``gray`` and caption it; returns uint8 RGB (H, W, 3)."""
    img = to_rgb8(gray)
    h, w = img.shape[:2]
    lw = max(1, round(min(h, w) / 400))
    radius = max(3, 3 * lw)
    if result is not None and result.table is not None:
        t = result.table
        ends = np.array([[0.0, t.row0], [w - 1.0, t.row0 + t.slope * (w - 1.0)]])
        if np.all(np.isfinite(ends)):
            cv2.line(img, tuple(_pts(ends[0])[0, 0]), tuple(_pts(ends[1])[0, 0]), TABLE_COLOUR,
                     lw, cv2.LINE_AA, _SHIFT)
    if result is not None and result.centerline is not None:
        cl = np.asarray(result.centerline, float)
        if cl.ndim == 2 and cl.shape[1] == 2:
            cl = cl[np.all(np.isfinite(cl), axis=1)]
            if len(cl) >= 2:
                cv2.polylines(img, [_pts(cl)], False, CENTERLINE_COLOUR, lw, cv2.LINE_AA, _SHIFT)
    if result is not None:
        # the touch-down ring is drawn larger: with no dead length it sits on the tip
        for xy, colour, r in ((result.liftoff_xy, LIFTOFF_COLOUR, radius),
                              (result.touchdown_xy, TOUCHDOWN_COLOUR, 2 * radius),
                              (result.tip_xy, TIP_COLOUR, radius)):
            if _finite(xy):
                cv2.circle(img, tuple(_pts(xy)[0, 0]), r * _ONE, colour, lw, cv2.LINE_AA, _SHIFT)
    _caption(img, caption, ok=result is not None and result.ok)
    return img


def _caption(img: np.ndarray, text: str, *, ok: bool) -> None:
    """Caption lines on a dark band at the top-left; red text when the frame is not ok."""
    h, w = img.shape[:2]
    scale = max(0.35, min(h, w) / 1400)
    thick = max(1, round(scale * 1.5))
    y = 0
    for line in text.splitlines():
        (tw, th), base = cv2.getTextSize(line, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)
        top = y
        y += th + base + 4
        if top >= h:
            break
        img[top:min(y, h), :min(tw + 8, w)] //= 3
        cv2.putText(img, line, (4, y - base - 2), cv2.FONT_HERSHEY_SIMPLEX, scale,
                    (255, 255, 255) if ok else BAD_COLOUR, thick, cv2.LINE_AA)


def pick_frames(n: int, k: int) -> list[int]:
    """``k`` positions spread evenly over ``n`` frames, first and last included.

    >>> pick_frames(10, 4), pick_frames(3, 5), pick_frames(0, 2)
    ([0, 3, 6, 9], [0, 1, 2], [])
    """
    if n <= 0 or k <= 0:
        return []
    return sorted({int(round(v)) for v in np.linspace(0, n - 1, min(k, n))})
