"""The fold kernel's centreline and height. The contacts, b and delta are asserted in
tests/test_contacts.py, the local onset model against the theory in tests/test_onset.py.
"""
import numpy as np
import pytest
from scipy.interpolate import interp1d
from scipy.spatial import cKDTree

from foldvision.centerline import trace_loop
from foldvision.io import to_gray_float
from foldvision.measure import measure_fold_frame
from foldvision.segment import find_table
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

L_EG = 37.1


def _frame(t_px, tilt, polarity, noise, delta=1.7, fibres=0):
    im = Imaging(size=(720, 1100), mm_per_px=0.25, thickness_px=t_px, tilt_deg=tilt,
                 polarity=polarity, noise_pct=noise, fibres=fibres, dust=2,
                 background=0.6 if polarity == "bright" else 0.78)
    sol = fold_for_gap(delta, t_px * 0.25 / L_EG)
    img, row, cl = render_fold_frame(sol, L_EG, im, thickness_mm=None, rng=5)
    return to_gray_float(img), row, cl


@pytest.mark.parametrize("t_px, tilt, polarity, noise, tol", [
    (2.2, 0.0, "dark", 1.0, 0.1), (2.2, 2.0, "dark", 3.0, 0.15), (9.0, -2.0, "dark", 3.0, 0.25),
])
def test_centreline_lies_on_the_truth(t_px, tilt, polarity, noise, tol):
    g, row, cl = _frame(t_px, tilt, polarity, noise)
    table, msg = find_table(g)
    assert table is not None, msg
    assert table.polarity == (-1 if polarity == "dark" else 1)
    assert np.degrees(np.arctan(table.slope)) == pytest.approx(tilt, abs=0.05)
    trace, msg = trace_loop(g, table)
    assert trace is not None, msg
    truth = np.stack([cl["x_px"], cl["y_px"]], 1)
    dense = interp1d(np.linspace(0, 1, len(truth)), truth, axis=0)(np.linspace(0, 1, 20000))
    d, _ = cKDTree(dense).query(trace.xy)
    assert np.sqrt(np.mean(d**2)) < tol
    # the traced loop spans most of the sheet between the feet
    assert len(trace.xy) > 0.6 * row["b_mm"] / 0.25


def test_height_within_a_third_of_a_percent_of_l_eg():
    g, row, _ = _frame(2.2, 1.0, "dark", 2.0)
    r = measure_fold_frame(g, want={"H"})
    assert r.ok, r.message
    assert abs(r.H_px * 0.25 - row["H_mm"]) / L_EG < 0.003


def test_frame_without_a_sheet_is_a_status_not_an_exception():
    blank = np.full((480, 640), 0.7, np.float32)
    r = measure_fold_frame(blank, want={"H", "b"})
    assert not r.ok and r.status in ("no_table", "no_sheet")
    assert np.isnan(r.H_px)


def test_a_band_a_third_of_the_loop_high_is_measured_from_its_upper_edge():
    # a 40 px band on a 185 px l_eg (the bench's range end): heights below its thickness
    # merge with the layer's band, so the centreline onset is unseen (this frame ended
    # no_liftoff); the band's upper edge is not hidden, and foldvision.band_onset reads the
    # contact from it (more cases in tests/test_band_contacts.py)
    t_px, mpp, l_eg = 40.0, 0.2, 37.1
    im = Imaging(size=(600, 900), mm_per_px=mpp, thickness_px=t_px, polarity="bright",
                 tilt_deg=1.0, noise_pct=3.0, psf_sigma_px=0.8, background=0.55, contrast=0.4)
    img, row, _ = render_fold_frame(fold_for_gap(1.7, t_px * mpp / l_eg), l_eg, im,
                                    thickness_mm=t_px * mpp, rng=3)
    r = measure_fold_frame(to_gray_float(img), want={"b", "delta"})
    assert r.ok, r.message
    assert abs(r.b_px * mpp - row["b_mm"]) / l_eg < 0.01
    assert abs(r.delta_px * mpp - row["delta_mm"]) / l_eg < 0.01
    assert r.H_px == pytest.approx(row["H_mm"] / mpp, rel=0.003 * l_eg / row["H_mm"])
