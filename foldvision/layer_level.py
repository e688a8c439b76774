"""The flat layer's level next to a contact: the substrate's line, checked where it is used.

A contact is extrapolated from heights above the flat layer, and the onset fit turns a
level error into ~7 px of contact per px (``ElasticaOnset.offset_gain``): the level is the
lift-off's largest systematic. Two references are at hand:

* the substrate's joint line (:func:`foldvision.segment.find_table`): one straight line,
  thickness and blur shared by every column from the frame's edge to the lift-off, the
  thickness tied to the loop's cross-section where the layer's own edges cannot tell it;
* a local read next to the contact (:func:`foldvision.contacts.layer_heights` over a stretch
  of ~0.45 H): a few dozen columns.

Measured on the bench's range frames and the sample sweeps (``foldvision bench vision``):
the joint line lies within 0.11 px of the truth at the lift-off on every frame whose table
fit is sound, while the local read's thickness is not determined by a few dozen columns
(under the blur it trades against the contrast, on a dark table the bottom edge hides:
0.8 px read 0.3-2.3 px, 2.2 px read 0.36-4.9 px) and a template of the wrong thickness
puts the level (t_read - t) / 2 off: 0.2-1.2 px, 1-8 px of lift-off. So the joint line is
the reference; the local read, with the joint line's own template, only checks it. Where
they disagree beyond the local read's scatter (the line a pixel off on a short stretch of
visible layer, a table fitted on the wrong stretch), the local stretch is re-read on its
own: thickness, level and tilt.

The level's one-sigma error goes with the result, per frame, into the lift-off's error:
the joint line's measured scatter, the check's standard error, the two reads' difference,
and a joint thickness the free loop contradicts. The check cannot see that last one: where
the sheet's grey is the table's the layer's bottom edge is lost, the template is placed by
its top edge, its centre is (t_read - t) / 2 off, and the local read, with the same
template, agrees with it to a few tenths of a pixel (the study's cases 69 and 193: the line
1.8 and 3.1 px off, the check 0.21 and 0.31 px, the lift-off 7.7 and 15.9 px off with 1.0
and 1.7 px stated). The loop's cross-section signal t |S - B| is blur-invariant and tells
the thickness (:func:`loop_signal`, :func:`thickness_level_sigma`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
from scipy.special import ndtr

from .contacts import _band, _layer_profiles, layer_heights, layer_thickness, with_thickness
from .fastmedian import median
from .kernels import Table

#: one-sigma error of the substrate's joint line at the lift-off when the local check agrees
#: (its offsets from the truth on the range frames and sample sweeps: rms 0.055 px, max 0.11)
JOINT_LEVEL_SIGMA_PX = 0.06
#: one-sigma error of a local re-read (its offsets with a locally read thickness: up to
#: 0.35 px with the right thickness on the range frames)
LOCAL_LEVEL_SIGMA_PX = 0.25
#: the local check accepts the joint line when its mean offset there is under this many
#: standard errors of the local read, or under LEVEL_TOLERANCE_PX (the tied template's own
#: bias on a short stretch: means 0.03-0.26 px off with the joint line within 0.11 px on the
#: range frames; on the random study's 130 frames whose line is within 0.1 px of the truth,
#: |offset| median 0.016, p99 0.079, max 0.097 px). An accepted offset is not a pass: it
#: enters the level's sigma in full (layer_reference), and so the lift-off's error
CHECK_SIGMAS = 4.0
LEVEL_TOLERANCE_PX = 0.35
#: the table's template does not describe the flat layer at all when its fit there leaves
#: a median rms above this fraction of the sheet's contrast |S - B| (noise to 5% of the
#: contrast plus the table's texture: 0.002-0.084 on sound frames of the range, the sweeps
#: and the study; 0.13-96 where the joint fit ran on the bare table beside the fold, and a
#: re-read from its levels then put b 3-95% of l_eg off: foldvision bench vision --study)
MISFIT_MAX = 0.12


#: a layer thinner than its blur: its edges do not tell its thickness (the profile's width
#: sqrt(s^2 + t^2 / 12) grows 4% from t = 0 to t = s), only its integrated contrast; taken as
#: anywhere from 0 to ~1.5 blurs, a template of the read thickness puts the level half the
#: misread off: one sigma 1.5 s / (2 sqrt(12)) = 0.22 s, which the check, run with the same
#: template, cannot see (the study's sub-pixel sheets: lift-offs 2-4 stated sigma off)
UNRESOLVED_LEVEL_SIGMA = 1.5 / (2 * np.sqrt(12.0))


def unresolved_level_sigma(table: Table) -> float:
    """The level's one-sigma error from a thickness the layer's edges cannot tell (px): 0
    for a layer thicker than its blur."""
    s = max(table.blur_px, 0.3)
    return float(UNRESOLVED_LEVEL_SIGMA * s) if table.thickness_px < s else 0.0


#: the loop's thickness (cross-section signal over the template's contrast) is good to this
#: fraction plus LOOP_THICKNESS_SD_PX, one sigma: over the true contrast it lies within 0.9-1.1
#: of the truth on the study's sound frames (0.5-40 px); over a fitted contrast the sub-blur
#: trade of S against t adds to it (the ratio to the template's own t: 0.73-1.33 on the
#: study's frames whose t is right; the width of find_table's prior from the loop)
LOOP_THICKNESS_SD = 0.25
LOOP_THICKNESS_SD_PX = 0.3


def loop_signal(residual: np.ndarray, origin, xy: np.ndarray, table: Table,
                n_points: int = 40) -> float:
    """The free loop's cross-section signal t |S - B| (grey x px), which the blur does not
    change; NaN where too little of the loop stands clear of the layer.

    ``residual``: the sheet's signal image (polarity-corrected, background removed; a crop
    whose pixel (0, 0) is the frame's ``origin``), ``xy``: the traced loop (frame px). The
    signal is summed along the normals at up to ``n_points`` trace points well above the
    layer (above 0.3 of the loop's height and clear of the layer's blurred band), over the
    sheet and four blurs each side, less the profile's baseline at its ends (a grey closing
    lies above the noise, which would add its bias times the window), and the median taken
    (fibres and specks cross a few normals)."""
    v = table.height(xy)
    t, s = table.thickness_px, max(table.blur_px, 0.3)
    idx = np.flatnonzero(v > max(0.3 * float(v.max()), 2 * t + 4 * s + 4))[2:-2]
    if idx.size < 10:
        return float("nan")
    idx = idx[:: max(1, idx.size // n_points)]
    p = xy - np.asarray(origin, float)
    tan = p[np.minimum(idx + 2, len(p) - 1)] - p[np.maximum(idx - 2, 0)]
    tan /= np.hypot(tan[:, 0], tan[:, 1])[:, None]
    step = 0.5
    half = 0.5 * t + 4 * s + 4
    r = np.arange(-half, half + 0.5 * step, step)
    px = (p[idx, 0][:, None] - r[None, :] * tan[:, 1][:, None]).astype(np.float32)
    py = (p[idx, 1][:, None] + r[None, :] * tan[:, 0][:, None]).astype(np.float32)
    prof = cv2.remap(np.asarray(residual, np.float32), px, py, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan"))
    base = np.median(np.concatenate([prof[:, :3], prof[:, -3:]], 1), axis=1)
    mass = (prof - base[:, None]).sum(1) * step
    mass = mass[np.isfinite(mass)]
    return float(np.median(mass)) if mass.size >= 10 else float("nan")


def thickness_level_sigma(table: Table, signal: float | None) -> float:
    """The level's one-sigma error from a template thickness the free loop contradicts (px).

    Where the sheet's grey is the table's, the layer's bottom edge is not seen and only its
    top edge places the template: its centre is then (t_read - t) / 2 off. The local check,
    run with the same template, reads the top edge right and cannot see it (the study's
    cases 69 and 193: 0.5 and 1.1 px sheets read 3.6 and 5.9 px thick, the line 1.8 and
    3.1 px off, the check 0.21 and 0.31 px). The loop tells the thickness: its signal
    (:func:`loop_signal`) over the template's contrast, t_loop +- (LOOP_THICKNESS_SD t_loop
    + LOOP_THICKNESS_SD_PX); the part of the disagreement beyond twice that enters at half
    its size. 0 where they agree (every study frame whose thickness was read right) or the
    loop was not read."""
    B, S, _ = table.levels
    contrast = abs(S - B)
    if signal is None or not (np.isfinite(signal) and np.isfinite(contrast) and contrast > 0):
        return 0.0
    t_loop = signal / contrast
    sd = LOOP_THICKNESS_SD * abs(t_loop) + LOOP_THICKNESS_SD_PX
    return 0.5 * max(0.0, abs(table.thickness_px - t_loop) - 2.0 * sd)


@dataclass(frozen=True)
class LayerLevel:
    """The reference the heights near a contact are measured from."""

    table: Table           # the line (and template) to measure heights from
    sigma_px: float        # one-sigma error of its level at the contact
    source: str            # "joint line", "local re-read" or "mismatch" (no usable level)
    offset_px: float       # the local check's mean offset from the joint line
    offset_se_px: float    # its standard error
    n: int                 # columns the check used
    misfit: float = float("nan")   # the check's median fit rms over the sheet's contrast |S - B|


def _robust_mean(y: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Mean and standard error of ``y`` after clipping at 3 MADs (fibres, specks)."""
    keep = np.isfinite(y)
    for _ in range(3):
        if keep.sum() < 5:
            break
        yk = y[keep]
        med = median(yk)
        mad = 1.4826 * median(np.abs(yk - med)) + 1e-3
        keep &= np.abs(y - med) < 3 * mad
    n = int(keep.sum())
    if n < 5:
        return float("nan"), float("inf"), keep
    # np.mean and np.std(ddof=1)'s own arithmetic (the same pairwise sums), without their
    # argument handling
    yk = y[keep]
    mean = yk.sum() / n
    d = yk - mean
    m = float(mean)
    # neighbouring columns share the blur and the table's texture: count every third
    se = float(np.sqrt((d * d).sum() / (n - 1)) / np.sqrt(max(n / 3.0, 1.0)))
    return m, se, keep


