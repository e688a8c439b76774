"""Centreline + substrate -> the fold: contacts, H, b, delta, area, end angle, curvature.

``measure_fold_frame`` is the per-frame kernel of ``fold`` scenes: a grey float image in,
a :class:`~foldvision.kernels.FoldFrameResult` in pixels out, never an exception for a bad
frame. Stages it skips when no requested output needs them: contacts (for H alone), the
centreline's curvature.

Each contact is located from the sheet near it, with only the mechanics that holds there
(``DESIGN.md``, "Beware circularity"; the global fold solution is never fitted here):

* lift-off (:mod:`foldvision.liftoff`, :mod:`foldvision.onset`): the local heavy elastica
  from a free contact (zero curvature, gravity, an axial force), fitted to the refined trace and to column heights
  where the gap under the sheet is resolved, on the substrate's joint line checked on the
  flat layer next to the contact (:mod:`foldvision.layer_level`: re-read there only where
  the line does not fit it; a frame whose table template fits no layer there ends
  ``table_mismatch``); bands from BAND_MIN_PX: their upper edge (:mod:`foldvision.band_onset`);
* tip (:mod:`foldvision.tip_step`): the middle of the step of the upper band's amplitude
  along the table, refitted on the end's own fall, on the layer's line under the loop
  (checked the same way); bands: :mod:`foldvision.band_tip`;
* touch-down of an end resting flat past delta_+ (:mod:`foldvision.resting_end`):
  the same local family seen from the touch-down (there gravity's share kappa is ~1.1,
  past the lift-off's table), on the resting stretch's own level.

Each carries an uncertainty: the fit's covariance plus measured systematic terms (the
layer's level per frame, a template thickness the free loop contradicts included, through
the onset's gain d u0 / d level or, above REFIT_LEVEL_SIGMA_PX, refits at the level -+ its
sigma; the tip step's offsets;
a measured 0.6 px for a resting end's touch-down, half the dead length where only the
quintic located it).

Its figures against exact synthetic truth (error beside time, the random study, the sweeps,
flat resting ends, bands) are in the README, each with the ``foldvision bench`` command that
made it; the limits the code knows of are named where they arise (tip_check, fold_checks).
"""
from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from . import fold_checks
from .band_onset import BandOnset, band_liftoff
from .band_tip import band_tip
from .centerline import smooth_centreline, trace_loop
from .contacts import ColumnHeights, column_heights
from .tip_step import descent_amplitude, fit_tip_step, locate_tip, returns_at, rooted_span, sag_bias
from .kernels import NAN, FoldFrameResult, Table
from .liftoff import COLUMN_SIGMA_PX, ELASTICA_THETA, TRACE_SIGMA_PX, layer_line, liftoff_elastica, liftoff_quintic
from .fastmedian import median
from .layer_level import JOINT_LEVEL_SIGMA_PX, MISFIT_MAX, layer_reference, loop_signal
from .loop_top import loop_top
from .resting_end import free_statics, resting_end
from .segment import find_table
from .tip_check import check_tip

log = logging.getLogger(__name__)

CONTACT_OUTPUTS = frozenset({"contacts", "b", "delta", "area", "end_angle", "last_stable",
                             "centerline", "curvature", "l_eg"})


LIFTOFF_METHODS = ("elastica", "quintic")
#: what the contact_method column says for each lift-off method
CONTACT_METHODS = {
    "elastica": "lift-off: local heavy elastica from a free contact, on the layer's own line; "
                "tip: middle of the upper band's amplitude step",
    "quintic": "lift-off: flat-base quintic onset; tip: middle of the upper band's amplitude step",
}


#: one-sigma systematic of the tip from the amplitude step (its offsets from the truth
#: over the sample sweeps, where its statistical error is ~0.2 px)
TIP_SYSTEMATIC_PX = 0.5
TIP_ONE_SIDED = True

SMOOTH_PX = 4.0
#: from this thickness on both contacts are read from the band's upper edge first
#: (:mod:`foldvision.band_onset`, :mod:`foldvision.band_tip`), the centreline models
#: second. On 9-40 px rendered bands the edge puts the lift-off within ~0.8 px where the
#: centreline onset is off by up to 3-6 px at 30 px, and the column model's two bands hook
#: the centreline up to the end's corner (b 1-10% of l_eg long); tests/test_band_contacts.py
BAND_MIN_PX = 8.0


