"""The public kernel: :func:`measure_cantilever_frame`, the stages in order.

Work image (a right clamp mirrored to the left, so both sides run the identical computation;
results are mirrored back exactly) -> :func:`~.segment.detect` -> :func:`~.centerline
.trace_centerline` -> :func:`~.free_end.find_free_end` -> :func:`~.clamp.find_clamp` -> the
centreline clamp -> tip and its arc length (the spline's, densely sampled, plus the two short
straight pieces to the clamp and to the tip) -> Peirce and the elastica (:mod:`.fit`).
"""
from __future__ import annotations

import math
import time

import numpy as np

from .centerline import trace_centerline
from .clamp import find_clamp
from .fit import SIGMA_SYS_PX, ElasticaFit, peirce, rigidity, thin_points
from .fit import fit_elastica as elastica_fit
from .free_end import find_free_end
from .result import CantileverFrameResult, FrameFailure, fail
from .sampling import arc, to_gray
from .segment import detect


def measure_cantilever_frame(gray, *, mm_per_px: float, clamp_side: str = "left",
                             clamp_angle_deg: float = 0.0, clamp_xy_px=None,
                             areal_weight: float | None = None,
                             fit_elastica: bool = True) -> CantileverFrameResult:
    """Measure one side view of a cantilevered strip (see :mod:`foldvision.cantilever` for
    the method).

    Parameters
    ----------
    gray : array
        The frame: grey (H, W) float32 in [0, 1] (``io.to_gray_float``), or anything that
        function takes (uint8/uint16, grey or RGB).
    mm_per_px : float
        Calibration, in the plane of the strip's near edge.
    clamp_side : "left" or "right"
        The image side the strip is clamped at; it overhangs toward the other side.
    clamp_angle_deg : float
        The clamp's angle to the horizontal, positive when the strip leaves it pointing up.
    clamp_xy_px : (x, y) or None
        Where the strip leaves the clamp, in image px; default: where the strip meets the
        image edge on ``clamp_side``.
    areal_weight : float or None
        Areal weight of the sheet, N/m^2 (rho g h): gives the rigidities per width.
    fit_elastica : bool
        Fit the heavy elastica (l_eg, its rigidity); False leaves them NaN with
        ``fit_status`` -1 (the centreline, L, the tip and Peirce do not depend on it).

    Returns
    -------
    CantileverFrameResult
    """
    # argument errors are the caller's: they raise
    mm = float(mm_per_px)
    if not (math.isfinite(mm) and mm > 0):
        raise ValueError(f"mm_per_px must be a positive number, got {mm_per_px!r}")
    if clamp_side not in ("left", "right"):
        raise ValueError(f"clamp_side must be 'left' or 'right', got {clamp_side!r}")
    alpha_deg = float(clamp_angle_deg)
    if not (math.isfinite(alpha_deg) and -90.0 < alpha_deg <= 90.0):
        raise ValueError(f"clamp_angle_deg must lie in (-90, 90], got {clamp_angle_deg!r}")
    W_a = None
    if areal_weight is not None:
        W_a = float(areal_weight)
        if not (math.isfinite(W_a) and W_a > 0):
            raise ValueError(f"areal_weight must be a positive number (N/m^2), got "
                             f"{areal_weight!r}")
    clamp_given = None
    if clamp_xy_px is not None:
        try:
            clamp_given = (float(clamp_xy_px[0]), float(clamp_xy_px[1]))
        except (TypeError, ValueError, IndexError):
            raise ValueError(f"clamp_xy_px must be an (x, y) pair, got {clamp_xy_px!r}") from None
        if not all(map(math.isfinite, clamp_given)):
            raise ValueError(f"clamp_xy_px must be finite, got {clamp_xy_px!r}")
    base = dict(clamp_side=clamp_side, mm_per_px=mm)
    try:
        return _measure(gray, mm, clamp_side, alpha_deg, clamp_given, W_a, bool(fit_elastica),
                        base)
    except FrameFailure as exc:
        return fail(exc.status, exc.message, **exc.fields, **base)
    except Exception as exc:   # a kernel never raises on a bad frame
        return fail("error", f"measurement failed: {type(exc).__name__}: {exc}", **base)