def layer_reference(gray: np.ndarray, table: Table, flat_u: np.ndarray, u_ref: float, *,
                    local_line, relevel: bool = True,
                    loop_mass: float | None = None) -> LayerLevel:
    """The level to measure heights from near a contact at ``u_ref`` (see the module).

    ``flat_u``: positions along the table where the layer surely lies flat (before the
    contact); ``local_line(gray, table, flat_u, u_ref)`` returns the (slope, offset) of a
    robust line through the layer's local heights (the re-read's tilt and level).
    ``relevel``: where the template fits no layer, try it once more with grey levels read
    on the stretch (:func:`_relevelled`). ``loop_mass``: the free loop's cross-section signal
    (:func:`loop_signal`); a template whose thickness it contradicts carries that into the
    level (:func:`thickness_level_sigma`).
    """
    if flat_u.size < 10:
        return LayerLevel(table, LOCAL_LEVEL_SIGMA_PX, "joint line (no flat stretch to check)",
                          float("nan"), float("nan"), 0)
    y, rms = layer_heights(gray, table, flat_u, step=0.1)
    ok = np.isfinite(rms) & (rms < 4 * median(rms))
    m, se, keep = _robust_mean(np.where(ok, y, np.nan))
    n = int(keep.sum())
    B, S, _ = table.levels
    misfit = float(median(rms[np.isfinite(rms)]) / abs(S - B)) if np.isfinite(S - B) and S != B else np.nan
    agrees = np.isfinite(m) and abs(m) < max(CHECK_SIGMAS * se, LEVEL_TOLERANCE_PX)
    if agrees:
        # the level is known no better than its two reads agree: the joint line's own
        # scatter, the check's standard error and their difference (on the study's frames
        # the joint line was 0.5-0.7 px off where its thickness was misread, its template
        # then self-consistent or 0.3 px off the local read)
        sigma = float(np.sqrt(JOINT_LEVEL_SIGMA_PX**2 + se**2 + m**2 + unresolved_level_sigma(table) ** 2
                              + thickness_level_sigma(table, loop_mass) ** 2))
        return LayerLevel(table, sigma, "joint line", m, se, n, misfit)
    if np.isfinite(misfit) and misfit > MISFIT_MAX:
        # a template that fits no layer here: the joint fit's grey levels, or its line, are
        # wrong. The levels are linear in the template: read on the flat stretch itself, they
        # rescue a right line (the study's true-table split: 4 frames whose line was within
        # 0.07 px and thickness 3% read a dark sheet's grey as the background's, S - B ~0).
        # Only a line the re-levelled template then confirms is used: a line fitted on the
        # bare table beside the fold stays a mismatch
        relevelled = _relevelled(gray, table, flat_u) if relevel else None
        if relevelled is not None:
            again = layer_reference(gray, relevelled, flat_u, u_ref, local_line=local_line, relevel=False,
                                    loop_mass=loop_mass)
            if again.source == "joint line" and again.misfit < MISFIT_MAX:
                return replace(again, source="joint line, levels re-read")
        return LayerLevel(table, float("inf"), "mismatch", m, se, n, misfit)
    # the joint line does not describe the layer here: re-read it on its own
    local = with_thickness(table, layer_thickness(gray, table, flat_u[::3]))
    base = local_line(gray, local, flat_u, u_ref)
    if np.any(base != 0):
        local = table_along_layer(local, base, u_ref)
    sigma = float(np.hypot(np.hypot(LOCAL_LEVEL_SIGMA_PX, se), thickness_level_sigma(local, loop_mass)))
    return LayerLevel(local, sigma, "local re-read", m, se, n, misfit)