def _band_method(method: str, band_lift: bool, band_tip_used: bool) -> str:
    """The contact_method text, saying which contact came from the band's edges."""
    lift, tip = method.split("; tip: ")
    if band_lift:
        lift = "lift-off: the band's upper edge, the local heavy elastica's offset curve"
    if band_tip_used:
        tip = "the band's upper edge and end face"
    return f"{lift}; tip: {tip}"




def _smooth_descent(ut, vt, u, v, tip_dir, t) -> np.ndarray:
    """Which tip-side column heights continue the trace's descent to the end.

    A column can lock onto a fibre or a speck above the sheet, and one such height adds
    tens of pixels to the arc length. The end descends monotonically onto the layer, so a
    column is kept when it lies within a tolerance of a robust quadratic through the
    trace's last points and the columns, and below every kept column before it."""
    n = min(len(u), 25)
    x = np.concatenate([u[-n:], ut]) - u[-1]
    y = np.concatenate([v[-n:], vt])
    keep = np.ones(x.size, bool)
    tol = max(1.5, 0.5 * t)
    for _ in range(3):
        if keep.sum() < 5:
            break
        c = np.polyfit(x[keep], y[keep], 2)
        res = np.abs(y - np.polyval(c, x))
        keep = res < max(tol, 3 * 1.4826 * median(res[keep]))
    ok = keep[n:]
    # walking towards the end, a column goes when it lies above the lowest kept before it
    # by more than tol. A column that goes never lowered that minimum (it lay above it), so
    # the minimum over the kept columns is the running minimum over all candidates
    order = np.argsort(tip_dir * ut)
    cand = np.where(ok[order], vt[order], np.inf)
    lowest = np.concatenate([[np.inf], np.minimum.accumulate(cand)[:-1]])
    ok[order] &= ~(vt[order] > lowest + tol)
    return ok


def _says_of_sheet(ct, tip_dir) -> np.ndarray:
    """Which tip-side columns read the sheet or the bare layer (see the tip section)."""
    head = ct.amplitude[np.argsort(tip_dir * ct.u)][:10]
    plateau = median(head) if head.size else np.nan
    if not plateau > 0:
        return np.ones(len(ct.u), bool)
    return ~((ct.amplitude < -0.5 * plateau) & (ct.rms > 2.0 * median(ct.rms)))


def _subset_at(ct, keep):
    """ColumnHeights.amplitude_at for the columns ``keep`` of ``ct``."""
    def at(v):
        full = ct.v.copy()
        full[keep] = v
        return ct.amplitude_at(full)[keep]
    return at


#: the tip's columns where none are read (a band's end read from its edges, above)
_NO_COLUMNS = ColumnHeights(u=np.empty(0), v=np.empty(0), amplitude=np.empty(0), rms=np.empty(0))


def _onset_extras(on) -> dict:
    if hasattr(on, "lam"):
        return {"lambda_px": on.lam, "kappa": on.kappa, "nu": on.nu, "rms_px": on.rms, "n": on.n}
    return {"coef": on.coef.tolist()}


def measure_fold_frame(gray: np.ndarray, *, want=frozenset({"H", "b", "delta"}),
                       l_eg_px: float | None = None, table: Table | None = None,
                       liftoff: str = "elastica", roi_factor: int = 4,
                       refine_iterations: int = 3, ridge: bool = True, coarse_order: bool = False,
                       smoother: str = "whittaker", onset_solver: str = "lm") -> FoldFrameResult:
    """Measure one side-view fold frame (see the module docstring).

    ``liftoff``: "elastica" fits the local heavy elastica from a free contact
    (:mod:`foldvision.onset`); "quintic" the older flat-base quintic onset in the
    along-table coordinate (kept for comparison: biased by pixels on exact shapes).
    Centreline options (measured against each other by ``foldvision bench vision``):
    ``roi_factor``, ``refine_iterations``, ``ridge``, ``coarse_order`` go to
    :func:`~foldvision.centerline.trace_loop`, ``smoother`` to
    :func:`~foldvision.centerline.smooth_centreline`. ``onset_solver`` goes to
    :func:`~foldvision.onset.fit_elastica_onset` ("lm" or scipy's "trf").
    """
    if liftoff not in LIFTOFF_METHODS:
        raise ValueError(f"liftoff must be one of {LIFTOFF_METHODS}, got {liftoff!r}")
    opts = {"roi_factor": roi_factor, "refine_iterations": refine_iterations, "ridge": ridge,
            "coarse_order": coarse_order}
    try:
        return _measure(gray, frozenset(want), l_eg_px, table, liftoff, opts, smoother, onset_solver)
    except Exception as exc:  # a kernel never raises on a frame; the pipeline keeps going
        log.exception("fold kernel failed")
        return FoldFrameResult(status="kernel_error", message=f"{type(exc).__name__}: {exc}")


