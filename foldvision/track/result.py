"""What the tip kernel returns for one frame, and the constants its checks use."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

NAN = math.nan
#: statuses of a frame whose tip was measured
MEASURED = ("ok", "reacquired")
#: the plateau of a tracked frame must lie within this factor of the running level
LEVEL_FACTOR = 2.0
#: a floor on the reported one-sigma position error (px): what the model does not describe
#: (curvature within the fitted stretch, bilinear sampling); measured on synthetic clips
ERR_FLOOR_PX = 0.03


@dataclass(frozen=True)
class TipResult:
    """The tip in one frame (px). ``err`` is one sigma in x and y; NaN where not measured."""

    status: str
    message: str = ""
    xy: tuple = (NAN, NAN)
    err: tuple = (NAN, NAN)
    along_err: float = NAN           # along the tangent at the tip
    lateral_err: float = NAN         # across it
    direction: tuple = (NAN, NAN)    # unit tangent, pointing out of the sheet
    height_px: float = NAN           # above the lower layer's centreline
    search: str = ""                 # "tracked", "full" or "flat"
    level: float = NAN               # signal x px across the sheet near its end
    edge_px: float = NAN             # width of the fitted end step (blur + motion)
    window: tuple = (0, 0, 0, 0)     # x0, y0, x1, y1 of the pixels looked at
    extras: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status in MEASURED


