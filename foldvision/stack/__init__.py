"""Stack scenes: how many times a sheet is folded, and how much sheet each fold uses.

Two views (``[stack] view`` in scene.toml): ``side``, a strip folded back and forth on a
table, counted by its U-turns (:mod:`.side`); ``top``, a folded disc seen from above,
counted by its sector angle, which each fold halves (:mod:`.top`). Both return a
:class:`StackFrameResult` in pixels; the pipeline calibrates (:mod:`foldvision.pipeline.stack`).
"""
from __future__ import annotations

from .result import StackFrameResult, UTurnMeasurement
from .side import measure_stack_side
from .top import measure_sector

VIEWS = ("side", "top")


def measure_stack_frame(gray, *, view: str = "side") -> StackFrameResult:
    """One stack frame: the side-view or the top-view kernel; never raises on a bad frame."""
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    try:
        return measure_stack_side(gray) if view == "side" else measure_sector(gray)
    except Exception as exc:  # noqa: BLE001 - a kernel never raises on a frame
        return StackFrameResult("kernel_error", f"{type(exc).__name__}: {exc}", view=view)


__all__ = ["StackFrameResult", "UTurnMeasurement", "VIEWS", "measure_sector",
           "measure_stack_frame", "measure_stack_side"]
