"""An end landing at an angle below delta_+ has no dead length: its touch-down is its tip.

Just under BAND_MIN_PX the centreline chain reads a band's end; the columns near it sit
within a thickness of the layer and pass for a resting stretch. The touch-down's elastica
then has no resting shape to fit: its free fit put the contact hundreds of px past the
tip, and the error widened from it made b's stated sigma 140-190% of l_eg (vision study,
7.7-8 px bands at gaps 2.06-2.16). A contact the family extrapolates that far is no
location (resting_end): the touch-down is the tip, with the tip's error.
"""
from __future__ import annotations

import pytest

from foldvision.bench import vision_study as vs


@pytest.mark.parametrize("polarity, seed", [("dark", 1), ("bright", 2)])
@pytest.mark.parametrize("thickness", [6.5, 7.8])
def test_a_thick_end_landing_at_an_angle_keeps_the_tips_error(thickness, polarity, seed):
    case = dict(thickness_px=thickness, l_eg_px=150.0, gap=2.1, polarity=polarity, tilt_deg=1.5,
                noise_pct=2.0, psf_px=1.0, fibres=0, dust=0, contrast=0.4, seed=seed)
    f = vs.render_case(case)
    assert f is not None and float(f["truth"].dead_length_mm) == 0.0      # below delta_+
    row = vs.study_frame(f, use_true_table=True)
    assert row["status"] == "ok", row
    assert row["dead_px"] == 0.0
    # the touch-down is the tip: the step's stated error (its 0.5 px systematic and the fit)
    assert row["touch_sigma_px"] < 1.0, row
    # and b's stated error holds the truth
    assert abs(row["b_err_pct_l"]) < 2.0 * row["b_sigma_pct_l"], row