def _measure(gray, want, l_eg_px, table, liftoff, trace_opts, smoother, onset_solver) -> FoldFrameResult:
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
        H, H_err = loop_top(u, v)
        return FoldFrameResult(status="ok", message="H only (no contacts requested)",
                               table=table, H_px=H, H_err=H_err)
    # which end lifts off: a soft fold bulges past its lift-off point, on the side away
    # from the tip, by 0.76-0.78 l_eg for every gap from delta_- to delta_+ (theory), while
    # the tip is the loop's extreme on its own side; so the lift-off foot is the one far
    # from the trace's nearest extreme along the table
    ext = (float(u.min()), float(u.max()))
    reach = [min(abs(u[0] - e) for e in ext), min(abs(u[-1] - e) for e in ext)]
    xy_path = trace.xy
    if reach[1] > reach[0]:          # the path ends at the lift-off: turn it round
        u, v, xy_path = u[::-1], v[::-1], xy_path[::-1]
    # the loop rises from the lift-off towards +u or -u
    # at lift-off the sheet heads away from its own end (theory: lift-off at 0, tip at -delta)
    direction = 1 if u[0] > u[-1] else -1
    t = table.thickness_px
    # the free loop's cross-section signal: the thickness a template must agree with
    # (layer_level.thickness_level_sigma)
    loop_mass = loop_signal(trace.residual, trace.origin, trace.xy, table)
    # --- lift-off -------------------------------------------------------------------------
    if liftoff == "elastica":
        on, level = None, None
        if table.thickness_px >= BAND_MIN_PX:
            # a thick band hides its onset under its own thickness, but not its upper edge
            on, lift_table = band_liftoff(gray, table, xy_path, direction, H_trace, l_eg_px=l_eg_px)
        if on is None or not on.success:
            on, lift_table, level = liftoff_elastica(gray, table, trace, xy_path, u, v, direction, H_trace,
                                                      l_eg_px, onset_solver, loop_mass)
            if level.source == "mismatch":
                # (H too is measured from that line: not reported either)
                return FoldFrameResult(status="table_mismatch", table=table,
                                       message=f"the substrate's template does not fit the flat layer next "
                                               f"to the lift-off (residual {level.misfit:.2f} of the sheet's "
                                               f"contrast, above {MISFIT_MAX}): the table line was fitted "
                                               f"elsewhere (the bare table beside the fold?); no contacts")
        if not on.success:
            # say how much of the rise was visible: a band a sizeable fraction of H thick
            # hides the onset (heights below its thickness merge with the layer's band)
            return FoldFrameResult(status="no_liftoff", table=table, H_px=H_trace,
                                   message=f"lift-off: {on.message} (the trace starts {float(v[0]):.1f} px "
                                           f"above the layer, {float(v[0]) / H_trace:.0%} of H, for a "
                                           f"{table.thickness_px:.1f} px thick sheet)")
    else:
        on, lift_table, level = liftoff_quintic(gray, table, u, v, direction, H_trace), table, None
    # --- tip: the upper band over the lower layer ----------------------------------------
    # with the layer's thickness as read by the lift-off (the substrate's can be far off
    # under a few pixels, and a two-band model with the wrong one puts an "upper band"
    # on every column of bare layer)
    table = replace(table, thickness_px=lift_table.thickness_px, levels=lift_table.levels)
    t = table.thickness_px
    tip_dir = -direction
    # and on the layer's own line under the loop and past the end: a tilt read a few
    # hundredths off puts the line pixels off at the tip, and the two-band model then
    # finds an "upper band" on bare layer
    lift_u = float(table.along(lift_table.point(np.array(on.u0), np.array(0.0))))
    span = np.arange(lift_u + tip_dir * 15.0, u[-1] + tip_dir * (1.5 * H_trace + 6 * t + 10), tip_dir * 3.0)
    w_img = gray.shape[1]
    xs = table.point(span, np.zeros_like(span))[:, 0]
    span = span[(xs > 2) & (xs < w_img - 3)]
    tip_level = layer_reference(gray, table, span, lift_u, local_line=layer_line, loop_mass=loop_mass)
    if tip_level.table is not table:
        table = tip_level.table
        u, v = table.along(xy_path), table.height(xy_path)
    # columns from the trace's last point (the trace covers the descent above its cut) to
    # well past it (a flat end can reach far), heights up to the cut
    foot_t = u[-1]
    v_top = max(float(v[-1]), trace.cut_height) + 6.0
    t_cols = np.arange(foot_t - tip_dir * 2.0, foot_t + tip_dir * (1.5 * H_trace + 6 * t + 10), tip_dir * 1.0)
    # a thick band's end merges with the layer: read it from its upper edge and end face
    # the free part's statics (lift-off's lambda, b's estimate): gravity's share at the touch-down
    statics = free_statics(on, u, v)
    bt = band_tip(gray, table, xy_path, tip_dir, l_eg_px=l_eg_px, statics=statics) if t >= BAND_MIN_PX else None
    # (a band's end read from its edges replaces everything the columns say of the end
    # below: their checks for what is not the sheet are not needed there)
    band_end = bt is not None and bt.success
    # and then no column is read: every number below that comes from them (tip, touch-down,
    # dead length, the centreline's tip-side points, the end's angle) is replaced by bt's,
    # and their read was ~2 ms of a 30-40 px band's frame (500 columns, 200 heights)
    ct = _NO_COLUMNS if band_end else column_heights(gray, table, t_cols, v_max=v_top, with_lower_layer=True)
    # columns that say nothing of the sheet: a band of the opposite polarity, strong (half
    # the plateau) and ill-fitted (twice the columns' typical residual), is another object
    # across the column (a fibre crossing it, brighter than the background it shifts), not
    # the sheet's absence; the end's step is read on the others (study case 115: a fibre
    # across the last 5 px before a 0.54 px end put the tip there)
    known = np.ones(len(ct.u), bool) if band_end else _says_of_sheet(ct, tip_dir)
    if not known.all():
        ct = replace(ct, u=ct.u[known], v=ct.v[known], amplitude=ct.amplitude[known], rms=ct.rms[known],
                     _lower=None, _at=_subset_at(ct, known))
    u_tip, tip_err = locate_tip(ct.u, ct.amplitude, tip_dir)
    # the sheet's amplitude no higher than it had come down to near the end (a fibre rising
    # from the end, a speck above it, is not the sheet going on), within the step's window
    # before that first guess; down where its band merges with the layer's (two blurs and a
    # pixel above a resting end)
    half = 12.0 + 2.0 * t + 3.0 * table.blur_px
    landed = t + 2.0 * max(table.blur_px, 0.3) + 1.0
    amp_t = ct.amplitude
    if not band_end:
        amp_t = descent_amplitude(ct, tip_dir, u_guess=u_tip, window=half, landed=landed)
        if amp_t is not ct.amplitude:
            u_tip, tip_err = locate_tip(ct.u, amp_t, tip_dir)
    if not np.isfinite(u_tip) and bt is not None and bt.success:
        u_tip, tip_err = bt.u_tip, bt.u_err      # (replaced below; the columns need a start)
    if not np.isfinite(u_tip):
        return FoldFrameResult(status="no_tip", message="the sheet's end was not found on the lower layer",
                               table=table, H_px=H_trace)
    # the half-plateau crossing is a first guess; the end is the middle of the upper band's
    # amplitude step, fitted about it. (The step of the summed signal over the bare layer
    # past the end was tried: illumination and noise summed over a tall window put it up
    # to 10 px off on the sample sweeps.)
    # a band's end read from its edges (bt) replaces the step's result below: no window then,
    # and fit_tip_step returns at once (its scan cost ~10 ms a frame on a 40 px band)
    half = 0.0 if band_end else half
    # the end's own fall: not across a band seen again past it (another object; its
    # blurred edge two blurs and a pixel wide)
    after = returns_at(ct.u, amp_t, tip_dir, u_tip) - (2.0 * table.blur_px + 1.0)
    step = fit_tip_step(ct.u, amp_t, tip_dir, u_tip, half_window=half, after=after)
    # (taking the symmetric step's middle where its fall is wider than the blur, as a thick
    # band's cap would make it, was tried: grazing thin ends sag as wide, and the sweeps'
    # b p90 went from 0.46% to 1.5%)
    sym = step
    if step.success and TIP_ONE_SIDED:
        # near a grazing end the upper band shares its columns with the layer and its
        # amplitude sags before the end, which drags a symmetric step's middle short: refit
        # the end's own fall, the blur-wide edge past it, with the blur's width
        w = max(table.blur_px, 0.5)
        after2 = after - tip_dir * (step.u_end - u_tip)
        step2 = fit_tip_step(ct.u, amp_t, tip_dir, step.u_end, half_window=half,
                             width=w, before=2.0 * w + 1.0, after=after2)
        if step2.success:
            step = step2
        elif after2 < 2.0 * w + 1.0:
            # something lies past the end within its own blurred fall: the symmetric step's
            # floor is read on too few columns and the end's fall cannot be refitted; the
            # half-plateau crossing stands (a symmetric step there put a thin end 2.5 px
            # short on a stress render with ten fibres, where the crossing was right)
            step = step2
    u_far = None          # the farthest the end can lie, where that is not the tip (below)
    if step.success:
        u_tip, tip_err = step.u_end, float(np.hypot(step.u_err, TIP_SYSTEMATIC_PX))
        if sym.success and step is not sym:
            # the fall's two readings, its symmetric middle and its blur-wide edge, agree on
            # a clean blurred end; where they differ the fall is not the end's alone (a sag
            # where the band shares its columns with the layer, a fibre or a speck at the
            # end), and which of them is right the columns cannot say: their difference is a
            # systematic of the tip (own renders, 300 sheets of 0.5-1.5 px with fibres and
            # specks, exact truth: the tip's 2-sigma coverage 0.980 -> 0.990 on the
            # renderer's table line, 0.976 -> 0.993 on find_table's, at 2% more sigma in
            # the median, 12-14% at the 90th percentile: the 3 and 5 frames it brings
            # within 2 sigma were read 1.8-10.5 px past their ends, at 2.2-18 sigma)
            # -- except where the columns show a grazing end's sag (tip_step.sag_bias): there
            # the one-sided refit is the end's reading, short by what its flat plateau makes
            # of the sag, and that offset is the systematic. (Own renders of grazing ends drawn
            # thicker than their end height, as the shipped sweeps are, 198 measured, half
            # with fibres and specks: 64 tip sigmas moved, median 2.1 -> 1.5 px; the tip's
            # 2-sigma coverage 0.989 -> 0.989 with distractors, 0.990 -> 0.981 without (one
            # end read 3 px short at 3.2 sigma); no tip value moved. On 1575 renders of the
            # study's kind, grazing or with fibres, no sigma moved by 0.05 px. Checked on
            # sweep_pet_125um: frame 2's b +-0.80 -> +-0.51 mm for a 0.39 mm error; frames 0-1,
            # where no end on the ramp reproduces the refit's reading, keep the difference)
            sag = sag_bias(ct.u, amp_t, tip_dir, step, sym, width=w, half_window=half,
                           before=2.0 * w + 1.0, after=after2)
            tip_err = float(np.hypot(tip_err, sym.u_end - step.u_end if sag is None else sag))
        if not band_end:
            # a band leaving the layer from the end (a fibre rooted there) is one band with
            # the sheet within a blur of the end: the sheet ended anywhere from its lowest
            # point to the fall (tip_step.rooted_span); the stretch's middle, its uniform sigma
            # (study case 1: -4.46 px at 0.66 -> -2.03 at 1.56; tests/test_thin_tip_end_rooted.py:
            # 11 of 12 ends with such a fibre were 2.7-5.9 px misses at 0.6 px; on own
            # renders with random fibres it moved 1 tip of 300, 1.34 -> 0.11 px, and no other)
            span = rooted_span(ct, amp_t, tip_dir, u_tip, window=half, landed=landed,
                               blur=table.blur_px)
            if span > 0:
                u_far = u_tip
                u_tip -= tip_dir * 0.5 * span
                tip_err = float(np.hypot(tip_err, span / np.sqrt(12.0)))
    present = tip_dir * (ct.u - u_tip) < 0
    vt = ct.v[present]
    ut = ct.u[present]
    # a flat end (dead length) past delta_+: the free part ends at its touch-down (a band's
    # end read from its edges has its own touch-down: band_tip, taken below)
    # which tip-side columns continue the trace's descent (no fibre, no speck): the
    # touch-down fit and the centreline's tip-side points use the same answer
    descent = _smooth_descent(ut, vt, u, v, tip_dir, t)
    if band_end:
        touch_u, touch_err, dead = u_tip, tip_err, 0.0
    else:
        rest = resting_end(ut, vt, u, v, tip_dir=tip_dir, t=t, u_tip=u_tip, tip_err=tip_err, H_trace=H_trace,
                           blur=table.blur_px, l_eg_px=l_eg_px, descent=descent,
                           trace_sigma=TRACE_SIGMA_PX, column_sigma=COLUMN_SIGMA_PX, theta_max=ELASTICA_THETA,
                           solver=onset_solver)
        touch_u, touch_err, dead = rest.touch_u, rest.touch_err, rest.dead_length
    # --- the centreline from contact to contact ----------------------------------------
    # the onset model from the contact to the trace's first point, drawn on the layer's own
    # line there (the lift-off's table), then read in the frame's table like the rest
    u_first = float(lift_table.along(xy_path[0]))
    lift_s = np.linspace(on.u0, u_first, max(3, int(abs(u_first - on.u0))))
    lift_xy = lift_table.point(lift_s, on.height(lift_s))
    if isinstance(on, BandOnset) and on.bridge_xy is not None:
        # a band whose trace starts past the model's window: the model up to it, then the
        # centreline read off the upper edge (band_onset), then the trace's first point
        lift_s = np.linspace(on.u0, on.model_end_u, max(3, int(abs(on.model_end_u - on.u0))))
        lift_xy = np.vstack([lift_table.point(lift_s, on.height(lift_s)), on.bridge_xy, xy_path[:1]])
    lift_u, lift_v = table.along(lift_xy), table.height(lift_xy)
    seg_t = tip_dir * (ut - u[-1]) > 0
    # the free part ends at the touch-down: past it the end rests on the layer (dead
    # length), and running on to the tip and back to the touch-down counted it twice
    # (b ~2 dead lengths long on ends past delta_+: foldvision bench vision --study)
    seg_t &= tip_dir * (ut - touch_u) < 0
    # columns across the end's cap (up to (t/2) sin(angle) before the end, and the blur)
    # read a partial band below the centreline: on 8-20 px bands they put the centreline's
    # end 1.5-2 px off and b 2-6 px long (foldvision bench vision --study)
    seg_t &= tip_dir * (ut - touch_u) < -(0.5 * t + 2.0 * table.blur_px)
    seg_t &= descent
    tip_u = np.concatenate([ut[seg_t], [touch_u]])
    tip_v = np.concatenate([vt[seg_t], [t]])
    if bt is not None and bt.success:
        u_tip, tip_err, touch_u, touch_err, dead = bt.u_tip, bt.u_err, bt.touch_u, bt.touch_err, bt.dead_length
        tip_u, tip_v = bt.centre_u, bt.centre_v
    uu = np.concatenate([lift_u[:-1], u, tip_u])
    vv = np.concatenate([lift_v[:-1], v, tip_v])
    pts = table.point(uu, vv)
    # a fixed bandwidth, not one growing with the thickness: (2 t)^4 cut the loop's
    # corners on thick bands (40 px band: b 56% of l_eg short; 9 px: centreline RMS 0.18
    # -> 0.09 px; foldvision bench vision)
    xy, s, theta, kappa = smooth_centreline(pts, lam=SMOOTH_PX**4, smoother=smoother)
    uv_u, uv_v = table.along(xy), table.height(xy)
    # the resampled spline stops up to one step short of its end: add the remainder, or b
    # comes out in whole pixels, ~0.5 px short on average. (The curve now ends at its own
    # last point, so this adds the smoother's end residual, mostly across the tangent: on
    # exact shapes with 0.15 px of noise b ~0.05 px long. Counting only its part along the
    # tangent was tried: right on exact shapes, but on rendered frames this term offsets
    # the touch-down's shortfall: sample sweeps b median 0.138 -> 0.27% of l_eg, study b
    # within 1% 184 -> 183; to be revisited with the touch-down)
    b = float(s[-1] + np.hypot(*(pts[-1] - xy[-1])))
    lift_pt = lift_table.point(np.array(on.u0), np.array(0.0))
    delta = abs(u_tip - float(table.along(lift_pt)))
    area = abs(float(np.trapezoid(np.clip(uv_v, 0, None), uv_u)))
    # H from the traced loop's own top, which never depends on the contact models; above
    # the layer's level under the loop, whose error it carries
    H, H_err = loop_top(u, v)
    # the top lies between the two stretches where the line was checked (next to the
    # lift-off and under the loop); a straight line's error between them is bounded by the
    # larger of the two (the tip side's alone covered 0.89 of the study's H errors at 2 sigma)
    level_sigmas = [x for x in (tip_level.sigma_px, None if level is None else level.sigma_px)
                    if x is not None and np.isfinite(x)]
    if level_sigmas:
        H_err = float(np.hypot(H_err, max(level_sigmas)))
    end = max(3, min(15, len(ut) // 3))
    if len(ut) >= 4:
        k = np.polyfit(ut[-end:], vt[-end:], 1)[0] if seg_t.sum() >= 4 else np.nan
    else:
        k = np.nan
    end_angle = float(np.degrees(np.pi + np.arctan(abs(k)))) if np.isfinite(k) else NAN
    if bt is not None and bt.success:
        end_angle = bt.end_angle_deg
    cos_t = 1.0 / np.hypot(1.0, table.slope)
    lift_err = on.u0_err
    # the layer's level: the contact's larger shift where it was refitted at the level -+
    # its sigma (above REFIT_LEVEL_SIGMA_PX; onset.level_shifts), else through the onset's
    # gain; a band's lift-off (band_onset) fits the layer's edge level itself, its u0_err
    # carries it (no gain: no separate term)
    level_sigma = JOINT_LEVEL_SIGMA_PX if level is None else level.sigma_px
    gain = getattr(on, "offset_gain", float("nan"))
    shift = np.abs(np.asarray(getattr(on, "level_shift", (NAN, NAN)), float))
    if liftoff == "elastica" and np.all(np.isfinite(shift)):
        lift_err = float(np.hypot(on.u0_err, shift.max()))
    elif liftoff == "elastica" and np.isfinite(gain):
        lift_err = float(np.hypot(on.u0_err, gain * level_sigma))
    # the sheet's signal must stop at the tip (tip_check: a lost resting end, delta 20-50%
    # short, passed every fit), against the bare layer under the traced loop; where the end
    # lies anywhere in a stretch (a fibre rooted at it), by the stretch's far end (checked
    # from the tip, a fibre lying low past it, 25 deg off the layer, read as the sheet going
    # on: 4 of 4 1-1.4 px ends of tests/test_thin_tip_end_rooted.py's kind tip_not_end)
    B, S, _ = table.levels
    tip_ok = check_tip(gray, row0=table.row0, slope=table.slope, contrast=S - B, thickness_px=t,
                       blur_px=table.blur_px, u_tip=u_tip if u_far is None else u_far, tip_dir=tip_dir,
                       width=gray.shape[1],
                       trace_u=u, trace_v=v)
    # numbers that contradict each other (b shorter than the loop's rise and fall, most
    # of b not seen, ...) are not a measurement, whatever the fits said: fold_checks
    return fold_checks.checked(FoldFrameResult(
        status="ok", message="ok", table=table, centerline=xy, s_px=s, theta=theta,
        kappa_per_px=kappa, H_px=H, H_err=H_err,
        b_px=b, b_err=float(np.hypot(lift_err, touch_err) + 0.1),
        delta_px=delta, delta_err=float(np.hypot(lift_err, tip_err)),
        area_px2=area, area_err=float(H * np.hypot(lift_err, tip_err)),
        end_angle_deg=end_angle, dead_length_px=dead,
        liftoff_xy=tuple(lift_pt),
        liftoff_err=lift_err,
        touchdown_xy=tuple(table.point(np.array(touch_u), np.array(t))), touchdown_err=touch_err,
        tip_xy=tuple(table.point(np.array(u_tip), np.array(t))),
        contact_method=_band_method(CONTACT_METHODS[liftoff], isinstance(on, BandOnset),
                                    bt is not None and bt.success),
        extras={"onset": _onset_extras(on), "cos_tilt": cos_t, "direction": direction,
                "layer_level": None if level is None else {
                    "source": level.source, "sigma_px": level.sigma_px,
                    "check_offset_px": level.offset_px, "check_se_px": level.offset_se_px,
                    "liftoff_shift_px": tuple(getattr(on, "level_shift", (NAN, NAN))),
                    "loop_mass": loop_mass}},
    ), observed_px=float(np.sum(np.hypot(*np.diff(trace.xy, axis=0).T))), tip=tip_ok)
