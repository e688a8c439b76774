"""Geometric consistency of a measured fold: what holds for ANY sheet, whatever its mechanics.

A fold measurement can go wrong without any fit failing: a substrate read as 3.3 px thick
under a 30 px band (a dark band on a dark table) put the layer's line and both contacts
far off, and the frame came back ``ok`` with b = -334% of l_eg. The numbers themselves say
it cannot be: from the lift-off the loop rises to its top H and comes back down to the
layer, where its end lies one end height ``t_end`` above the layer's centreline (the sheet
resting on the layer: ``t_end`` = the thickness). So, with no heavy-elastica assumption,

* b, delta and H are finite and positive;
* b >= 2 H - t_end (the arc climbs H and descends H - t_end);
* b >= delta - dead (b runs from the lift-off to where the sheet meets the layer, the
  touchdown, ``dead`` short of the tip when the end rests flat: an arc is never shorter
  than the distance between its ends).

These hold for any sheet but cannot see nonsense that is consistent in itself: on that
30 px frame the trace's background removal, sized for the 3.3 px layer (a 21 px kernel),
took the band for background, and the trace was 13 px of the band's end read as a small fold (H 26 px, b 82, delta 17: all
three inequalities hold). So one more test, on what was seen: the contact models are local
(each fitted near its contact, below a tangent angle of 1.15 rad) and only bridge the
stretch next to either contact that the trace cannot resolve, so most of b must be the
refined trace itself:

* the trace's arc length >= MIN_OBSERVED_FRACTION b (on the bands bench's frames measured
  ok, 9-40 px, ``python -m foldvision.bench.bands``: 0.70-0.85; the frame above: 0.15).

Each inequality is allowed its measured uncertainty: ``n_sigma`` (3) times the combined
one-sigma errors, plus ``slack_px`` (1 px) for what the errors do not model (the
resampled spline's ends, a pixel of the end's shape). A frame failing any of them is not
a measurement, and is reported as such (status ``inconsistent_geometry``), never ``ok``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .kernels import FoldFrameResult

#: status of a frame whose numbers contradict each other
INCONSISTENT = "inconsistent_geometry"
#: the least share of b that the refined trace must cover (see the module docstring)
MIN_OBSERVED_FRACTION = 0.5


@dataclass(frozen=True)
class GeometryCheck:
    """The outcome of :func:`check_fold_geometry` (``violations``: one line per failed test)."""

    success: bool
    status: str                 # "ok" or INCONSISTENT
    message: str
    violations: tuple = ()


def _finite(x) -> bool:
    return x is not None and math.isfinite(float(x))


def _err(x) -> float:
    """An uncertainty that was not given (NaN) counts as zero: the slack still applies."""
    return float(x) if _finite(x) and float(x) > 0 else 0.0


def check_fold_geometry(*, H: float, b: float, delta: float, t_end: float, dead_length: float = 0.0,
                        H_err: float = 0.0, b_err: float = 0.0, delta_err: float = 0.0,
                        observed_px: float | None = None, n_sigma: float = 3.0,
                        slack_px: float = 1.0) -> GeometryCheck:
    """Check a fold's H, b, delta (px, with one-sigma errors) against the inequalities of the
    module docstring. ``t_end``: the end's height above the layer's centreline (px, the
    sheet's thickness when the end rests on the layer); ``dead_length``: the end's flat
    stretch on the layer, not in b (px, NaN counts as 0). ``observed_px``: the arc length
    of the centreline actually traced in the frame (None: not checked).

    >>> check_fold_geometry(H=100.0, b=260.0, delta=60.0, t_end=2.0).success
    True
    >>> check_fold_geometry(H=100.0, b=150.0, delta=60.0, t_end=2.0).status
    'inconsistent_geometry'
    """
    if not (n_sigma >= 0 and slack_px >= 0):
        raise ValueError(f"n_sigma and slack_px must be >= 0, got {n_sigma} and {slack_px}")
    bad = []
    for name, x in (("H", H), ("b", b), ("delta", delta)):
        if not _finite(x):
            bad.append(f"{name} is not a number ({x})")
        elif not float(x) > 0:
            bad.append(f"{name} = {float(x):.2f} px is not positive")
    if not bad:
        t = float(t_end) if _finite(t_end) else 0.0
        eH, eb, ed = _err(H_err), _err(b_err), _err(delta_err)
        need = 2.0 * H - t
        tol = n_sigma * math.hypot(eb, 2.0 * eH) + slack_px
        if b < need - tol:
            bad.append(f"b = {b:.2f} px is shorter than the rise and fall 2 H - t_end = {need:.2f} px "
                       f"(H {H:.2f}, t_end {t:.2f}; tolerance {tol:.2f} px)")
        dead = float(dead_length) if _finite(dead_length) else 0.0
        tol = n_sigma * math.hypot(eb, ed) + slack_px
        if b < delta - dead - tol:
            bad.append(f"b = {b:.2f} px is shorter than the distance delta - dead = {delta - dead:.2f} px "
                       f"it spans (delta {delta:.2f}, dead length {dead:.2f}; tolerance {tol:.2f} px)")
        if observed_px is not None and not observed_px >= MIN_OBSERVED_FRACTION * b:
            bad.append(f"only {observed_px:.1f} px of the b = {b:.2f} px centreline were traced in the "
                       f"frame (at least {MIN_OBSERVED_FRACTION:.0%}: the rest is the contact models' "
                       f"extrapolation)")
    if bad:
        return GeometryCheck(False, INCONSISTENT, "inconsistent fold geometry: " + "; ".join(bad), tuple(bad))
    return GeometryCheck(True, "ok", "ok")


def checked(result: FoldFrameResult, *, observed_px: float | None = None, tip=None) -> FoldFrameResult:
    """``result`` when it is not ``ok`` or passes :func:`check_fold_geometry` (the end's
    height: the layer's thickness from ``result.table``; ``observed_px``: the traced arc
    length) and ``tip`` (a :class:`foldvision.tip_check.TipCheck` of the image at the
    reported tip, None: not checked) succeeded; otherwise a result with the failed check's
    status (INCONSISTENT, or the tip check's), the numbers in its message and in
    ``extras["rejected"]``, the table kept and every measured field NaN (a frame's numbers
    that contradict each other or the image are not a measurement)."""
    if not result.ok:
        return result
    t = result.table.thickness_px if result.table is not None else float("nan")
    if tip is not None and not tip.success:
        chk = GeometryCheck(False, tip.status, tip.message, (tip.message,))
    else:
        chk = check_fold_geometry(H=result.H_px, b=result.b_px, delta=result.delta_px, t_end=t,
                                  dead_length=result.dead_length_px, H_err=result.H_err,
                                  b_err=result.b_err, delta_err=result.delta_err, observed_px=observed_px)
    if chk.success:
        return result
    rejected = {"H_px": result.H_px, "b_px": result.b_px, "delta_px": result.delta_px, "t_end_px": t,
                "dead_length_px": result.dead_length_px, "observed_px": observed_px,
                "H_err": result.H_err, "b_err": result.b_err, "delta_err": result.delta_err}
    return FoldFrameResult(status=chk.status, message=chk.message, table=result.table,
                           contact_method=result.contact_method,
                           extras={**result.extras, "rejected": rejected})
