"""The lower layer's line: the joint fit on exact profiles, and find_table on rendered folds
(a dark sheet on a table of nearly its grey, a thick band at 5 degrees)."""
import numpy as np
import pytest
from scipy.special import ndtr

from foldvision.io import to_gray_float
from foldvision.segment import find_table
from foldvision.substrate import fit_layer_line
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging


def _profiles(rng, *, a=100.3, b=0.02, t=3.0, s=1.1, n_cols=40, noise=0.01, S=0.2, T=0.45):
    cols = np.arange(n_cols) * 16.0 + 8.0
    x_mid = 0.5 * (cols[0] + cols[-1])
    centre = a + b * (cols - x_mid)
    rows = np.round(centre)[:, None] + np.arange(-15, 16)[None, :]
    B = 0.8 + 0.05 * np.sin(cols / 90.0)              # illumination varies along the table
    Ss = S + 0.03 * np.cos(cols / 70.0)
    Tt = T + 0.02 * np.sin(cols / 50.0)
    pt = ndtr((rows - (centre[:, None] - t / 2)) / s)
    pb = ndtr((rows - (centre[:, None] + t / 2)) / s)
    Y = B[:, None] * (1 - pt) + Ss[:, None] * (pt - pb) + Tt[:, None] * pb
    return Y + rng.normal(0, noise, Y.shape), rows, cols, x_mid


def test_joint_fit_recovers_line_thickness_and_blur_from_exact_profiles():
    # noise 0.002 of a 0.6 contrast: the Cramer-Rao sd is 0.003 px on the line, 0.015 px on
    # t, 0.004 px on sigma (from the fit's Jacobian); tolerances are 4 sd
    rng = np.random.default_rng(0)
    Y, rows, cols, x_mid = _profiles(rng, noise=0.002)
    fit = fit_layer_line(Y, rows, cols, x_mid=x_mid, a0=101.0, b0=0.0, t0=2.0, s0=0.8)
    assert fit.success and fit.message == "converged", fit.message
    assert fit.a == pytest.approx(100.3, abs=0.012)
    assert fit.b == pytest.approx(0.02, abs=3e-5)
    assert fit.thickness == pytest.approx(3.0, abs=0.06)
    assert fit.sigma == pytest.approx(1.1, abs=0.016)
    assert fit.used.all()


def test_columns_with_something_else_in_the_window_are_dropped():
    rng = np.random.default_rng(1)
    Y, rows, cols, x_mid = _profiles(rng)
    Y[5:8, 3:9] -= 0.3                                 # a foot of the loop, a speck
    fit = fit_layer_line(Y, rows, cols, x_mid=x_mid, a0=100.0, b0=0.0, t0=3.0, s0=1.0)
    assert not fit.used[5:8].any() and fit.used[:5].all() and fit.used[8:].all()
    assert fit.a == pytest.approx(100.3, abs=0.03)


def test_a_hidden_bottom_edge_takes_the_thickness_from_the_prior():
    # sheet grey = table grey: only the top edge shows, and the line is the top edge + t/2
    rng = np.random.default_rng(2)
    Y, rows, cols, x_mid = _profiles(rng, S=0.45, T=0.45, t=2.2)
    fit = fit_layer_line(Y, rows, cols, x_mid=x_mid, a0=100.3, b0=0.02, t0=2.2, s0=1.1,
                         t_prior=(2.2, 0.25 * 2.2 + 0.3))
    assert fit.thickness == pytest.approx(2.2, abs=0.1)
    assert fit.a == pytest.approx(100.3, abs=0.06)
    # where both edges show and the data fix t far better than the prior, a prior 1 px off
    # moves it by (sd_data / sd_prior)^2 of that: 0.015 px here
    Y2, rows2, cols2, _ = _profiles(rng, t=3.0, noise=0.002)
    fit2 = fit_layer_line(Y2, rows2, cols2, x_mid=x_mid, a0=100.3, b0=0.02, t0=3.0, s0=1.1,
                          t_prior=(2.0, 0.25 * 2.0 + 0.3))
    assert fit2.thickness == pytest.approx(3.0, abs=0.1)


def _fold(t_px, polarity, tilt, noise, psf, delta=1.8, fibres=0):
    mpp, l_eg = 0.25, 37.1
    im = Imaging(size=(720, 1100), mm_per_px=mpp, thickness_px=t_px, polarity=polarity,
                 tilt_deg=tilt, noise_pct=noise, psf_sigma_px=psf, fibres=fibres, dust=2,
                 contrast=0.4, background=0.55 if polarity == "bright" else 0.78)
    img, row, _ = render_fold_frame(fold_for_gap(delta, t_px * mpp / l_eg), l_eg, im,
                                    thickness_mm=t_px * mpp, rng=7)
    return to_gray_float(img), row


def _line_error_at(table, row, col):
    true = row["table_row_at_col0_px"] + row["table_slope"] * col
    return table.row0 + table.slope * col - true


@pytest.mark.parametrize("t_px, polarity, tilt, noise, psf, tol", [
    # a dark sheet (grey 0.38) on a table of 0.42: the layer's bottom edge is in the noise
    (2.2, "dark", 2.0, 5.0, 1.5, 0.3),
    (9.0, "dark", -5.0, 3.0, 0.8, 0.15),
])
def test_table_line_at_the_fold(t_px, polarity, tilt, noise, psf, tol):
    g, row = _fold(t_px, polarity, tilt, noise, psf, fibres=3)
    table, msg = find_table(g)
    assert table is not None, msg
    assert table.polarity == -1
    assert np.degrees(np.arctan(table.slope)) == pytest.approx(tilt, abs=0.05)
    for col in (row["liftoff_x_px"], row["tip_x_px"]):
        assert abs(_line_error_at(table, row, col)) < tol


def test_no_table_in_a_blank_frame_is_a_reason_not_an_exception():
    table, msg = find_table(np.full((300, 500), 0.6, np.float32))
    assert table is None and msg.startswith("no_table")
