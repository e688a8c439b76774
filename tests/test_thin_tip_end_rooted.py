"""A fibre rooted at a thin sheet's end and rising from it (study case 1's kind).

Within a blur of the height the end came down to, the fibre and the sheet are one band in
a column, so the amplitude's step falls where the fibre has risen clear, pixels past the
end. The sheet, once down on the layer, never rises again: it ended between its lowest
point and that fall, and the tip's stated error must hold the whole stretch
(tip_step.rooted_span). Own renders: the theory's fold with one straight fibre drawn from
the tip (not a study draw), against the renderer's exact tip, on its table line.
"""
from __future__ import annotations

import numpy as np
import pytest

from foldvision.bench import vision_study as vs
from foldvision.bench.vision import WANT
from foldvision.measure import measure_fold_frame
from foldvision.synth import fold_scenes
from foldvision.synth.options import Curve


def _render(monkeypatch, *, thickness, psf, polarity, seed, fibre_deg, fibre_px=14.0, fibre_t=1.0):
    """The study's renderer for one case, with a fibre from the end's tip rising away from
    the loop at ``fibre_deg`` above the layer (None: no fibre)."""
    plain = fold_scenes._fold_curves

    def with_fibre(sol, l_eg_mm, layout, imaging, t_px, n_points=2000):
        curves, free_px = plain(sol, l_eg_mm, layout, imaging, t_px, n_points)
        if fibre_deg is None:
            return curves, free_px
        tip, before = free_px[-1], free_px[-20]
        away = np.sign(tip[0] - before[0])                  # along the table, past the end
        a = np.radians(fibre_deg)
        s = np.linspace(0.0, fibre_px, 60)[:, None]
        # image rows grow downwards: rising is -y
        xy = tip[None, :] + s * np.array([away * np.cos(a), -np.sin(a)])[None, :]
        fib = Curve(xy, thickness_px=fibre_t, intensity=imaging.sheet_intensity, cap="square")
        return curves + [fib], free_px

    monkeypatch.setattr(fold_scenes, "_fold_curves", with_fibre)
    case = dict(thickness_px=thickness, l_eg_px=200.0, gap=1.32, polarity=polarity, tilt_deg=2.0,
                noise_pct=1.0, psf_px=psf, fibres=0, dust=0, contrast=0.35, seed=seed)
    f = vs.render_case(case)
    assert f is not None
    return f


def _tip(f):
    """(the tip's offset past the true end along the table, px; its stated error)."""
    tr = f["truth"]
    r = measure_fold_frame(f["gray"], want=WANT, table=f["true_table"])
    assert r.status == "ok", r.message
    past = vs._along_err(r.tip_xy, tr.tip_x_px, tr.tip_y_px, tr.table_slope) \
        * np.sign(tr.tip_x_px - tr.liftoff_x_px)
    tip_err = float(np.sqrt(max(r.delta_err**2 - r.liftoff_err**2, 0.0)))
    return past, tip_err


@pytest.mark.parametrize("fibre_deg", [25.0, 40.0])
@pytest.mark.parametrize("polarity, seed", [("bright", 3), ("dark", 4)])
@pytest.mark.parametrize("thickness, psf", [(0.5, 1.35), (0.7, 1.2), (1.0, 0.8), (1.4, 1.0)])
def test_a_fibre_rooted_at_the_end_is_held_by_the_tips_error(monkeypatch, thickness, psf, polarity, seed,
                                                             fibre_deg):
    # (the step alone read these ends 2.2-5.9 px past the truth at 0.5-0.65 px of stated
    # error; the frame must stay a measurement: a fibre lying low past the end is not the
    # sheet going on, _tip asserts "ok")
    f = _render(monkeypatch, thickness=thickness, psf=psf, polarity=polarity, seed=seed, fibre_deg=fibre_deg)
    past, err = _tip(f)
    # the truth lies within the stated 2 sigma
    assert abs(past) < 2.0 * err, (past, err)


@pytest.mark.parametrize("polarity, seed", [("bright", 3), ("dark", 4)])
def test_without_a_fibre_the_end_and_its_error_stay_the_steps(monkeypatch, polarity, seed):
    f = _render(monkeypatch, thickness=0.5, psf=1.35, polarity=polarity, seed=seed, fibre_deg=None)
    past, err = _tip(f)
    assert abs(past) < 2.0 * err, (past, err)
    # nothing rises from a clean end: the step's own error (its fit and the 0.5 px
    # systematic), not a stretch's
    assert err < 1.0, err