def _measure(gray, mm, side, alpha_deg, clamp_given, W_a, do_fit, base):
    timing = {}
    t_start = time.perf_counter()
    try:
        img = to_gray(gray)
    except ValueError as exc:
        return fail("bad_input", f"not an image this kernel can read: {exc}", **base)
    H, W = img.shape
    if min(H, W) < 16:
        return fail("bad_input", f"image is {H} x {W} px; need at least 16 x 16", **base)
    right = side == "right"
    if right:
        img = np.ascontiguousarray(img[:, ::-1])
        if clamp_given is not None:
            clamp_given = (W - 1.0 - clamp_given[0], clamp_given[1])

    def unflip(xy):
        xy = np.array(xy, float)
        if right:
            xy[..., 0] = W - 1.0 - xy[..., 0]
        return xy

    shown = None if clamp_given is None else tuple(unflip(clamp_given))
    det = detect(img, clamp_given, shown, timing, t_start)
    polarity = det.polarity
    t2 = time.perf_counter()
    line = trace_centerline(img, det)
    t3 = time.perf_counter()
    timing["centreline_ms"] = 1e3 * (t3 - t2)
    end = find_free_end(img, det, line)
    cp = find_clamp(line, end, alpha_deg, clamp_given, polarity)
    tip, t_err, t_end, s_e = end.tip, end.t_err, end.t_end, end.s_e
    clamp, clamp_err, s_b, b_xy = cp.xy, cp.err, cp.s_b, cp.b_xy
    sp2, good, i_first, i_last = line.sp, line.good, line.i_first, line.i_last

    # --- centreline, arc length
    s_in = sp2.s[i_first:i_last + 1]
    s_in = s_in[s_in >= s_b]
    # arc length along the densely sampled spline, plus the straight pieces from the clamp
    # to its start and from its end to the tip
    dense_s = np.linspace(s_b, s_e, max(8 * len(s_in), 16))
    arc_d = arc(sp2(dense_s))
    head = float(math.hypot(*(b_xy - clamp)))
    cl = np.vstack([clamp[None, :], sp2(s_in), tip[None, :]])
    s_px = np.concatenate([[0.0], head + np.interp(s_in, dense_s, arc_d),
                           [head + arc_d[-1] + t_end]])
    L = float(s_px[-1])
    # tangent angle and curvature from the spline (at the clamp and the tip: its ends), in
    # the clamp frame: y up is minus the row, and a right clamp is already mirrored
    s_all = np.concatenate([[s_b], s_in, [s_e]])
    d1, d2 = sp2(s_all, 1), sp2(s_all, 2)
    theta = np.unwrap(np.arctan2(-d1[:, 1], d1[:, 0]))
    kappa = -(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3
    t4 = time.perf_counter()
    timing["ends_ms"] = 1e3 * (t4 - t3)

    # --- clamp frame (x along the overhang, y up): mirrored images are already flipped
    def to_frame(xy):
        xy = np.asarray(xy, float)
        return np.column_stack([xy[..., 0] - clamp[0], clamp[1] - xy[..., 1]])

    tip_f = to_frame(tip[None, :])[0]
    chord = math.atan2(-tip_f[1], tip_f[0])
    c_px, G, msgs = peirce(L, chord, W_a, mm)
    if alpha_deg != 0.0:
        msgs.append("Peirce's formula assumes a horizontal clamp")

    # --- elastica fit, L as measured, clamp angle as given
    fit_pts = to_frame(line.pts[i_first:i_last + 1])
    fit_ok = good[i_first:i_last + 1] & (sp2.s[i_first:i_last + 1] >= s_b)
    fit_pts = thin_points(fit_pts[fit_ok])
    if do_fit:
        ef = elastica_fit(fit_pts, L, alpha_deg, t_err, clamp_err)
    else:
        ef = ElasticaFit(message="not run: not asked for (fit_elastica=False)")
    l_eg, l_se, rms, unc = ef.l_eg, ef.l_eg_err, ef.rms, ef.uncertainty
    t5 = time.perf_counter()
    timing["fit_ms"] = 1e3 * (t5 - t4)
    timing["total_ms"] = 1e3 * (t5 - t_start)

    rig, rig_se = rigidity(W_a, l_eg, l_se, mm)
    sig2 = line.sigma
    w_out = float(np.median(line.fwhm[good]))
    if math.isfinite(rms) and rms > 5.0 * max(sig2, SIGMA_SYS_PX):
        msgs.append(f"the elastica leaves an RMS residual of {rms:.3g} px, {rms / sig2:.0f} "
                    f"times the centreline's own scatter: the strip is not a linear-elastic "
                    f"heavy elastica (l_eg is the best such fit, its error bar includes the "
                    f"correlated misfit)")
    msg = "ok" + ("; " + "; ".join(msgs) if msgs else "")
    return CantileverFrameResult(
        status="ok", message=msg, clamp_side=side, polarity=int(polarity),
        centerline=unflip(cl), s_px=s_px, theta=theta, kappa_per_px=kappa,
        clamp_xy=tuple(map(float, unflip(clamp))), tip_xy=tuple(map(float, unflip(tip))),
        tip_err_px=t_err, clamp_err_px=clamp_err, thickness_px=w_out, scatter_px=sig2,
        length_px=L, chord_angle_deg=math.degrees(chord), peirce_bending_length_px=c_px,
        l_eg_px=l_eg, l_eg_stderr_px=l_se, fit_rms_residual_px=rms, fit_status=int(ef.status),
        fit_message=ef.message, mm_per_px=mm, centerline_mm=to_frame(cl) * mm,
        tip_mm=tuple(map(float, tip_f * mm)),
        length_mm=L * mm, peirce_bending_length_mm=c_px * mm, peirce_rigidity_N_m=G,
        l_eg_mm=l_eg * mm, l_eg_stderr_mm=l_se * mm, fit_rms_residual_mm=rms * mm,
        rigidity_N_m=rig, rigidity_stderr_N_m=rig_se,
        extras=dict(timing_ms=timing, noise=det.sigma, thresholds=det.thresholds,
                    working_scale=det.k, n_fit_points=len(fit_pts),
                    n_outliers=int((~sp2.ok & line.ok).sum()), fit_uncertainty=unc))
