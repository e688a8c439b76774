"""The pixel grid's share in a band's edge (foldvision.band_phase) against exact
synthetic edges read by the real edge tracker, and its correction."""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import ndtr

from foldvision.band_edge import _edge_crossings
from foldvision.band_phase import _pixel_step, crossing_bias_rms, crossing_error, phase_corrected
from foldvision.kernels import Table


def _quad_step(x, sigma):
    """A Gaussian-blurred unit step (1 below 0) integrated over the pixel, by quadrature."""
    return quad(lambda y: ndtr(-y / sigma), x - 0.5, x + 0.5)[0]


def test_pixel_step_is_the_blurred_step_integrated_over_the_pixel():
    for sigma in (0.5, 1.0, 1.5):
        for x in (-2.2, -0.3, 0.0, 0.45, 1.7):
            assert _pixel_step(np.array([x]), sigma)[0] == pytest.approx(_quad_step(x, sigma), abs=1e-9)


@pytest.mark.parametrize("sigma", [0.5, 1.0])
def test_tracker_reads_a_flat_edge_with_the_predicted_phase_error(sigma):
    """A flat edge at 20 phases between pixel rows, rendered by quadrature (band below,
    background above), read by the tracker's own column crossings: the errors' rms over
    phase is crossing_bias_rms, and it is no rounding: 0.03 px at sigma 0.5, 0.01 at 1."""
    rows = np.arange(60.0)
    errs = []
    for ph in np.arange(20) / 20.0:
        edge_row = 30.0 + ph                      # the edge's row; the band lies below it
        col = np.array([_quad_step(edge_row - r, sigma) for r in rows])
        img = np.repeat(col[:, None], 8, axis=1).astype(np.float32)
        table = Table(row0=50.0, slope=0.0, thickness_px=20.0, blur_px=sigma, polarity=1, rms_px=0.0)
        e = _edge_crossings(img, table, np.array([3.0]), 5.0, 40.0, 0.5)[0]
        assert len(e) == 1
        errs.append(e[0] - (50.0 - edge_row))      # height of the crossing minus the true one
    rms = float(np.sqrt(np.mean(np.square(errs))))
    assert rms == pytest.approx(crossing_bias_rms(sigma), rel=0.05)
    assert rms > (0.02 if sigma == 0.5 else 0.007)


def _edge_reads(sigma, slope, phases=np.arange(20) / 20.0):
    """A straight edge (band below, background above) at each phase, rendered over each
    pixel's square of the blurred step (exact across the rows, _pixel_step, checked above
    against quadrature; 12-point Gauss-Legendre across the columns, where a sloped edge
    moves), read by the tracker's own column crossings at fractional columns: (table, u,
    measured heights, true heights)."""
    rows, cols = np.arange(60.0), np.arange(16.0)
    u = np.arange(3.0, 12.0) + 0.3
    gx, gw = np.polynomial.legendre.leggauss(12)
    out = []
    for ph in phases:
        row_at = lambda x: 30.0 + ph + slope * (x - 7.0)          # the edge's row at column x
        edge = row_at(cols[None, :, None] + 0.5 * gx[None, None, :])
        img = (0.5 * _pixel_step(edge - rows[:, None, None], sigma) @ gw).astype(np.float32)
        table = Table(row0=50.0, slope=0.0, thickness_px=20.0, blur_px=float(np.hypot(sigma, 12 ** -0.5)),
                      polarity=1, rms_px=0.0)
        e = [c[0] for c in _edge_crossings(img, table, u, 5.0, 45.0, 0.5)]
        out.append((table, u, np.array(e), 50.0 - row_at(u)))
    return out


@pytest.mark.parametrize("sigma, slope", [(0.5, 0.0), (0.5, 0.1), (1.0, 0.0), (1.0, 0.3)])
def test_correction_takes_the_phase_error_out(sigma, slope):
    """Exact edges at 20 phases: the tracker's crossings are off by up to 0.044 px at a PSF
    of 0.5 px, 0.015 px at 1 px; corrected with the table's blur (the edges' sigma in the
    frame, the pixel's width included) most of it is gone, sloped edges included."""
    raw, fixed = [], []
    for table, u, e, truth in _edge_reads(sigma, slope):
        raw.append(e - truth)
        fixed.append(phase_corrected(table, u, e, table.blur_px) - truth)
    raw, fixed = np.concatenate(raw), np.concatenate(fixed)
    assert np.abs(raw).max() > (0.012 if sigma == 1.0 else 0.03)
    # measured: rms 0.031 -> 0.004 px (PSF 0.5, slope 0 and 0.1), 0.010 -> 0.0005 (PSF 1,
    # flat) and -> 0.0036 at slope 0.3, where the pixel's width across a sloped edge is
    # taken as a box's variance, not exactly
    left = np.sqrt(np.mean(fixed ** 2)) / np.sqrt(np.mean(raw ** 2))
    assert left < (0.15 if slope <= 0.1 else 0.4)


def test_crossing_error_is_the_walk_over_the_pixel_profile():
    for sg in (0.5, 1.0):
        y = 30 + np.arange(40) / 40
        e = crossing_error(y, sg)
        assert np.sqrt(np.mean(e ** 2)) == pytest.approx(crossing_bias_rms(sg), rel=1e-9)
        assert e[0] == pytest.approx(0.0, abs=1e-12) and e[20] == pytest.approx(0.0, abs=1e-9)
    assert crossing_bias_rms(0.5) > crossing_bias_rms(1.0) > crossing_bias_rms(1.5) > 0
