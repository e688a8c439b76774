"""l_eg from fold shapes: exact theory centrelines, noisy ones, rendered sweeps, bad input."""
from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from foldvision.fit.shape_l_eg import (ShapeFit, combine_frames, fit_shape_l_eg,
                                       theory_curve)
from foldvision.pipeline import plan_scene, run_scene
from foldvision.scene import load_scene
from foldvision.synth.imaging import Imaging
from foldvision.synth.scenes import fold_scene


@pytest.mark.parametrize("delta_over_l, t_mm", [(1.4, 0.0), (2.2, 0.0), (3.0, 0.4)])
def test_an_exact_theory_centreline_gives_its_l_back(delta_over_l, t_mm):
    l = 23.7
    xy = theory_curve(delta_over_l * l, l, t_mm)[::7]
    f = fit_shape_l_eg(xy[:, 0], xy[:, 1], delta_over_l * l, thickness_mm=t_mm)
    assert f.status == "ok", f.message
    assert f.l_eg_mm == pytest.approx(l, rel=1e-4)
    assert f.residual_mm < 1e-3 * l
    assert f.delta_over_l == pytest.approx(delta_over_l, rel=1e-4)


def test_mirrored_centreline_gives_the_same_l():
    xy = theory_curve(40.0, 20.0)[::5]
    a = fit_shape_l_eg(xy[:, 0], xy[:, 1], 40.0)
    b = fit_shape_l_eg(-xy[:, 0], xy[:, 1], 40.0)
    assert a.l_eg_mm == pytest.approx(b.l_eg_mm, rel=1e-6)


def test_noisy_centrelines_bracket_the_truth():
    rng = np.random.default_rng(3)
    l, fits = 30.0, []
    for d in (1.5, 1.8, 2.1, 2.4):
        xy = theory_curve(d * l, l)[::4]
        xy = xy + rng.normal(0, 0.05, xy.shape)          # 0.05 mm, ~0.2% of l
        fits.append(fit_shape_l_eg(xy[:, 0], xy[:, 1], d * l, correlation_mm=0.2))
    assert all(f.success for f in fits)
    for f in fits:
        assert f.ci_mm[0] < f.l_eg_mm < f.ci_mm[1]
        assert abs(f.l_eg_mm - l) < 0.01 * l
    comb = combine_frames(fits)
    assert comb.success and comb.n_frames == 4
    assert comb.ci_mm[0] < l < comb.ci_mm[1]
    # the weighted mean lies within the frames' range
    assert min(f.l_eg_mm for f in fits) <= comb.l_eg_mm <= max(f.l_eg_mm for f in fits)


def test_combination_weights_and_scatter():
    fits = [ShapeFit("ok", "", 10.0, 0.1, (9.8, 10.2)), ShapeFit("ok", "", 11.0, 0.2, (10.6, 11.4)),
            ShapeFit("at_bound", "", 50.0, 1.0)]
    comb = combine_frames(fits)
    w = np.array([100.0, 25.0])
    assert comb.l_eg_mm == pytest.approx((10.0 * w[0] + 11.0 * w[1]) / w.sum())
    assert comb.n_frames == 2                             # the at_bound frame left out
    assert comb.l_eg_err_mm >= 1 / np.sqrt(w.sum())
    assert not combine_frames([ShapeFit("bad_input", "")]).success


def test_bad_input():
    assert fit_shape_l_eg(np.arange(5.0), np.zeros(5), 10.0).status == "bad_input"
    assert fit_shape_l_eg(np.arange(50.0), np.zeros(50), -1.0).status == "bad_input"
    with pytest.raises(ValueError, match="x_mm and y_mm"):
        fit_shape_l_eg(np.zeros(20), np.zeros(21), 10.0)
    # a straight line is no fold: whatever l, it does not fit, and says so
    f = fit_shape_l_eg(-np.linspace(0, 30, 60), np.zeros(60), 30.0)
    assert f.residual_mm > 1.0 or not f.success


SMALL = Imaging(size=(300, 560), mm_per_px=0.1, thickness_px=1.5, noise_pct=1.0)


def _strip_sheet(scene_dir):
    toml = (scene_dir / "scene.toml").read_text()
    (scene_dir / "scene.toml").write_text(re.sub(r"\n\[sheet\]\n(?:[^\[\n].*\n)*", "\n", toml))


def test_analyze_infers_l_eg_from_rendered_folds_without_sheet(tmp_path):
    l_eg = 9.0                                        # 90 px
    path = fold_scene(tmp_path / "f", [1.5, 2.0, 2.3], l_eg_mm=l_eg, imaging=SMALL, seed=5)
    _strip_sheet(path)
    scene = load_scene(path)
    assert scene.sheet.l_eg_mm is None
    assert plan_scene(scene).runs("fit_l_eg")
    res = run_scene(scene, tmp_path / "out", overlays=0)
    fit = res.summary["results"]["l_eg_fit"]
    assert fit["status"] == "ok" and fit["success"], fit["message"]
    assert fit["l_eg_mm"] == pytest.approx(l_eg, rel=0.01)
    assert fit["l_eg_ci_mm"][0] < fit["l_eg_mm"] < fit["l_eg_ci_mm"][1]
    assert fit["n_frames"] >= 2 and fit["residual_px"] is not None
    m = pd.read_csv(tmp_path / "out" / "measurements.csv")
    for col in ("l_eg_fit_mm", "l_eg_fit_err_mm", "shape_residual_mm"):
        assert col in m
    ok = m[m["status"] == "ok"]
    assert np.all(np.abs(ok["l_eg_fit_mm"] / l_eg - 1) < 0.02)
    # the fit never feeds back: b and delta are the kernel's, not the theory's
    assert not any(c.endswith("_over_l") for c in m.columns)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["results"]["l_eg_fit"]["l_eg_mm"] == pytest.approx(fit["l_eg_mm"])


def test_with_l_eg_given_the_fit_is_not_run(tmp_path):
    path = fold_scene(tmp_path / "f", [2.0], l_eg_mm=9.0, imaging=SMALL, seed=6)
    plan = plan_scene(load_scene(path))
    stage = next(s for s in plan.stages if s.name == "fit_l_eg")
    assert not stage.runs and "l_eg given" in stage.reason
