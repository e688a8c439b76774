"""What the stack kernels return: :class:`StackFrameResult` (pixels; the pipeline calibrates).

One result type for both views, so the pipeline has one table: a side view fills the U-turns
(:class:`UTurnMeasurement`, one per fold), a top view the sector's apex, radius and angle.
Fields a view does not measure stay NaN / empty. ``status`` is ``ok`` or a short reason; a
kernel never raises on a bad frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field

NAN = float("nan")


@dataclass(frozen=True)
class UTurnMeasurement:
    """One U-turn of a side view, in px along / above the bottom layer's line (u, v)."""

    index: int                 # 1-based, left to right in the image
    end: str                   # "right" or "left": the side its nose bulges to
    liftoff_u: float
    liftoff_err: float
    touchdown_u: float
    touchdown_err: float
    base_v: float              # centreline height of the layer it lifts off
    gap_px: float              # |lift-off - touch-down| along the layer
    b_px: float                # arc length of the loop's centreline, contact to contact
    length_px: float           # gap + b: the sheet the fold uses
    length_err: float
    height_px: float           # top of the loop above the layer it lifts off
    nose_u: float              # the loop's extreme along the layer on its nose side
    area_px2: float            # the hole the loop encloses (background pixels)


@dataclass(frozen=True)
class StackFrameResult:
    status: str
    message: str
    view: str = ""
    method: str = ""
    n_folds: int = -1
    # top view
    sector_angle_rad: float = NAN
    sector_angle_err_rad: float = NAN
    sector_angle_area_rad: float = NAN   # 2 A / R^2, a second estimate from the area
    n_continuous: float = NAN            # log2(2 pi / angle)
    n_continuous_err: float = NAN
    apex_xy: tuple = (NAN, NAN)
    radius_px: float = NAN
    radius_err_px: float = NAN
    area_px2: float = NAN
    # side view
    folds: tuple[UTurnMeasurement, ...] = ()
    table: object = None                 # the bottom layer's line (kernels.Table)
    thickness_px: float = NAN
    extras: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"
