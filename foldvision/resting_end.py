"""An end resting flat on the lower layer past delta_+: its dead length and touch-down.

Past delta_+ the fold's end lies on the lower layer over a dead length before the tip, and
the free part ends where the sheet comes down onto the layer: the touch-down, tangent and
with zero curvature (no moment in the resting stretch). It is located with the local heavy
elastica seen from it (:func:`foldvision.onset.fit_elastica_touchdown`, which derives the
family's parameters there), fitted to the column heights from the resting stretch up and to
the trace's descent; the flat-base quintic (:func:`foldvision.contacts.fit_onset`) gives the
first guess and, where the elastica fails, the result with its half-dead-length systematic.
Measured by ``python -m foldvision.bench.flat_ends`` (both methods, same frames).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contacts import fit_onset
from .onset import ABANDONED, fit_elastica_touchdown

#: how a resting end's touch-down is located: "elastica", the local heavy elastica from the
#: touch-down (the quintic where it fails), or "quintic", the flat-base quintic alone (the
#: former method, kept for comparison by foldvision.bench.flat_ends)
TOUCHDOWN_FIT = "elastica"
TOUCHDOWN_FITS = ("elastica", "quintic")
#: one-sigma systematic of the quintic's touch-down, per px of the dead length it measures
#: (on the vision study's resting ends it was 5-25 px off, up to ~0.55 of that length)
TOUCHDOWN_SYSTEMATIC = 0.5
#: one-sigma systematic of the elastica's touch-down (px), beside the fit's own 0.4-0.7 px:
#: over the flat-ends bench's frames whose tip was found (1-4 px sheets, gaps 2.5-2.75) its
#: error's RMS is 0.62 px on seed 12 and 1.2 px on seed 11 (one frame 3.3 px off); with
#: this term 94% of them are within 2 stated sigma
TOUCHDOWN_ELASTICA_SYSTEMATIC_PX = 0.6
#: a touch-down fit's free base further than this (px) off the resting stretch's level is not
#: that stretch (the level read on the stretch's own columns misses its centre by a few tenths
#: of a pixel: 0.06 px on the stress bench's size_2048 seed 0 case 18); the contact with the
#: base pinned to the level then bounds the touch-down's systematic
BASE_SEEN_PX = 0.5
#: the touch-down fit uses the trace's descent below this fraction of H: there the family
#: holds (no other contact, constant N_x) and the tables reach (sigma < 3: the theory's
#: delta_+ loop spans 1.7 lambda to half its height, with tangents under 0.56 rad)
TOUCHDOWN_WINDOW = 0.5
#: one-sigma prior (px) on the touch-down fit's free base about the level read on the
#: resting stretch. The fit sees the rise only from 2 blurs and a pixel above that stretch,
#: where the base trades with the contact along the rise's shape at ~9 px of contact per px
#: of base (study seed 0 cases 18, 99, 162, 167), so a base left free states the contact at
#: 2-3 px and reads it several px off; yet the stretch's own level is known to a tenth or
#: two of a pixel: on own renders (0.5-5 px sheets, gaps 2.4-2.75, noise to 5%, fibres and
#: specks, seeds 901-902) its RMS against the true base was 0.10 px with the exact table
#: (0.085 of it the columns' floor at t + 0.05, column_heights, which reads no lower), 0.07
#: px for 2-5 px tables found, and 0.3-0.5 px only on found tables whose thickness a thin
#: sheet's doubled layer columns misread (segment.find_table: fixed beside this). On own
#: renders of that kind (seeds 901, 903; 80 resting ends, tables found) the touch-down's
#: RMS error 2.46 -> 1.37 px, within 2 stated sigma 0.938 -> 0.938, median sigma 0.95 ->
#: 0.84 px (exact tables: 2.28 -> 1.35 px, 0.938 -> 0.963). A free offset further than
#: BASE_SEEN_PX from the level still widens the error (below)
BASE_PRIOR_PX = 0.2
#: the lowest band centre column_heights reads above the layer's thickness as read (px): its
#: first candidate height, t + 0.05 (contacts.column_heights)
COLUMN_FLOOR_PX = 0.05
#: a resting stretch read at that floor has no level of its own: the floor is the table's
#: thickness, an upper bound on the stretch's centre. Where the sheet spans fewer than
#: FLOOR_BLURS blurs its band's width trades with the blur and the thickness reads high: on
#: own small renders (640 x 512, l_eg 80-125 px, 0.5-5 px sheets, gaps 2.4-2.75, seeds
#: 1301-1302) the true base lay below such a floored level by RMS 0.29 px (mean 0.21, p90
#: 0.59; 39 ends), against 0.075 px (30 ends) for sheets of more blurs, which BASE_PRIOR_PX
#: covers. There the contact's shift with the base prior lowered by FLOOR_MISREAD_PX is a
#: systematic the fit cannot see (stress bench size_640, seed 0 case 29: a 3.2 px sheet
#: under a 1.7 px blur read 3.61 px thick, every resting column at 3.66, true base 0.45 px
#: lower; the prior moved the touch-down from 0.06 px to 4.85 px off, at 1.05 px stated)
FLOOR_BLURS = 2.6
FLOOR_MISREAD_PX = 0.3


#: one-sigma relative error of l_eg from the free part's statics (:func:`l_eg_from_statics`):
#: over the vision study's resting bands (seed 0: cases 25, 41, 43, 62, 75, 89, 103, 119, 148)
#: it was 0.1-2.8% off, RMS 1.1%, mostly the lift-off's lambda (up to 5% off; l_eg moves by
#: 2/3 x 0.8 of that); the touch-down's shift in a fit at l_eg (1 + this) is its share of
#: the touch-down's error
L_EG_STATICS_SIGMA = 0.02
#: fits of the touch-down with l_eg re-derived from the last one's lambda (the second moves
#: the contact by under 0.4 px on those bands, a third by under 0.05)
STATICS_ITERATIONS = 2


@dataclass(frozen=True)
class FreeStatics:
    """What the free part's vertical balance needs from the rest of the frame: the lift-off's
    local scale lambda_L = (B / R_L)^(1/2) and the free length b (a first estimate)."""

    lam_liftoff: float
    free_length: float


def free_statics(liftoff, u: np.ndarray, v: np.ndarray) -> FreeStatics | None:
    """The lift-off's lambda and b's first estimate (the trace's arc, from ``u``, ``v`` in
    the table frame, plus the stretches to either contact it does not reach: as the
    lift-off's own statics prior reads it); None where the lift-off has no local scale
    (the quintic's fallback)."""
    lam = getattr(liftoff, "lam", None)
    if lam is None or not np.isfinite(lam) or lam <= 0 or len(u) < 2:
        return None
    arc = float(np.sum(np.hypot(np.diff(u), np.diff(v))))
    b = arc + abs(float(u[0]) - float(liftoff.u0)) + float(v[0]) + float(v[-1])
    return FreeStatics(float(lam), b)


def l_eg_from_statics(lam_liftoff: float, lam_touchdown: float, free_length: float) -> float:
    """l_eg from the free part's vertical balance: it hangs on the two contacts' point
    reactions alone (nothing else touches it), R_L + R_T = w g b, with R = B / lambda^2 at
    each contact (the local family's scale) and w g / B = 1 / l_eg^3:
    l_eg^3 = b / (lambda_L^-2 + lambda_T^-2). Only the free part's statics (no far boundary
    condition); the theory's delta_+ loop (R_T = 0.94, R_L = 3.74 w g l_eg, b = 4.68 l_eg)
    returns its l_eg (tests/test_resting_end_statics.py)."""
    return float(np.cbrt(free_length / (lam_liftoff ** -2 + lam_touchdown ** -2)))


def tied_touchdown(fit, statics: FreeStatics, first):
    """A touch-down fit with gravity's share tied to l_eg from the statics: ``fit(l_eg,
    u0_guess, lam_guess)`` returns an onset (``u0``, ``lam``, ``status``), ``first`` a
    kappa-free fit that starts it. Why: the touch-down's shape near the layer is a cubic
    onset whose contact trades off with lambda and kappa along a valley (the free fit's
    sigma 2-8 px on the study's resting bands; pinned at the lift-off table's kappa 1 it
    sat 3-10 px off); the vertical balance fixes kappa = (lambda_T / l_eg)^3.
    Returns (fit, l_eg used, the contact's systematic from l_eg's own error) or None.

    No measurement calls it any more: a band's touch-down (band_tip._tied_touchdown) solves
    this iteration's fixed point inside its fit (band_onset.statics_kappa; its test against
    l_eg_from_statics: tests/test_band_fit_speed_statics.py). It stays for the linear
    response of the contact to l_eg that tests/test_tie_speed_gain.py checks on it."""
    lam_t, u0 = first.lam, first.u0
    if not (np.isfinite(lam_t) and np.isfinite(u0)):
        return None
    on = None
    for _ in range(STATICS_ITERATIONS):
        l_eg = l_eg_from_statics(statics.lam_liftoff, lam_t, statics.free_length)
        nxt = fit(l_eg, u0, lam_t)
        if not (np.isfinite(nxt.u0) and np.isfinite(nxt.lam)):
            break
        on, lam_t, u0 = nxt, nxt.lam, nxt.u0
    if on is None:
        return None
    # the contact's shift in a fit at l_eg (1 + its sigma), from the fit's linear response
    # to l_eg where it has one: a refit there (~1.3 ms) read the same 0.27-2.1 px within
    # 0.08 px (0.13 px of 2.1) on 18 of the study's resting bands; one side: the contact is
    # linear in l_eg over its sigma
    gain = getattr(on, "u0_gain_l_eg", float("nan"))
    if np.isfinite(gain):
        sys = abs(gain) * l_eg * L_EG_STATICS_SIGMA
    else:
        sys = abs(fit(l_eg * (1 + L_EG_STATICS_SIGMA), on.u0, on.lam).u0 - on.u0)
    return on, l_eg, (float(sys) if np.isfinite(sys) else float("inf"))


@dataclass(frozen=True)
class RestingEnd:
    """Where a resting end's free part meets the layer. ``dead_length`` 0 (and the touch-down
    at the tip) for an end that meets the layer at an angle; ``method`` says which fit
    located it ("elastica", "quintic", or "" when nothing rests)."""

    touch_u: float
    touch_err: float
    dead_length: float
    method: str
    message: str


def resting_end(ut, vt, u, v, *, tip_dir, t, u_tip, tip_err, H_trace, blur, l_eg_px=None,
                descent=None, trace_sigma=0.15, column_sigma=0.2, theta_max=1.15,
                solver="lm") -> RestingEnd:
    """The touch-down and dead length of the end at ``u_tip``, from column heights ``vt`` at
    ``ut`` (the upper band's centre above the layer's centreline, before the tip) and the
    trace ``u``, ``v`` (lift-off to end), in the same table frame. ``descent``: which columns
    continue the trace's descent (no fibre, no speck); ``trace_sigma``, ``column_sigma``:
    one-sigma scatter of single heights (the fit's weights); ``theta_max``: the trace is used
    below this tangent angle.

    (Tying kappa to l_eg from the free part's statics, as :mod:`foldvision.band_tip` does,
    was measured worse here: on the vision study's thin resting ends, seed 0 cases 18, 99,
    162, 167, the fitted layer offset trades with lambda, l_eg came out 4-6% low and the
    touch-down 3-6 px long, against 1.6-8 px with kappa free.)"""
    none = RestingEnd(float(u_tip), float(tip_err), 0.0, "", "the end meets the layer")
    # a stretch resting at ~t before the tip. Its level is read off the stretch itself (the
    # end's cap left out): the layer's thickness as read at the lift-off can be half a pixel
    # or more off under a few pixels (1.45 px read for a 2 px sheet resting 2.0 px up), which
    # left most of a resting stretch outside a band about t
    cap = 0.5 * t + 2.0 * blur + 1.0
    near_tip = (np.abs(ut - u_tip) < 0.2 * H_trace) & (tip_dir * (ut - u_tip) < -cap)
    # read on the columns that continue the descent (as the touch-down fit is): a fibre or a
    # speck lying on the resting stretch reads a band 1-5 px up over tens of columns, which
    # moved the stretch's median off the layer and left too few columns about it, and the
    # end was taken to meet the layer at its tip, its sigma under a pixel (own renders,
    # 0.5-2 px sheets at gaps 2.45-2.7, seeds 777-778: three ends resting 18-41 px read
    # with no dead length, b 7-17% of l_eg long; 1-3% with the descent's columns)
    if descent is not None:
        near_tip &= descent
    if near_tip.sum() <= 6:
        return none
    level = float(np.median(vt[near_tip]))
    # the level is the table's floor, not a reading, for a sheet whose thickness the blur
    # hides (FLOOR_MISREAD_PX)
    floored = level <= t + COLUMN_FLOOR_PX + 0.01 and t < FLOOR_BLURS * max(blur, 0.3)
    resting = np.abs(vt - level) < max(0.6, 0.3 * t)
    if descent is not None:
        resting &= descent
    if resting.sum() <= 6 or abs(level - t) >= max(1.0, 0.5 * t) or resting[near_tip].mean() <= 0.8:
        return none

    def quintic():
        # the flat-base quintic's touch-down, its statistical and its full error: the fallback
        # (and the method of TOUCHDOWN_FIT "quintic"), fitted only where it is used
        fl = fit_onset(ut, vt, -tip_dir, base=level)
        return fl.u0, fl.u0_err, float(np.hypot(fl.u0_err, TOUCHDOWN_SYSTEMATIC * abs(u_tip - fl.u0)))

    method, msg = "quintic", "flat-base quintic"
    if TOUCHDOWN_FIT != "elastica":
        u0, stat_err, err = quintic()
    else:
        keep_c = tip_dir * (ut - u_tip) < -cap
        if descent is not None:
            keep_c &= descent
        keep_c &= tip_dir * (ut - u[-1]) > 0                  # where the trace does not reach
        # only heights where the sheet stands clear of the layer (as at the lift-off: 2 blurs
        # and a pixel up); the resting stretch and the sheet just above it merge with the
        # layer's band and read its centre off by a few tenths of a pixel, which a fitted
        # offset carried onto the rise and a cubic onset turned into pixels (a 1.5 px sheet of
        # the vision study, seed 5 case 36: touch-down 6.8 px off with them, 0.1 px without);
        # the offset is then fitted from the rise's shape (the flat-ends bench: touch-down
        # |error| median 0.36 -> 0.50 px, within 2 sigma 90% -> 94%, its sigma 0.4 -> 0.7 px)
        keep_c &= vt > level + 2.0 * max(blur, 0.3) + 1.0
        j = int(np.argmax(v))
        ang = np.abs(np.arctan2(np.gradient(v[j:]), np.abs(np.gradient(u[j:]))))
        keep_t = (v[j:] < TOUCHDOWN_WINDOW * H_trace) & (ang < theta_max)
        uu = np.concatenate([ut[keep_c], u[j:][keep_t]])
        vv = np.concatenate([vt[keep_c], v[j:][keep_t]]) - level
        ww = np.concatenate([np.full(int(keep_c.sum()), 1.0 / column_sigma), np.cos(ang[keep_t]) / trace_sigma])
        lam0 = 1.1 * H_trace if l_eg_px is None else float(l_eg_px)     # starting point only
        # the first guess from the cubic start of the series, x^3 = 6 lambda^2 v, on the lowest
        # heights (as the lift-off's). The quintic's touch-down started it before (1.3-1.6 ms
        # a frame): on the study's 34 resting ends the fit reaches the same minimum from
        # either, within 0.05 sigma, and this guess lies closer to it on 26 (median 7.5 px
        # off, the quintic's 14.4)
        low = np.argsort(vv)[:8]
        u0_guess = float(np.median(uu[low] + tip_dir * np.cbrt(6 * lam0**2 * np.clip(vv[low], 0.1, None)))) \
            if uu.size else float("nan")
        if not np.isfinite(u0_guess):
            u0_guess = quintic()[0]

        def reach(u0_err):
            return 3.0 * float(np.hypot(np.hypot(tip_err, u0_err), TOUCHDOWN_ELASTICA_SYSTEMATIC_PX))

        def beyond_tip(u0, u0_err):
            return tip_dir * (u0 - u_tip) > reach(u0_err)

        # the test below, also made at each of the fit's iterates: a contact past the tip
        # beyond 3 sigma leaves every height used on the family's rise (none is read past
        # the tip), where the contact trades with lambda and the base along a valley that
        # nothing in the data closes, and the fit walks on along it. Stopped there it gives
        # the answer it would have given up to 27 evaluations on (study seed 0 cases 45, 90,
        # 102: 19-30 evaluations, 4-6 ms, to 230-265 px past the tip). On the study's 34
        # resting ends the test held at no iterate of the 20 fits accepted (their contacts
        # stayed before the tip) and, on the 14 rejected, from the 2nd or 3rd iterate to the
        # last; the message then gives the iterate's distance, not the converged one's
        td = fit_elastica_touchdown(uu, vv, -tip_dir, u0_guess=u0_guess, lam_guess=lam0, l_eg_px=l_eg_px,
                                    free_offset=True, weights=ww, solver=solver, abandon=beyond_tip)
        # a touch-down past the tip by more than three sigma of the two (one just past it is
        # the tip: below) is the family extrapolated over bare layer, not a contact located:
        # the end's shape says it comes down at its tip, and nothing rests (study seed 0
        # cases 45, 90, 102, 7.7-8 px bands landing at an angle below delta_+: the free fit
        # put it 200-230 px past the tip, its base 17 px off, and the error widened from it
        # made b's sigma 140-190% of l_eg; the quintic's touch-down instead, tried, put one
        # thin end's 70 px before its tip on a stress render)
        if td.success or td.status == ABANDONED:
            past = tip_dir * (td.u0 - u_tip)
            if td.status == ABANDONED or beyond_tip(td.u0, td.u0_err):
                # (with the touch-down's measured systematic: a short dead length is not
                # excluded)
                return RestingEnd(float(u_tip), float(np.hypot(tip_err, TOUCHDOWN_ELASTICA_SYSTEMATIC_PX)), 0.0, "",
                                  f"the elastica's touch-down lies {past:.0f} px past the tip (beyond "
                                  f"3 sigma, {reach(td.u0_err):.1f} px): the end comes down at its tip")
        if td.success:
            # the base's prior (BASE_PRIOR_PX) in a refit from the free fit's minimum: the
            # free fit, with its test at each iterate, says whether the end rests at all (with
            # the prior from the first guess an iterate walked 67 px past the tip at a sigma
            # the prior had narrowed, and a 30 px dead length of exact heights was abandoned:
            # tests/test_resting_speed_abandon.py); started at all of the free fit's
            # parameters, which a refit from its contact and lambda alone took ~1 ms to regain
            # (study_ab: the 21 resting ends' kernel 7.7% slower)
            known = fit_elastica_touchdown(uu, vv, -tip_dir, u0_guess=td.u0, lam_guess=td.lam, l_eg_px=l_eg_px,
                                           free_offset=True, weights=ww, solver=solver,
                                           offset_prior=(0.0, BASE_PRIOR_PX), start=td)
            floor_sys = 0.0
            if known.success and not beyond_tip(known.u0, known.u0_err):
                td = known
                if floored:
                    # the true base lies below a floored level (one side): the contact with
                    # the prior there, from this fit's minimum. Only the sigma: the value
                    # with the prior widened instead (hypot(0.2, 0.3) px about the level) was
                    # measured no better on own renders (seeds 1301-1304: touch-down RMS
                    # error 1.77/2.55/1.40/1.41 -> 1.67/2.70/1.38/1.53 px)
                    low = fit_elastica_touchdown(uu, vv, -tip_dir, u0_guess=td.u0, lam_guess=td.lam,
                                                 l_eg_px=l_eg_px, free_offset=True, weights=ww, solver=solver,
                                                 offset_prior=(-FLOOR_MISREAD_PX, BASE_PRIOR_PX), start=td)
                    floor_sys = abs(low.u0 - td.u0) if low.success and np.isfinite(low.u0) else 0.0
            u0, stat_err, method = td.u0, td.u0_err, "elastica"
            err = float(np.hypot(np.hypot(td.u0_err, TOUCHDOWN_ELASTICA_SYSTEMATIC_PX), floor_sys))
            off_base = abs(td.offset) > min(t, BASE_SEEN_PX)
            if off_base:
                # the fitted base lies off the stretch seen resting by more than the merged
                # bands misread its level (a few tenths of a pixel: the level is read on the
                # stretch itself), so the base is not that stretch: a rising end taken for
                # resting, or a rise seen only far from the layer (the heights within
                # 2 blurs and a pixel of it are left out above), where the offset trades
                # with the contact along the rise's shape. The contact with the base where
                # it was seen is the other reading, and their difference an error not
                # excluded (vision study seed 0 case 167, 0.95 px: offset 1.06 px,
                # touch-down 8.4 px off with 2.3 px stated; the base pinned puts it -1.4 px
                # off. Stress bench size_2048, seed 0 case 18, a 2 px sheet at l_eg 167 px:
                # only 3 columns clear of the layer, offset 1.86 px, touch-down 15.8 px off
                # at 1.8 px stated; the pinned base's contact lies 19 px from it). The pinned
                # contact as the value instead was measured worse: the study's b within
                # target 191 -> 190 (seed 0 cases 99, 156: b -4.6 -> -11.8%, -0.1 -> -3.6%)
                seen = fit_elastica_touchdown(uu, vv, -tip_dir, u0_guess=td.u0, lam_guess=td.lam,
                                              l_eg_px=l_eg_px, free_offset=False, weights=ww, solver=solver)
                gap = abs(seen.u0 - td.u0) if np.isfinite(seen.u0) else abs(u_tip - td.u0)
                err = float(np.hypot(err, gap))
                msg_extra = f"; its base {td.offset:+.2f} px off the resting stretch: error widened"
            msg = "local heavy elastica from the touch-down" + (msg_extra if off_base else "")
        else:
            u0, stat_err, err = quintic()
            msg = f"flat-base quintic (the touch-down's elastica: {td.message})"
    dead = float(tip_dir * (u_tip - u0))
    if method == "elastica":
        # the stretch was seen resting (above) and the local family located its touch-down:
        # that estimate stands however short the dead length, only not past the tip. (Moving
        # it to the tip when the dead length was under 3 sigma made b a whole dead length
        # long: 2-5 px, 2-5% of l_eg on the vision study's true-table run, cases 18 and 167,
        # whose elastica touch-downs were 1.7 and 0.2 px off)
        if dead <= 0:
            return RestingEnd(float(u_tip), float(np.hypot(tip_err, err)), 0.0, "",
                              f"the {method}'s touch-down lies at the tip")
        return RestingEnd(float(u0), err, dead, method, msg)
    # the quintic's touch-down is biased by a fraction of the dead length: a resting stretch
    # clearly longer than the contact's own scatter, or none
    if not dead > 3 * max(stat_err, 0.5):
        return RestingEnd(float(u_tip), float(tip_err), 0.0, "", f"no dead length beyond the {method}'s scatter")
    return RestingEnd(float(u0), err, float(abs(u_tip - u0)), method, msg)
