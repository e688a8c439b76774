"""What the cantilever kernel returns: :class:`CantileverFrameResult`, and how a stage says no.

A stage that finds the frame cannot be measured raises :class:`FrameFailure`; the kernel
(:mod:`.kernel`) turns it into a result with that ``status`` and NaNs. Nothing outside the
kernel ever sees the exception.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

NAN = float("nan")


@dataclass(frozen=True)
class CantileverFrameResult:
    """One cantilever frame, measured. Pixel quantities in px of the input image (x = column,
    y = row); ``*_mm`` the same in millimetres; the clamp frame (``tip_mm``, ``centerline_mm``)
    has x along the overhang (away from the clamp) and y up, origin at the clamp; ``theta``
    and ``kappa_per_px`` are the centreline spline's tangent angle (positive up) and curvature
    in that frame at each centreline point (at the clamp and the tip: the spline's at its
    ends, not the short straight pieces that join them).

    ``status`` is "ok" when the centreline, L and the tip were measured; Peirce needs a chord
    angle in (0, 90) degrees and the elastica fit has its own ``fit_status`` (0 ok, see
    :class:`~foldvision.theory.CantileverFit`; -1 not run). Rigidities are per width, N m
    (N m^2 per m), and need ``areal_weight`` (N/m^2).
    """

    status: str
    message: str
    clamp_side: str = "left"
    polarity: int = 0                     # +1 strip brighter than the background, -1 darker
    centerline: np.ndarray | None = None  # (n, 2) px, clamp -> free end, sub-pixel
    s_px: np.ndarray | None = None        # arc length along it from the clamp
    theta: np.ndarray | None = None       # tangent angle (rad) in the clamp frame, per point
    kappa_per_px: np.ndarray | None = None  # d theta / d s in the clamp frame, per point
    clamp_xy: tuple = (NAN, NAN)          # px, where the strip leaves the clamp
    tip_xy: tuple = (NAN, NAN)            # px, the free end
    tip_err_px: float = NAN               # one-sigma, along the end tangent
    clamp_err_px: float = NAN             # one-sigma, across the clamp's direction
    thickness_px: float = NAN             # FWHM of the edge band across the line (median)
    scatter_px: float = NAN               # the centreline points' own scatter across the line
    length_px: float = NAN                # overhang L (arc length)
    chord_angle_deg: float = NAN          # theta = atan(-y_end / x_end)
    peirce_bending_length_px: float = NAN
    l_eg_px: float = NAN                  # elastica fit
    l_eg_stderr_px: float = NAN
    fit_rms_residual_px: float = NAN
    fit_status: int = -1
    fit_message: str = ""
    mm_per_px: float = NAN
    centerline_mm: np.ndarray | None = None   # (n, 2) in the clamp frame
    tip_mm: tuple = (NAN, NAN)            # (x_end, y_end) in the clamp frame
    length_mm: float = NAN
    peirce_bending_length_mm: float = NAN
    peirce_rigidity_N_m: float = NAN      # W L^3 cos(theta/2) / (8 tan theta)
    l_eg_mm: float = NAN
    l_eg_stderr_mm: float = NAN
    fit_rms_residual_mm: float = NAN
    rigidity_N_m: float = NAN             # W l_eg^3 from the elastica fit
    rigidity_stderr_N_m: float = NAN
    extras: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


class FrameFailure(Exception):
    """Raised by a stage when the frame cannot be measured; ``fields`` go into the result."""

    def __init__(self, status: str, message: str, **fields):
        super().__init__(message)
        self.status, self.message, self.fields = status, message, fields


def fail(status: str, message: str, **kw) -> CantileverFrameResult:
    return CantileverFrameResult(status=status, message=message, **kw)
