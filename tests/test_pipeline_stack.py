"""Stack scenes through analyze: the plan, the tables and the fold_count contract."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from foldvision import columns as C
from foldvision.pipeline import plan_scene, run_scene
from foldvision.scene import SceneError, load_scene
from foldvision.synth.imaging import Imaging
from foldvision.synth.stack_scenes import stack_side_scene, stack_top_scene

CONTRACT = {"status", "success", "message", "n_folds", "view", "method", "L_over_l",
            "R_over_l", "sector_angle_deg", "per_fold_lengths_mm", "theory_bounds"}


def test_top_view_scene_counts_and_bounds(tmp_path):
    path = stack_top_scene(tmp_path / "top", folds=2, radius_mm=50.0, rotation_deg=70.0,
                           l_eg_mm=8.0, imaging=Imaging(size=(300, 420), mm_per_px=0.5),
                           seed=2)
    res = run_scene(path, tmp_path / "out", overlays=1)
    fc = res.summary["results"]["fold_count"]
    assert CONTRACT <= set(fc)
    assert (fc["status"], fc["success"], fc["n_folds"], fc["view"]) == ("ok", True, 2, "top")
    assert fc["sector_angle_deg"] == pytest.approx(90.0, abs=0.2)
    assert fc["R_over_l"] == pytest.approx(50.0 / 8.0, rel=0.01)
    assert fc["L_over_l"] is None and fc["per_fold_lengths_mm"] == []
    b = fc["theory_bounds"]
    assert b["n_min"] <= b["n_max"] and b["lower"] <= b["upper"]
    m = pd.read_csv(tmp_path / "out" / "measurements.csv")
    assert list(m.columns) == C.stack_columns({"fold_count"}, view="top", timed=False)
    assert not (tmp_path / "out" / "folds.csv").exists()
    assert res.summary["overlays"] == ["overlays/frame_00000.png"]


def test_side_view_scene_writes_folds(tmp_path):
    path = stack_side_scene(tmp_path / "side", folds=2, length_mm=215.0, l_eg_mm=12.0,
                            thickness_mm=0.5, gaps_over_l=[1.6, 2.0],
                            imaging=Imaging(size=(360, 800), mm_per_px=0.25), seed=3)
    res = run_scene(path, tmp_path / "out", overlays=0)
    fc = res.summary["results"]["fold_count"]
    assert (fc["status"], fc["n_folds"], fc["view"]) == ("ok", 2, "side")
    assert fc["L_over_l"] == pytest.approx(215.0 / 12.0)
    assert len(fc["per_fold_lengths_mm"]) == 2
    folds = pd.read_csv(tmp_path / "out" / "folds.csv")
    assert list(folds.columns) == C.fold_length_columns(l_eg=True)
    # invariants of the table (accuracy is tested on a well-resolved stack in
    # test_stack_side: ends landing short of delta_+, as here, land at an angle, which the
    # tangential touch-down model reads 6-10% long)
    assert (folds["fold_length_mm"] - folds["gap_mm"] - folds["b_mm"]).abs().max() < 1e-6
    assert (folds["fold_length_err_mm"] > 0).all() and (folds["b_mm"] > folds["gap_mm"]).all()
    assert sorted(fc["per_fold_lengths_mm"]) == pytest.approx(sorted(folds["fold_length_mm"]))
    assert sorted(folds["end"]) == ["left", "right"]
    # the summary says whether the count drawn lies within the theory's bounds for 215 mm
    assert fc["theory_bounds"]["admits"] is (fc["theory_bounds"]["n_min"] <= 2)


def test_no_l_eg_no_bounds(tmp_path):
    path = stack_top_scene(tmp_path / "top", folds=3, radius_mm=50.0, rotation_deg=10.0,
                           imaging=Imaging(size=(300, 420), mm_per_px=0.5), seed=4)
    plan = plan_scene(load_scene(path))
    assert not plan.runs("theory_bounds")
    fc = run_scene(path, tmp_path / "out", overlays=0).summary["results"]["fold_count"]
    assert fc["n_folds"] == 3 and fc["theory_bounds"] is None and fc["R_over_l"] is None


def test_unreadable_frame_is_a_row_and_the_count_still_agrees(tmp_path):
    path = stack_top_scene(tmp_path / "top", folds=1, radius_mm=50.0, rotation_deg=200.0,
                           imaging=Imaging(size=(300, 420), mm_per_px=0.5), seed=5)
    (path / "frame_0001.png").write_bytes(b"")
    res = run_scene(path, tmp_path / "out", overlays=0)
    m = res.measurements
    assert list(m["status"]) == ["ok", "empty_file"] and m["n_folds"].tolist() == [1, -1]
    assert res.summary["results"]["fold_count"]["n_folds"] == 1


def test_bad_view_is_a_scene_error_naming_the_key(tmp_path):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "scene.toml").write_text(
        'kind = "stack"\n[camera]\nmm_per_px = 0.1\n[stack]\nview = "front"\n')
    with pytest.raises(SceneError, match=r"\[stack\] view must be 'side' or 'top'"):
        load_scene(tmp_path / "s")
    (tmp_path / "s" / "scene.toml").write_text(
        'kind = "stack"\n[camera]\nmm_per_px = 0.1\n[stack]\nveiw = "top"\n')
    with pytest.raises(SceneError, match="did you mean 'view'"):
        load_scene(tmp_path / "s")


def test_plan_says_why(tmp_path):
    path = stack_top_scene(tmp_path / "top", folds=2, radius_mm=50.0, rotation_deg=0.0,
                           l_eg_mm=8.0, imaging=Imaging(size=(300, 420), mm_per_px=0.5))
    text = plan_scene(load_scene(path)).describe()
    assert "view = 'top'" in text and "a top view shows no U-turns" in text
    assert json.dumps(plan_scene(load_scene(path)).as_dict())


def test_frames_that_disagree_are_an_outcome_not_a_silent_number(tmp_path):
    from foldvision.pipeline.stack import fold_count_results

    path = stack_top_scene(tmp_path / "top", folds=2, radius_mm=50.0, rotation_deg=0.0,
                           l_eg_mm=8.0, imaging=Imaging(size=(300, 420), mm_per_px=0.5))
    scene = load_scene(path)
    plan = plan_scene(scene)
    table = pd.DataFrame({"frame": [0, 1, 2, 3], "file": list("abcd"),
                          "status": ["ok", "ok", "ok", "no_sheet"], "n_folds": [2, 3, 2, -1],
                          "sector_angle_deg": [90.1, 45.0, 89.9, float("nan")],
                          "sector_angle_err_deg": [0.1, 0.1, 0.1, float("nan")],
                          "radius_mm": [50.0, 50.0, 50.0, float("nan")]})
    fc = fold_count_results(table, C.empty_table(C.fold_length_columns(l_eg=True)), scene,
                            plan, "test")
    assert (fc["status"], fc["success"], fc["n_folds"]) == ("frames_disagree", False, 2)
    assert "2 fold(s) in 2" in fc["message"] and "3 fold(s) in 1" in fc["message"]
    assert fc["sector_angle_deg"] == pytest.approx(90.0)     # over the frames with the count
    none = fold_count_results(table.assign(status="no_sheet"), C.empty_table([]), scene, plan,
                              "test")
    assert (none["status"], none["n_folds"]) == ("no_ok_frames", None)
    assert "4 no_sheet" in none["message"]
