"""Centreline + substrate -> the fold: contacts, H, b, delta, area, end angle, curvature.

``measure_fold_frame`` is the per-frame kernel of ``fold`` scenes: a grey float image in,
a :class:`~foldvision.kernels.FoldFrameResult` in pixels out, never an exception for a bad
frame. Stages it skips when no requested output needs them: contacts (for H alone), the
centreline's curvature.

Each contact is located from the sheet near it (:mod:`foldvision.contacts`): the cubic
onset at lift-off, the end of the upper band at the tip. The global fold solution is never
fitted here, so the measured b and delta can be held against the theory without
circularity (``DESIGN.md``).

Status (work in progress). ``foldvision bench vision`` measures it against exact truth on
42 frames: rendered cases from 0.5 to 40 px and the four sample sweeps. The figures are in
the README:

* H within 0.3% of l_eg on 1.2-2.4 px sheets and the 40 px band, and worse on the thinnest;
* b and delta: median 2.4% and 2.7% of l_eg, 90th percentile 9.6% and 7.4% (target 1%);
* about 0.12-0.23 s per frame;
* the reported uncertainties are statistical only and smaller than these errors.

The lift-off is the weak point. Even on exact data the quintic onset model is biased (2.1 px
late with a 0.15 H window). The heights next to the contact read a few hundredths of a pixel
off, and the flat cubic onset magnifies that. Next steps: a local heavy-elastica onset from
the contact, and a per-scene table passed to every frame.
"""
from __future__ import annotations

import logging

import numpy as np

from .centerline import smooth_centreline, trace_loop
from .contacts import column_heights, fit_onset, locate_tip
from .kernels import NAN, FoldFrameResult, Table
from .segment import find_table

log = logging.getLogger(__name__)

#: the onset fit uses heights below this fraction of H, where theta stays under ~25 deg and
#: the quintic in the along-table coordinate still describes the heavy elastica
ONSET_WINDOW = 0.15

CONTACT_OUTPUTS = frozenset({"contacts", "b", "delta", "area", "end_angle", "last_stable",
                             "centerline", "curvature", "l_eg"})


