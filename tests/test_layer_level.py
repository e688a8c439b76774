"""The flat layer's level near a contact (foldvision.layer_level): the free loop's
cross-section signal, and a template thickness it contradicts entering the level's error.

Truth is exact: a blurred band drawn with a known thickness and contrast, and fold frames
rendered from the theory's shapes (foldvision.synth) with the renderer's own table line.
"""
from dataclasses import replace

import numpy as np
import pytest
from scipy.special import ndtr

from foldvision.io import to_gray_float
from foldvision.kernels import Table
from foldvision.layer_level import (LOOP_THICKNESS_SD, LOOP_THICKNESS_SD_PX, loop_signal,
                                    thickness_level_sigma)
from foldvision.measure import measure_fold_frame
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

L_EG_MM, MPP = 37.1, 0.2


def _table(thickness, levels=(0.78, 0.5, 0.42), blur=1.0):
    return Table(row0=300.0, slope=0.0, thickness_px=thickness, blur_px=blur, polarity=-1,
                 rms_px=0.0, levels=levels, layer_columns=(0.0, 100.0))


def _arc_signal(t, contrast, blur, noise=0.0, seed=0):
    """A residual image holding a half circle of radius 120 px (the free loop) whose band
    of thickness t carries ``contrast`` over the background, blurred by ``blur``; its
    centreline points; a constant offset as a grey closing leaves over noise."""
    yy, xx = np.mgrid[0:320, 0:400].astype(float)
    cx, cy, R = 200.0, 300.0, 120.0
    d = np.hypot(xx - cx, yy - cy) - R                       # signed distance to the centreline
    band = ndtr((d + 0.5 * t) / blur) - ndtr((d - 0.5 * t) / blur)
    rng = np.random.default_rng(seed)
    img = contrast * band + 0.01 + noise * rng.standard_normal(band.shape)
    a = np.linspace(np.pi * 0.98, np.pi * 0.02, 400)
    xy = np.stack([cx + R * np.cos(a), cy - R * np.sin(a)], 1)
    return img.astype(np.float32), xy


@pytest.mark.parametrize("t, blur", [(0.6, 1.4), (1.1, 1.4), (4.0, 1.0), (20.0, 1.2)])
def test_loop_signal_is_thickness_times_contrast_whatever_the_blur(t, blur):
    contrast = 0.28
    img, xy = _arc_signal(t, contrast, blur, noise=0.01)
    m = loop_signal(img, (0, 0), xy, _table(t, blur=blur))
    # blur-invariant: the band's integral is t * contrast, under the blur as above it
    assert m == pytest.approx(t * contrast, rel=0.03, abs=0.01)


def test_loop_signal_does_not_take_the_window_for_signal():
    # a template far thicker than the sheet widens the window (0.5 t + 4 blurs): the
    # baseline left by the background filter must not be summed over it
    img, xy = _arc_signal(1.08, 0.28, 1.4)
    assert loop_signal(img, (0, 0), xy, _table(5.94, blur=1.6)) == pytest.approx(1.08 * 0.28, rel=0.03)


def test_loop_signal_needs_a_loop_clear_of_the_layer():
    img, xy = _arc_signal(1.0, 0.3, 1.0)
    flat = xy.copy()
    flat[:, 1] = 299.0                  # every point within the layer's band
    assert np.isnan(loop_signal(img, (0, 0), flat, _table(1.0)))


def test_thickness_term_vanishes_where_template_and_loop_agree():
    levels = (0.78, 0.5, 0.42)
    contrast = abs(levels[1] - levels[0])
    for t in (0.6, 2.0, 8.0, 30.0):
        sd = LOOP_THICKNESS_SD * t + LOOP_THICKNESS_SD_PX
        # anywhere within twice the loop's own error: nothing added
        for t_read in (t - 1.9 * sd, t, t + 1.9 * sd):
            assert thickness_level_sigma(_table(max(t_read, 0.05), levels), t * contrast) == 0.0
    assert thickness_level_sigma(_table(2.0, levels), float("nan")) == 0.0
    assert thickness_level_sigma(_table(2.0, levels), None) == 0.0