#: a re-read sheet level counts only with this much contrast against the background, in
#: the table's polarity (of |T - B|, the table's own contrast: a grey the fit cannot tell
#: from the background's describes no sheet)
RELEVEL_MIN_CONTRAST = 0.1


def _relevelled(gray: np.ndarray, table: Table, flat_u: np.ndarray) -> Table | None:
    """The table with the sheet's grey level read on the flat layer at ``flat_u``, on its
    own line, thickness and blur; None where it describes no sheet of the table's polarity.

    Only the sheet's level: the background's and the table's are medians over large areas
    (right on all four study frames this rescues), the sheet's over a thin band, which a
    fit can mistake for the background. An illumination gain g is left free (the field
    varies across the frame): the template g (B (1 - edge - band) + T edge) + g S band is
    linear in (g, g S). Fitted to the profiles' median over the columns (fibres and specks
    cross a few). (All three levels free let a template of a wrong thickness fit a 40 px
    band whose table fit had read 25.7 px: python -m foldvision.bench.bands, b 58% off.)"""
    t, s = table.thickness_px, max(table.blur_px, 0.3)
    B, _, T = table.levels
    r, Y = _layer_profiles(gray, table, flat_u, t + 4 * s + 6)
    prof = np.median(Y, axis=0)
    edge = ndtr((-r - 0.5 * t) / s)
    band = _band(r, 0.0, t, s)
    X = np.stack([B * (1.0 - edge - band) + T * edge, band], 1)
    (g, gS), *_ = np.linalg.lstsq(X, prof, rcond=None)
    if not (np.isfinite(g) and g > 0):
        return None
    S = gS / g
    if not (np.isfinite(S) and table.polarity * (S - B) > RELEVEL_MIN_CONTRAST * abs(T - B)):
        return None
    return replace(table, levels=(float(B), float(S), float(T)))


def table_along_layer(table: Table, base: np.ndarray, u_ref: float) -> Table:
    """The table line moved onto the layer's own line near ``u_ref`` (``base`` = slope and
    offset of the layer's height above the old line, against u - u_ref)."""
    pts = table.point(np.array([u_ref, u_ref + 100.0]),
                    np.array([base[1], base[1] + 100.0 * base[0]]))
    slope = (pts[1, 1] - pts[0, 1]) / (pts[1, 0] - pts[0, 0])
    return replace(table, slope=float(slope), row0=float(pts[0, 1] - slope * pts[0, 0]))
