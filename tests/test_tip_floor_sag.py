"""The tip's two readings (the symmetric step's middle, the one-sided refit of the end's own
fall) differ both on a grazing end's sag and where something lies at the end; only the
second is a systematic the columns cannot resolve (tip_step.sag_bias).

A grazing end shares its columns with the layer ever more as it comes down: the upper
band's amplitude declines steadily to the end (a ramp), then falls over the blur. A fibre
lying on past the end adds a band of its own: the sheet's plateau, a blur-wide step where
the sheet ends, a shelf at the fibre's level, then its fall. The 1-D profiles below are
those two shapes with exact ends; the render is a grazing end drawn thicker than its
mechanics' end height (as the shipped sweeps are), with exact truth.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.special import ndtr

from foldvision import measure
from foldvision.bench import vision_study as vs
from foldvision.bench.vision import WANT
from foldvision.segment import find_table
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging
from foldvision.tip_step import fit_tip_step, sag_bias

BLUR = 0.9
END = 40.0


def _readings(u, a):
    """The two readings as measure._measure takes them (direction +1)."""
    w = max(BLUR, 0.5)
    sym = fit_tip_step(u, a, 1, END, half_window=18.0)
    step = fit_tip_step(u, a, 1, sym.u_end, half_window=18.0, width=w, before=2 * w + 1, after=np.inf)
    assert sym.success and step.success
    return sym, step, dict(width=w, half_window=18.0, before=2 * w + 1, after=np.inf)


def _noisy(a, seed, noise=0.01):
    """(at 0.01 of the plateau per column the 5-7 columns between the readings tell a ramp
    from a step; at 2-4 times that they often cannot, and the readings' difference stays)"""
    return a + np.random.default_rng(seed).normal(0.0, noise, a.size)


@pytest.mark.parametrize("seed", range(4))
def test_a_sag_gives_the_refits_own_offset_not_the_readings_difference(seed):
    u = np.arange(0.0, 70.0)
    # the plateau to 25 px before the end, then a steady decline to 0.3 of it at the end
    ramp = np.clip(1.0 - 0.7 * (u - (END - 15.0)) / 15.0, 0.3, 1.0)
    a = _noisy(ramp * ndtr((END - u) / BLUR), seed)
    sym, step, kw = _readings(u, a)
    assert sym.u_end < step.u_end - 1.0             # the sag drags the symmetric middle short
    bias = sag_bias(u, a, 1, step, sym, **kw)
    assert bias is not None
    # the flat-plateau refit reads a sag short, by less than the two readings differ
    assert bias < 0.0
    assert abs(bias) < step.u_end - sym.u_end
    # and that offset is what the refit's error on the exact profile is made of
    assert abs((step.u_end - END) - bias) < 0.5


@pytest.mark.parametrize("seed", range(4))
def test_a_shelf_past_the_end_keeps_the_two_readings(seed):
    u = np.arange(0.0, 70.0)
    shelf_end = END + 7.0                             # a fibre lying on past the end
    a = (0.45 + 0.55 * ndtr((END - u) / BLUR)) * ndtr((shelf_end - u) / BLUR)
    a = _noisy(a, seed)
    sym, step, kw = _readings(u, a)
    assert step.u_end > END + 3.0                     # the refit took the shelf's fall
    assert sag_bias(u, a, 1, step, sym, **kw) is None
    # the readings' difference, the stated systematic, then covers the miss at 2 sigma
    assert abs(step.u_end - END) <= 2.0 * abs(sym.u_end - step.u_end)


@pytest.mark.parametrize("gap,t_px,h_mm", [(2.4, 2.0, 0.1), (2.4, 2.8, 0.2)])
def test_grazing_render_tip_sigma_follows_its_error(monkeypatch, gap, t_px, h_mm):
    """A clean grazing end: the stated tip sigma covers the error at 2 sigma, and is never
    more than the readings' difference made it (the sag's offset replaces that only where the
    measured ramp reproduces the refit's reading; elsewhere the difference stays)."""
    calls = []
    real = measure.fit_tip_step

    def spy(*args, **kwargs):
        r = real(*args, **kwargs)
        calls.append(r)
        return r

    monkeypatch.setattr(measure, "fit_tip_step", spy)
    mpp, l_mm = 0.45, 80.0
    im = Imaging(size=(400, 720), mm_per_px=mpp, thickness_px=t_px, polarity="dark", tilt_deg=-2.0,
                 noise_pct=2.0, psf_sigma_px=0.8, background=0.78)
    img, row, _ = render_fold_frame(fold_for_gap(gap, h_mm / l_mm), l_mm, im, thickness_mm=h_mm,
                                    rng=np.random.default_rng(7))
    g = vs.to_gray_float(img)
    truth = pd.Series(row)
    r = measure.measure_fold_frame(g, want=WANT, table=find_table(g)[0])
    assert r.status == "ok", r.message
    sym, step = calls[0], calls[-1]
    err = vs._along_err(r.tip_xy, truth.tip_x_px, truth.tip_y_px, truth.table_slope)
    sigma = np.sqrt(r.delta_err**2 - r.liftoff_err**2)
    assert abs(err) <= 2.0 * sigma
    with_difference = np.hypot(np.hypot(step.u_err, measure.TIP_SYSTEMATIC_PX), sym.u_end - step.u_end)
    assert sigma <= with_difference + 1e-9