def test_thickness_term_is_half_the_disagreement_beyond_the_loops_error():
    # case 193 of the study: a 1.08 px dark sheet on a table of its grey, read 5.94 px
    # thick with the sheet's grey taken for the table's; the loop's signal over that
    # template's contrast says 0.87 px
    levels = (0.767, 0.405, 0.41)
    t_loop = 0.874
    sd = LOOP_THICKNESS_SD * t_loop + LOOP_THICKNESS_SD_PX
    got = thickness_level_sigma(_table(5.94, levels), t_loop * abs(levels[1] - levels[0]))
    assert got == pytest.approx(0.5 * (5.94 - t_loop - 2 * sd))
    assert got > 1.5                    # the line was 3.1 px off; the check saw 0.3 px


def _dark_frame(gap=1.55, t_px=1.1, psf=1.4, seed=5):
    im = Imaging(size=(400, 720), mm_per_px=MPP, thickness_px=t_px, tilt_deg=-1.3, polarity="dark",
                 noise_pct=0.5, psf_sigma_px=psf, background=0.78, contrast=0.28)
    sol = fold_for_gap(gap, t_px * MPP / L_EG_MM)
    img, row, _ = render_fold_frame(sol, L_EG_MM, im, thickness_mm=t_px * MPP, rng=seed)
    true = Table(row0=float(row["table_row_at_col0_px"]), slope=float(row["table_slope"]),
                 thickness_px=t_px, blur_px=psf, polarity=-1, rms_px=0.0,
                 levels=(float(im.background), float(im.sheet_intensity), float(im.table_intensity)),
                 layer_columns=(0.0, float(row["liftoff_x_px"])))
    return to_gray_float(img), row, true


def _liftoff_error(r, row, table):
    d = np.asarray(r.liftoff_xy) - np.array([row["liftoff_x_px"], row["liftoff_y_px"]])
    return float((d[0] + table.slope * d[1]) / np.hypot(1.0, table.slope))


@pytest.fixture(scope="module")
def dark_frame():
    return _dark_frame()


def test_a_thickness_the_loop_contradicts_widens_the_liftoff_error_to_cover_it(dark_frame):
    gray, row, true = dark_frame
    right = measure_fold_frame(gray, want={"b", "delta"}, table=true)
    assert right.ok, right.message
    err_right = _liftoff_error(right, row, true)
    assert abs(err_right) < 2 * right.liftoff_err
    # the template of case 193: the layer read 5 px thick with the sheet's grey taken for
    # the table's, its top edge on the true one (the centre (5 - 1.1) / 2 px low)
    t_read = 5.0
    wrong = replace(true, thickness_px=t_read, row0=true.row0 + 0.5 * (t_read - true.thickness_px),
                    levels=(true.levels[0], true.levels[2], true.levels[2]))
    r = measure_fold_frame(gray, want={"b", "delta"}, table=wrong)
    assert r.ok, r.message
    err = _liftoff_error(r, row, true)
    assert abs(err) > 5.0                                # the wrong level moves the contact
    assert abs(err) < 2 * r.liftoff_err                  # and the stated error says so
    assert r.extras["layer_level"]["sigma_px"] > 1.0
    # a level sigma that large is propagated by refits (liftoff.REFIT_LEVEL_SIGMA_PX): the
    # contact moves back as the level drops and forward as it rises, and the larger shift
    # is in the stated error
    lo, hi = r.extras["layer_level"]["liftoff_shift_px"]
    towards_loop = r.extras["direction"]            # +1: the sheet rises towards +u
    assert towards_loop * lo < 0 < towards_loop * hi
    assert r.liftoff_err >= max(abs(lo), abs(hi))
    # the right template's error is not inflated by it
    assert right.extras["layer_level"]["sigma_px"] < 0.4
