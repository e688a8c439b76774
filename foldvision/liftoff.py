"""The lift-off, located from the sheet near it (the per-frame fold kernel's first contact,
:mod:`foldvision.measure`).

:func:`liftoff_elastica` fits the local heavy elastica from a free contact (zero curvature,
gravity, an axial force; :mod:`foldvision.onset`) to column heights where the gap under the
sheet is resolved and to the refined trace above, on the substrate's joint line checked on
the flat layer next to the contact (:mod:`foldvision.layer_level`). :func:`liftoff_quintic`
is the older flat-base quintic onset, kept as an option of ``foldvision bench vision``.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .contacts import column_heights, fit_onset, layer_heights
from .fastmedian import median
from .layer_level import layer_reference
from .onset import fit_elastica_onset, level_shifts, nu_fold_mean

#: the onset fit uses heights below this fraction of H, where theta stays under ~25 deg and
#: the quintic in the along-table coordinate still describes the heavy elastica
ONSET_WINDOW = 0.15

#: one-sigma scatter of single heights (px): refined trace points across the sheet, and
#: column fits (weights of the onset fit, against which its priors are weighed)
TRACE_SIGMA_PX = 0.15
COLUMN_SIGMA_PX = 0.2

#: the elastica onset uses the sheet up to this tangent angle (radians): far enough up that
#: the contact is pinned by many heights read to a tenth of a pixel, below onset.THETA_MAX
ELASTICA_THETA = 1.15
#: up to this tangent angle the onset fit reads the sheet's heights in columns across the
#: table (contacts.column_heights: a band template with the substrate's blur, fitted to
#: every pixel of the column), above it off the refined trace. On noisy thin sheets the
#: trace's points scatter 0.2-0.4 px and lean 0.03-0.09 px towards the loop's inside, where
#: the columns read 0.07-0.2 px and lean under 0.02 (own renders, exact truth, 0.5-1 px
#: sheets, noise 4%: the trace's lean alone put those lift-offs 0.2 px early). A column
#: crosses the sheet over 1 / cos(theta) of its thickness and blur, sqrt(2) at pi / 4; its
#: cost grows as the square of the rise's height it covers: up to pi / 3 the lift-offs'
#: scatter on own renders with fibres was the same (0.248 against 0.249 px) at ~1 ms more
COLUMN_THETA = np.pi / 4
#: the level's sigma from which the lift-off's share of it is refitted rather than taken
#: through the onset's linear gain. The response is linear: on the theory's exact rises the
#: gain holds to 3% out to 1 px of level and to 15% out to 3 px (tests/test_onset.py), and
#: on the study's frames the refit's shift and gain x sigma agree within 0.5% at sigma
#: 0.06-2.0 px; refits cost two fits (~2 ms each), so only the rare large sigma (a template
#: thickness the loop contradicts, layer_level.thickness_level_sigma) pays them
REFIT_LEVEL_SIGMA_PX = 0.5
#: passes of _clip_strays at most: a fit pulled by a run of strays sits between them and
#: the sheet, and each pass frees it of those now farthest off (the 12 px fibre below took 5)
STRAY_PASSES = 8


def liftoff_quintic(gray, table, u, v, direction, H_trace):
    """The older cubic-onset fit: heights in columns around the foot, quintic from a flat base."""
    up = 0.35 * H_trace
    foot = u[0]
    run_l = int(np.argmax(v >= up)) if np.any(v >= up) else len(v)
    reach_in = float(u[max(run_l - 1, 0)])
    u_cols = np.arange(foot - direction * 0.5 * H_trace, reach_in + direction * 1.0, direction * 1.0)
    ch = column_heights(gray, table, u_cols, v_max=up + 6, with_lower_layer=False)
    ok = (ch.rms < 4 * median(ch.rms)) & (ch.v < ONSET_WINDOW * H_trace)
    return fit_onset(ch.u[ok], ch.v[ok], direction)


def liftoff_elastica(gray, table, trace, xy, u, v, direction, H_trace, l_eg_px, solver="lm", loop_mass=None):
    """Lift-off from the local heavy elastica, fitted to the sheet where its height is read
    cleanly: column heights where the gap under the sheet is resolved (> 2 blur + 1 px;
    lower down a thin sheet's band and the table edge trade off and read ~0.25 px low) up
    to a tangent of COLUMN_THETA, the refined trace above. The contact itself, where the
    sheet merges with the layer, is extrapolated by the model: no height threshold is
    involved."""
    s = max(table.blur_px, 0.3)
    # the trace from the lift-off foot up to ELASTICA_THETA
    # the tangent's angle over chords of ~2k points: point-to-point angles of a noisy trace
    # spike past any limit long before the sheet does
    k = 4
    pad_u = np.concatenate([np.repeat(u[:1], k), u, np.repeat(u[-1:], k)])     # (np.pad's "edge",
    pad_v = np.concatenate([np.repeat(v[:1], k), v, np.repeat(v[-1:], k)])     # without its overhead)
    ang = np.arctan2(pad_v[2 * k:] - pad_v[:-2 * k], direction * (pad_u[2 * k:] - pad_u[:-2 * k]))
    steep = np.flatnonzero(ang > ELASTICA_THETA)
    stop = int(steep[0]) if steep.size else len(u)
    if stop < 8:
        stop = min(len(u), 8)
    tu, tv = u[:stop], v[:stop]
    tw = np.cos(np.clip(ang[:stop], 0, ELASTICA_THETA)) / TRACE_SIGMA_PX
    lam0 = 0.56 * H_trace if l_eg_px is None else l_eg_px / 1.9   # starting point only
    # a first contact from the cubic start of the series, x^3 = 6 lambda^2 v
    u0_guess = float(median(tu[:8] - direction * np.cbrt(6 * lam0**2 * np.clip(tv[:8], 0.1, None))))
    # the flat layer just before the contact: its own level and slope, read from column
    # heights. The global table line can be off here by a pixel or two (a short stretch of
    # visible layer, extrapolated), and a cubic onset turns a height offset into a contact
    # many pixels away; fitted only where the sheet surely lies flat, the baseline cannot
    # trade off with the onset (a jointly fitted tilt does, and was measured worse)
    flat_u = np.arange(u0_guess - direction * (0.45 * H_trace + 10), u0_guess - direction * 10.0,
                       direction * 1.0)
    # the substrate's joint line, checked on that stretch (re-read there only where it does
    # not fit: a local thickness is poorly determined, and a wrong one moves the level;
    # foldvision.layer_level)
    level = layer_reference(gray, table, flat_u, u0_guess, local_line=layer_line, loop_mass=loop_mass)
    if level.table is not table:
        table = level.table
        u, v = table.along(xy), table.height(xy)
        tu, tv = u[:stop], v[:stop]
    # column heights from the first guess up to where the sheet's tangent reaches
    # COLUMN_THETA (the trace above), where the gap under the sheet is resolved
    v_lo = 2.0 * s + 1.0
    steep_c = np.flatnonzero(ang[:stop] > COLUMN_THETA)
    j0 = min(int(steep_c[0]) if steep_c.size else stop, max(stop - 8, 0))
    tu_c, tv_c, tw_c = tu[j0:], tv[j0:], tw[j0:]
    uu, vv, ww = tu, tv, tw
    v_hi = float(tv_c[0])          # the trace may start well above its cut (trimmed feet)
    u_cols = np.arange(u0_guess - direction * 0.1 * H_trace, tu_c[0], direction * 1.0)
    if v_hi > v_lo + 0.5 and u_cols.size >= 3:
        ch = column_heights(gray, table, u_cols, v_max=v_hi + 4, with_lower_layer=False)
        good = (ch.rms < 4 * median(ch.rms)) & (ch.v > v_lo) & (ch.v < v_hi)
        if j0 > 0:
            # a column takes the strongest band in its window, which may be a fibre or a
            # speck: where the trace (which follows the sheet) runs, a column counts only
            # near it, within the sheet's half thickness, two blurs and a pixel
            order = np.argsort(direction * tu[:j0])
            dist = direction * ch.u
            on_trace = (dist >= direction * tu[0]) & (dist <= direction * tu[j0 - 1])
            v_tr = np.interp(dist, direction * tu[:j0][order], tv[:j0][order])
            near = np.abs(ch.v - v_tr) < 1.0 + 0.5 * table.thickness_px + 2.0 * s
            # before the trace's first point, below it (the rise is monotonic)
            good &= np.where(on_trace, near, ch.v < float(tv[0]))
            # and the trace's own points stand in where no column does
            cu = np.sort(direction * ch.u[good])
            k = np.clip(np.searchsorted(cu, direction * tu[:j0]), 1, max(cu.size - 1, 1))
            gap = np.full(j0, np.inf) if cu.size < 2 else np.minimum(
                np.abs(direction * tu[:j0] - cu[k - 1]), np.abs(direction * tu[:j0] - cu[k]))
            fill = gap > 1.5
            tu_c = np.concatenate([tu[:j0][fill], tu_c])
            tv_c = np.concatenate([tv[:j0][fill], tv_c])
            tw_c = np.concatenate([tw[:j0][fill], tw_c])
        uu = np.concatenate([ch.u[good], tu_c])
        vv = np.concatenate([ch.v[good], tv_c])
        ww = np.concatenate([np.full(int(good.sum()), 1.0 / COLUMN_SIGMA_PX), tw_c])
    # the free loop's length, for gravity's share of the shape when l_eg is not given: the
    # trace's arc length plus the stretches to either contact it does not reach
    arc = float(np.sum(np.hypot(np.diff(u), np.diff(v))))
    b_est = arc + abs(float(u[0]) - u0_guess) + float(v[0]) + float(v[-1])
    # the axial force's prior, centred where a fold's statics put it (onset.nu_fold_mean:
    # the end's friction and its height; centred on 0 it pulled nu up and the contact
    # ~0.1 px early on every thickness)
    fit_options = dict(u0_guess=u0_guess, lam_guess=lam0, l_eg_px=l_eg_px, weights=ww,
                       free_length=b_est, solver=solver,
                       nu_mean=nu_fold_mean(0.5 * table.thickness_px, b_est))
    on = fit_elastica_onset(uu, vv, direction, **fit_options)
    on, uu, vv, ww, fit_options = _clip_strays(on, uu, vv, ww, direction, fit_options,
                                               1.0 + 0.5 * table.thickness_px + s)
    # a large level error is propagated by refitting at the level moved by -+ its sigma
    # (onset.level_shifts: two more fits, ~4 ms); below REFIT_LEVEL_SIGMA_PX the fit's own
    # linear gain says the same (see there)
    if on.success and level.sigma_px > REFIT_LEVEL_SIGMA_PX:
        on = replace(on, level_shift=level_shifts(uu, vv, direction, on, level.sigma_px, **fit_options))
    return on, table, level


def _clip_strays(on, uu, vv, ww, direction, fit_options, tol_px):
    """The onset refitted without heights that lie off the fitted rise by more than
    ``tol_px`` (a pixel, the sheet's half thickness and one blur: the tolerance within which
    a column counts as on the trace, less the second blur that covers the trace's own
    lean; here a height is held against the fitted model, not against another reading),
    until none does.

    Why: a column reads the strongest band in its window, and a fibre or speck lying across
    the rise (brighter than a thin sheet) gives a run of columns on it, several px off the
    sheet. Where the trace covers the rise they are dropped against it; where the trace
    starts above COLUMN_THETA (a foot trimmed at a crossing fibre) nothing checks them, and
    weighted as heights read to 0.2 px they pull the contact many px (a 0.5 px sheet in a
    640 px frame, a fibre 12 px up: lift-off 15 px early at a stated 4.5). A sheet's own
    heights lie within a fraction of a pixel of the local elastica, so a height px off it
    is not the sheet's. At most a third of the heights are dropped (more off the rise means
    the fit itself is wrong, and dropping would only make it agree with itself)."""
    if not on.success:
        return on, uu, vv, ww, fit_options
    keep = np.ones(uu.size, bool)
    for _ in range(STRAY_PASSES):
        trial = keep & (np.abs(vv - on.height(uu)) <= tol_px)
        if trial.sum() == keep.sum() or trial.sum() < max(8, 2 * uu.size // 3):
            break
        refit = fit_elastica_onset(uu[trial], vv[trial], direction, start=on,
                                   **dict(fit_options, weights=fit_options["weights"][trial]))
        if not refit.success:
            break
        on, keep = refit, trial
    if keep.all():
        return on, uu, vv, ww, fit_options
    return on, uu[keep], vv[keep], ww[keep], dict(fit_options, weights=fit_options["weights"][keep])


def layer_line(gray, table, flat_u, u_ref) -> np.ndarray:
    """Height of the flat layer's centreline above the table line along ``flat_u``: a robust
    straight line (slope, offset at ``u_ref``); zero where too little of it is seen."""
    if flat_u.size < 10:
        return np.zeros(2)
    y, rms = layer_heights(gray, table, flat_u, step=0.1)
    x = flat_u - u_ref
    keep = np.isfinite(y) & (rms < 4 * median(rms))
    for _ in range(3):                 # clip fibres and specks lying on the layer
        if keep.sum() < 10:
            return np.zeros(2)
        c = np.polyfit(x[keep], y[keep], 1)
        r = y - np.polyval(c, x)
        mad = 1.4826 * median(np.abs(r[keep])) + 1e-3
        keep &= np.abs(r) < 3 * mad
    return c
