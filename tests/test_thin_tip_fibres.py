"""The tip of a thin sheet with a fibre at its end: the fibre is not the sheet going on.

Loose fibres grow out of a sheet's edge (the renderer's distractors). One that rises from
the end, over the bare layer, keeps the upper band's amplitude up past the end, and one
that crosses the last pixels before it turns those columns' band to the opposite polarity;
either carried the amplitude step 5-8 px off the end on the vision study's thin frames
(seed 0, cases 1 and 115). Here the fibre is placed at the end of an exactly known fold
and the tip is held to the truth, measured on the renderer's own table line (the
contacts alone).
"""
from __future__ import annotations

import numpy as np
import pytest

from foldvision.bench import vision_study as vs
from foldvision.bench.vision import WANT
from foldvision.measure import measure_fold_frame
from foldvision.synth import render
from foldvision.synth.options import Curve


def _fibre_at_tip(kind: str, thickness: float, length: float = 10.0):
    """A make_fibres stand-in: one straight fibre of the sheet's grey at the end of the
    free part (the last curve), "rising" from the end away from the loop at 35 degrees
    over the bare layer, or "crossing" the sheet upright 4 px before the end."""
    def make(sheets, spec, size, rng):
        xy, _, level = sheets[-1]
        tip, prev = np.asarray(xy[-1], float), np.asarray(xy[-6], float)
        away = np.sign(tip[0] - prev[0]) or 1.0          # along the table, past the end
        s = np.linspace(0.0, length, 41)[:, None]
        if kind == "rising":
            a = np.radians(35.0)
            pts = tip + s * np.array([away * np.cos(a), -np.sin(a)])
        else:
            # 4 px back from the end along the sheet, from the layer up through the sheet
            k = np.argmin(np.abs(np.hypot(*(np.asarray(xy) - tip).T) - 4.0))
            foot = np.asarray(xy[k], float) + np.array([0.0, 2.0])
            pts = foot + s * np.array([0.0, -1.0])
        return [Curve(pts, thickness_px=thickness, intensity=level, cap="square")]
    return make


def _tip_error(monkeypatch, case, kind):
    if kind is not None:
        monkeypatch.setattr(render, "make_fibres", _fibre_at_tip(kind, 1.2))
    f = vs.render_case({**case, "fibres": 1 if kind else 0})
    assert f is not None
    return vs.study_frame(f, use_true_table=True)


CASES = [
    # thin sheets meeting the layer at an angle (gaps below delta_+), both polarities
    dict(thickness_px=0.55, l_eg_px=200.0, gap=1.40, polarity="bright", tilt_deg=2.0,
         noise_pct=1.0, psf_px=1.2, dust=0, contrast=0.35, seed=11),
    dict(thickness_px=0.8, l_eg_px=140.0, gap=1.70, polarity="dark", tilt_deg=-3.0,
         noise_pct=2.0, psf_px=1.0, dust=0, contrast=0.4, seed=12),
    dict(thickness_px=1.3, l_eg_px=120.0, gap=2.00, polarity="dark", tilt_deg=1.0,
         noise_pct=3.0, psf_px=0.8, dust=0, contrast=0.3, seed=13),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['thickness_px']}px")
def test_without_a_fibre_the_tip_is_within_a_pixel(monkeypatch, case):
    row = _tip_error(monkeypatch, case, None)
    assert row["status"] == "ok", row
    # a pixel: the blur and the end's cap (the step's stated systematic is 0.5 px)
    assert abs(row["tip_err_px"]) < 1.0, row


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['thickness_px']}px")
def test_a_fibre_rising_from_the_end_does_not_carry_the_tip(monkeypatch, case):
    """Past the end only the fibre's root, where its band and the sheet's still overlap
    (until they lie ~2.5 blurred widths apart, at its 35 degrees), can be taken for the
    sheet; the rest of it, however long, cannot (before: the tip at the fibre's far end,
    5-17 px off for fibres of 6-20 px)."""
    errs = []
    for length in (6.0, 12.0):
        monkeypatch.setattr(render, "make_fibres", _fibre_at_tip("rising", 1.2, length))
        f = vs.render_case({**case, "fibres": 1})
        row = vs.study_frame(f, use_true_table=True)
        assert row["status"] == "ok", row
        errs.append(row["tip_err_px"])
    root = 2.5 * np.hypot(case["psf_px"], case["thickness_px"]) / np.tan(np.radians(35.0))
    assert max(abs(e) for e in errs) < root, (errs, root)
    assert abs(errs[1] - errs[0]) < 1.0, errs


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['thickness_px']}px")
def test_a_fibre_across_the_last_pixels_does_not_end_the_sheet_there(monkeypatch, case):
    """A fibre standing across the sheet 4 px before its end: its columns read a band of
    the opposite polarity, which is not the sheet's absence (before: the tip 4.5 px short
    on the 0.55 px sheet)."""
    monkeypatch.setattr(render, "make_fibres", _fibre_at_tip("crossing", 1.2, 20.0))
    f = vs.render_case({**case, "fibres": 1})
    row = vs.study_frame(f, use_true_table=True)
    assert row["status"] == "ok", row
    # the fibre's own width and blur beside the end's pixel
    assert abs(row["tip_err_px"]) < 1.0 + 1.2 + case["psf_px"], row