def _to_image(table: Table, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    c = 1.0 / np.hypot(1.0, table.slope)
    tang = np.array([1.0, table.slope]) * c
    nrm = np.array([table.slope, -1.0]) * c
    return np.stack([u * tang[0] + v * nrm[0], table.row0 + u * tang[1] + v * nrm[1]], -1)


def measure_fold_frame(gray: np.ndarray, *, want=frozenset({"H", "b", "delta"}),
                       l_eg_px: float | None = None, table: Table | None = None,
                       roi_factor: int = 4, refine_iterations: int = 3, ridge: bool = True,
                       smoother: str = "whittaker") -> FoldFrameResult:
    """Measure one side-view fold frame (see the module docstring).

    Centreline options (measured against each other by ``foldvision bench vision``):
    ``roi_factor``, ``refine_iterations``, ``ridge`` go to
    :func:`~foldvision.centerline.trace_loop`, ``smoother`` to
    :func:`~foldvision.centerline.smooth_centreline`.
    """
    opts = {"roi_factor": roi_factor, "refine_iterations": refine_iterations, "ridge": ridge}
    try:
        return _measure(gray, frozenset(want), l_eg_px, table, opts, smoother)
    except Exception as exc:  # a kernel never raises on a frame; the pipeline keeps going
        log.exception("fold kernel failed")
        return FoldFrameResult(status="kernel_error", message=f"{type(exc).__name__}: {exc}")


def _measure(gray, want, l_eg_px, table, trace_opts, smoother) -> FoldFrameResult:
    if table is None:
        table, msg = find_table(gray)
        if table is None:
            return FoldFrameResult(status=msg.split(":")[0], message=msg)
    trace, msg = trace_loop(gray, table, **trace_opts)
    if trace is None:
        return FoldFrameResult(status=msg.split(":")[0], message=msg, table=table)
    u, v = table.along(trace.xy), table.height(trace.xy)
    H_trace = float(v.max())
    if not (want & CONTACT_OUTPUTS):
        i = int(np.argmax(v))
        top = v[max(0, i - 8): i + 9]
        return FoldFrameResult(status="ok", message="H only (no contacts requested)",
                               table=table, H_px=H_trace,
                               H_err=float(np.std(top) / np.sqrt(max(len(top), 1)) + 0.02))
    # which end lifts off: a soft fold bulges past its lift-off point, on the side away
    # from the tip, by 0.76-0.78 l_eg for every gap from delta_- to delta_+ (theory), while
    # the tip is the loop's extreme on its own side; so the lift-off foot is the one far
    # from the trace's nearest extreme along the table
    ext = (float(u.min()), float(u.max()))
    reach = [min(abs(u[0] - e) for e in ext), min(abs(u[-1] - e) for e in ext)]
    if reach[1] > reach[0]:          # the path ends at the lift-off: turn it round
        u, v = u[::-1], v[::-1]
    # the loop rises from the lift-off towards +u or -u
    # at lift-off the sheet heads away from its own end (theory: lift-off at 0, tip at -delta)
    direction = 1 if u[0] > u[-1] else -1
    up = 0.35 * H_trace
    t = table.thickness_px
    # --- lift-off: heights in columns around the foot, cubic onset ----------------------
    foot = u[0]
    # the stretch of the path from the lift-off foot until it rises past 0.35 H
    run_l = int(np.argmax(v >= up)) if np.any(v >= up) else len(v)
    reach_in = float(u[max(run_l - 1, 0)])
    # the trimmed trace can start well up the onset: reach far enough back for the flat layer
    u_cols = np.arange(foot - direction * 0.5 * H_trace, reach_in + direction * 1.0, direction * 1.0)
    ch = column_heights(gray, table, u_cols, v_max=up + 6, with_lower_layer=False)
    ok = ch.rms < 4 * np.median(ch.rms)
    # heights just past the contact (under ~0.6 px) are where the band and the table edge
    # are hardest to tell apart; the onset is fixed by the flat part and the rise above
    # every column here holds the band (the flat layer, or the rising sheet); near the
    # contact its amplitude is ill-determined (band and table edge nearly coincide), so it
    # must not gate the height
    vals = ch.v          # not clipped: the onset fit has its own offset for a biased baseline
    ok &= vals < ONSET_WINDOW * H_trace
    on = fit_onset(ch.u[ok], vals[ok], direction)
    # --- tip: the upper band over the lower layer ----------------------------------------
    tip_dir = -direction
    foot_t = u[-1]
    run_t = int(np.argmax(v[::-1] >= up)) if np.any(v >= up) else len(v)
    from_u = float(u[len(v) - max(run_t, 1)])
    t_cols = np.arange(from_u, foot_t + tip_dir * (1.5 * H_trace + 6 * t + 10), tip_dir * 1.0)
    ct = column_heights(gray, table, t_cols, v_max=up + 6, with_lower_layer=True)
    u_tip, tip_err = locate_tip(ct.u, ct.amplitude, tip_dir)
    if not np.isfinite(u_tip):
        return FoldFrameResult(status="no_tip", message="the sheet's end was not found on the lower layer",
                               table=table, H_px=H_trace)
    present = tip_dir * (ct.u - u_tip) < 0
    vt = ct.v[present]
    ut = ct.u[present]
    # a flat end (dead length): a stretch resting at ~t before the tip
    resting = np.abs(vt - t) < max(0.6, 0.3 * t)
    dead = 0.0
    touch_u, touch_err = u_tip, tip_err
    if resting.sum() > 6:
        near_tip = np.abs(ut - u_tip) < 0.2 * H_trace
        if resting[near_tip].mean() > 0.8:
            fl = fit_onset(ut, vt, -tip_dir, base=t)
            if tip_dir * (u_tip - fl.u0) > 3 * max(fl.u0_err, 0.5):
                touch_u, touch_err, dead = fl.u0, fl.u0_err, abs(u_tip - fl.u0)
    # --- the centreline from contact to contact ----------------------------------------
    lift_u = np.linspace(on.u0, u[0], max(3, int(abs(u[0] - on.u0))))
    lift_v = on.height(lift_u)
    seg_t = tip_dir * (ut - u[-1]) > 0
    tip_u = np.concatenate([ut[seg_t], [touch_u]])
    tip_v = np.concatenate([vt[seg_t], [t]])
    uu = np.concatenate([lift_u[:-1], u, tip_u])
    vv = np.concatenate([lift_v[:-1], v, tip_v])
    pts = _to_image(table, uu, vv)
    # the smoother's own bandwidth (6 px), not one growing with the thickness: (2 t)^4 cut
    # the loop's corners on thick bands (40 px band: b 56% of l_eg short; 9 px: centreline
    # RMS 0.18 -> 0.09 px; foldvision bench vision)
    xy, s, theta, kappa = smooth_centreline(pts, smoother=smoother)
    uv_u, uv_v = table.along(xy), table.height(xy)
    b = float(s[-1])
    delta = abs(u_tip - on.u0)
    area = abs(float(np.trapezoid(np.clip(uv_v, 0, None), uv_u)))
    # H from the traced loop's own top (a parabola through the highest refined points),
    # which never depends on the contact models
    j = int(np.argmax(v))
    near = np.abs(np.arange(len(v)) - j) <= 6
    if near.sum() >= 5:
        cq = np.polyfit(u[near] - u[j], v[near], 2)
        H = float(cq[2] - cq[1] ** 2 / (4 * cq[0])) if cq[0] < 0 else float(v[j])
    else:
        H = float(v[j])
    top = v[near]
    end = max(3, min(15, len(ut) // 3))
    if len(ut) >= 4:
        k = np.polyfit(ut[-end:], vt[-end:], 1)[0] if seg_t.sum() >= 4 else np.nan
    else:
        k = np.nan
    end_angle = float(np.degrees(np.pi + np.arctan(abs(k)))) if np.isfinite(k) else NAN
    cos_t = 1.0 / np.hypot(1.0, table.slope)
    return FoldFrameResult(
        status="ok", message="ok", table=table, centerline=xy, s_px=s, theta=theta,
        kappa_per_px=kappa, H_px=H, H_err=float(np.std(top) / np.sqrt(max(len(top), 1)) + 0.02),
        b_px=b, b_err=float(np.hypot(on.u0_err, touch_err) + 0.1),
        delta_px=delta, delta_err=float(np.hypot(on.u0_err, tip_err)),
        area_px2=area, area_err=float(H * np.hypot(on.u0_err, tip_err)),
        end_angle_deg=end_angle, dead_length_px=dead,
        liftoff_xy=tuple(_to_image(table, np.array(on.u0), np.array(0.0))),
        liftoff_err=on.u0_err,
        touchdown_xy=tuple(_to_image(table, np.array(touch_u), np.array(t))), touchdown_err=touch_err,
        tip_xy=tuple(_to_image(table, np.array(u_tip), np.array(t))),
        contact_method="cubic-onset lift-off; end of the upper band at the tip",
        extras={"onset_coef": on.coef.tolist(), "cos_tilt": cos_t, "direction": direction},
    )
