"""A band's contacts do not hang on the refined trace's sub-pixel details.

band_liftoff and band_tip start from the trace (its first / last third gives the level and
the half-thickness, a point on it the edge tracker's start), but what they measure is the
band's upper edge and end face in the frame. A trace shifted by 0.3 px along or across
itself, resampled at another spacing or a few points short at its ends is the same sheet:
the contacts must stay put to a small fraction of their stated sigma.

Why not exactly: the touch-down's window still starts at a trace point 2 t of arc before
the trace's end (a trace a few points shorter there drops a column or two at the window's
far end, the columns that pin lambda_T: on a resting 25 px band two columns moved the
touch-down by 0.3 of its ~0.9 px sigma; a window walked up to BAND_THETA instead, the
edge's own, put the flat-ends bench's touch-downs further off, 1.07 px median for 0.76),
the lift-off window's flat end is cut at a distance from the contact's first guess (a
median that moves with the level by a hundredth of a pixel, and now and then a column with
it), and the medians of level and width take other profiles where the trace's ends move.
Measured on these renders: up to 0.20 sigma (lift-off), 0.26 (touch-down), 0.07 (tip);
main's code (profiles at the trace's points, the tracker's columns at u_start + k from the
trace's first point, the lift-off window's top at that point, the face's rows from h)
moved them by up to 1.19, 0.66 and 0.66 sigma.
"""
from dataclasses import replace

import numpy as np
import pytest

from foldvision.band_onset import band_liftoff
from foldvision.band_tip import band_tip
from foldvision.io import to_gray_float
from foldvision.segment import find_table
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

MPP, L_EG = 0.2, 37.1          # l_eg = 185.5 px
#: the bound on a contact's move, in its stated sigmas (see the module docstring)
MAX_MOVE_SIGMA = 0.25
TOUCH_MOVE_SIGMA = 0.3


def _render(t_px, polarity, tilt, gap, seed):
    im = Imaging(size=(640, 1000), mm_per_px=MPP, thickness_px=t_px, polarity=polarity, tilt_deg=tilt,
                 noise_pct=3.0, psf_sigma_px=1.0, background=0.55 if polarity == "bright" else 0.78,
                 contrast=0.4, fibres=0, dust=0)
    img, row, _ = render_fold_frame(fold_for_gap(gap, t_px * MPP / L_EG), L_EG, im, thickness_mm=t_px * MPP,
                                    rng=seed)
    return to_gray_float(img), row


def _resampled(xy, spacing, start=0.0):
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    q = np.arange(start, s[-1] + 1e-9, spacing)
    return np.stack([np.interp(q, s, xy[:, 0]), np.interp(q, s, xy[:, 1])], 1)


def _shifted_across(xy, d):
    tng = np.gradient(xy, axis=0)
    tng /= np.hypot(*tng.T)[:, None]
    return xy + d * np.stack([-tng[:, 1], tng[:, 0]], 1)


def _perturbed(xy):
    sp = float(np.median(np.hypot(*np.diff(xy, axis=0).T)))
    return {"along 0.3 px": _resampled(xy, sp, 0.3), "across +0.3 px": _shifted_across(xy, 0.3),
            "across -0.3 px": _shifted_across(xy, -0.3), "spacing x0.7": _resampled(xy, 0.7 * sp),
            "spacing x1.6": _resampled(xy, 1.6 * sp), "3 points off each end": xy[3:-3],
            "1 + 2 points off the ends": xy[1:-2]}


def _contacts(g, table, xy, direction, H):
    on, lift_table = band_liftoff(g, table, xy, direction, H)
    assert on.success, on.message
    bt = band_tip(g, replace(table, thickness_px=lift_table.thickness_px), xy, -direction, l_eg_px=L_EG / MPP)
    assert bt.success, bt.message
    return on, bt


@pytest.mark.parametrize("t_px, polarity, tilt, gap, seed", [
    (12.0, "bright", 2.0, 1.5, 3),      # the end meets the layer at an angle
    (20.0, "dark", -1.0, 2.6, 4),       # a resting end: a touch-down fit
    (30.0, "bright", -3.0, 2.0, 5),
    (40.0, "bright", 1.0, 1.7, 6),
    (25.0, "bright", 0.0, 2.5, 8),      # resting, the layer along the pixel rows
])
def test_band_contacts_stay_put_when_the_trace_moves_by_a_fraction_of_a_pixel(t_px, polarity, tilt, gap, seed,
                                                                             loop_path):
    g, _ = _render(t_px, polarity, tilt, gap, seed)
    table = find_table(g)[0]
    xy, direction, H = loop_path(g, table)
    on, bt = _contacts(g, table, xy, direction, H)
    for name, p in _perturbed(xy).items():
        on2, bt2 = _contacts(g, table, p, direction, H)
        assert abs(on2.u0 - on.u0) < MAX_MOVE_SIGMA * on.u0_err, (name, on2.u0 - on.u0, on.u0_err)
        assert abs(bt2.touch_u - bt.touch_u) < TOUCH_MOVE_SIGMA * bt.touch_err, (name, bt2.touch_u - bt.touch_u,
                                                                               bt.touch_err)
        assert abs(bt2.u_tip - bt.u_tip) < MAX_MOVE_SIGMA * bt.u_err, (name, bt2.u_tip - bt.u_tip, bt.u_err)
        # the same band: its half-thickness within a few hundredths of a pixel
        assert on2.half_thickness == pytest.approx(on.half_thickness, abs=0.05)
