"""``foldvision analyze`` on cantilever scenes: the real photograph, the synthetic strip, bad
frames, the plan's reasons, the options the kernel gets from the Scene, and the columns."""
import json
import math
import re
import shutil
import tomllib
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from foldvision import columns as C
from foldvision.cantilever import CantileverFrameResult
from foldvision.cli import main
from foldvision.pipeline import plan_scene, run_scene
from foldvision.scene import SceneError, load_scene

SAMPLES = Path(__file__).resolve().parents[1] / "sample_frames"
REAL = SAMPLES / "bendstiff_cantilever"
SYNTH = SAMPLES / "cantilever_synthetic"
#: what phbroberg/bendstiff reports for the real photograph (sample_frames README)
REFERENCE_PEIRCE_N_M = 0.0579
UNITS = ("_mm", "_mm2", "_mm3", "_s", "_m_s", "_per_mm", "_over_l", "_over_l2", "_deg", "_px",
         "_N_m")


def synth_l_eg_mm() -> float:
    """The synthetic strip's l_eg: in [meta] and truth.csv, deliberately not in [sheet]."""
    raw = tomllib.loads((SYNTH / "scene.toml").read_text())
    assert "l_eg_mm" not in raw["sheet"]
    truth = pd.read_csv(SYNTH / "truth.csv")
    assert np.allclose(truth["l_eg_mm"], raw["meta"]["l_eg_mm"])
    return float(raw["meta"]["l_eg_mm"])


def copy_scene(tmp_path, files=("frame_0000.png",), toml=None) -> Path:
    """A copy of the synthetic scene with only ``files``; ``toml`` edits its scene.toml."""
    dst = tmp_path / "scene"
    dst.mkdir()
    for name in files:
        shutil.copy(SYNTH / name, dst / name)
    text = (SYNTH / "scene.toml").read_text().split("[meta]")[0]
    (dst / "scene.toml").write_text(toml(text) if toml else text)
    return dst


def test_real_photo_through_analyze(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["analyze", str(REAL), "--out", str(out), "--overlays", "1"]) == 0
    assert "1 ok" in capsys.readouterr().out
    table = pd.read_csv(out / "measurements.csv")
    assert len(table) == 1
    row = table.iloc[0]
    assert row["status"] == "ok", row["message"]
    assert row["peirce_rigidity_N_m"] == pytest.approx(REFERENCE_PEIRCE_N_M, rel=0.03)
    # the reference tool's free end, (227.4, -102.2) mm below the clamp, and its L
    assert abs(row["tip_x_mm"] - 227.4) < 2.0 and abs(row["tip_y_mm"] + 102.2) < 2.0
    assert row["L_mm"] == pytest.approx(250.16, rel=0.01)
    assert row["chord_angle_deg"] == pytest.approx(
        math.degrees(math.atan2(-row["tip_y_mm"], row["tip_x_mm"])))
    # a fabric is not a linear-elastic heavy elastica: the fit runs, and says so
    assert row["elastica_status"] == "ok" and "not a linear-elastic" in row["message"]
    assert row["elastica_rigidity_N_m"] == pytest.approx(13.6 * (row["l_eg_mm"] * 1e-3) ** 3)
    # one frame: the scene's results are that frame's
    summary = json.loads((out / "summary.json").read_text())
    est = summary["results"]["estimates"]
    assert est["peirce_rigidity_N_m"]["value"] == pytest.approx(row["peirce_rigidity_N_m"])
    assert est["peirce_rigidity_N_m"]["n"] == 1
    assert est["l_eg_mm"]["err"] == pytest.approx(row["l_eg_err_mm"])
    assert summary["frames"]["by_status"] == {"ok": 1}
    # centreline in the clamp frame: from the clamp, x along the overhang, y up
    lines = pd.read_csv(out / "centerlines.csv")
    assert list(lines.columns) == list(C.CENTERLINE_COLUMNS)
    assert lines[["s_mm", "x_mm", "y_mm"]].iloc[0].abs().max() < 1e-9
    assert lines["s_mm"].iloc[-1] == pytest.approx(row["L_mm"])
    assert lines["x_mm"].iloc[-1] == pytest.approx(row["tip_x_mm"])
    assert lines["y_mm"].iloc[-1] == pytest.approx(row["tip_y_mm"])
    assert np.all(np.diff(lines["s_mm"]) > 0) and lines["kappa_per_mm"].notna().all()
    # the overlay shows the frame, with the centreline drawn on it
    pic = cv2.imread(str(out / summary["overlays"][0]))
    assert pic is not None and pic.shape[:2] == (1294, 2193)


def test_synthetic_strip_recovers_its_l_eg(tmp_path):
    l_eg = synth_l_eg_mm()
    assert load_scene(SYNTH).sheet.l_eg_mm is None           # it has to be measured
    res = run_scene(SYNTH, tmp_path / "out", overlays=0)
    table = res.measurements
    truth = pd.read_csv(SYNTH / "truth.csv")
    assert list(table["status"]) == ["ok"] * len(truth)
    for (_, row), (_, t) in zip(table.iterrows(), truth.iterrows()):
        assert row["l_eg_mm"] == pytest.approx(l_eg, rel=0.01)
        assert abs(row["l_eg_mm"] - l_eg) < 3 * row["l_eg_err_mm"] + 1e-3 * l_eg
        assert row["L_mm"] == pytest.approx(t["overhang_mm"], rel=0.005)
        assert abs(row["tip_x_mm"] - t["tip_x_mm"]) < 0.1
        assert abs(row["tip_y_mm"] - t["tip_y_mm"]) < 0.1
        assert row["L_over_l"] == pytest.approx(row["L_mm"] / row["l_eg_mm"])
        assert row["elastica_rigidity_N_m"] == pytest.approx(t["elastica_rigidity_N_m"],
                                                             rel=0.03)
    est = res.summary["results"]["estimates"]["l_eg_mm"]
    assert est["n"] == len(truth) and est["value"] == pytest.approx(l_eg, rel=0.01)
    assert 0 < est["err"] < 0.01 * l_eg
    assert est["value"] == pytest.approx(table["l_eg_mm"].mean())
    # the centreline follows the truth's, in the same clamp frame
    lines = pd.read_csv(tmp_path / "out" / "centerlines.csv")
    want = pd.read_csv(SYNTH / "truth_centerlines.csv")
    for f in range(len(truth)):
        a, b = lines[lines.frame == f], want[want.frame == f]
        y = np.interp(a.x_mm, b.x_mm, b.y_mm)
        assert np.sqrt(np.mean((a.y_mm - y) ** 2)) < 0.05
        th = np.interp(a.s_mm, b.s_mm, b.theta)
        assert np.median(np.abs(a.theta - th)) < 0.01


def test_a_bad_frame_still_gets_a_row(tmp_path):
    scene = copy_scene(tmp_path)
    good = (scene / "frame_0000.png").read_bytes()
    (scene / "frame_0001.png").write_bytes(good[: len(good) // 3])            # truncated
    (scene / "frame_0002.png").write_bytes(b"")                                # empty
    blank = np.full((720, 1000), 200, np.uint8)                                # no strip
    cv2.imwrite(str(scene / "frame_0003.png"), blank)
    res = run_scene(scene, tmp_path / "out", overlays=4)
    table = pd.read_csv(tmp_path / "out" / "measurements.csv", keep_default_na=False,
                        na_values=[""])
    assert list(table["file"]) == [f"frame_000{i}.png" for i in range(4)]
    status = list(table["status"])
    assert status[0] == "ok" and status[3] == "no_strip"
    assert status[1] != "ok" and status[2] != "ok"
    for _, row in table.iloc[1:].iterrows():
        assert row["message"], row["status"]
        assert math.isnan(row["L_mm"]) and math.isnan(row["l_eg_mm"])
        assert row["elastica_status"] == "not_run"
    assert "frame_0003.png" not in res.summary["results"]["estimates"]["l_eg_mm"]["frames"]
    assert res.summary["results"]["estimates"]["l_eg_mm"]["n"] == 1
    assert res.summary["frames"]["ok"] == 1 and res.summary["frames"]["total"] == 4
    assert set(res.centerlines["frame"]) == {0}
    # overlays of the frames with pixels (the blank frame too, captioned with its status)
    assert res.summary["overlays"] == ["overlays/frame_00000.png", "overlays/frame_00003.png"]


def test_columns_carry_units(tmp_path):
    for col in C.BY_KIND["cantilever"]:
        if col.name in C.TEXT_COLUMNS or col.name == "frame":
            continue
        assert col.name.endswith(UNITS), col.name
    for name in ("l_eg_err_mm", "elastica_rigidity_err_N_m", "L_err_mm"):
        value = name.replace("_err", "")
        assert C.err(value) == name
    assert C.err("peirce_rigidity_N_m") == "peirce_rigidity_err_N_m"
    res = run_scene(copy_scene(tmp_path), tmp_path / "out", overlays=0)
    for name in res.measurements.columns:
        assert name in C.TEXT_COLUMNS or name == "frame" or name.endswith(UNITS), name
    assert res.summary["columns"]["measurements.csv"] == list(res.measurements.columns)
    assert "| `peirce_rigidity_N_m` |" in C.markdown("cantilever")


def _reason(plan, name):
    return next(s for s in plan.stages if s.name == name)


def test_plan_says_why_each_stage_runs(tmp_path, capsys):
    plan = plan_scene(load_scene(REAL))
    for name in ("measure_cantilever", "segment", "centerline", "peirce", "elastica_fit",
                 "rigidity", "calibrate", "write_centerlines", "draw_overlays"):
        assert plan.runs(name), name
    assert "13.6 N/m^2" in _reason(plan, "rigidity").reason
    assert "left edge, at 0 deg" in _reason(plan, "measure_cantilever").reason
    assert not plan.runs("compare_l_eg") and not plan.runs("report_timing")
    # no areal weight: no rigidity, and the plan says why
    scene = copy_scene(tmp_path, toml=lambda t: t.replace("areal_weight_N_m2 = 1.2\n", ""))
    plan = plan_scene(load_scene(scene))
    assert not plan.runs("rigidity") and plan.runs("elastica_fit")
    assert "no [sheet] areal_weight_N_m2" in _reason(plan, "rigidity").reason
    assert "assumes a horizontal one" in _reason(plan, "peirce").reason     # clamp at 5 deg
    assert main(["analyze", str(scene), "--plan"]) == 0
    text = capsys.readouterr().out
    assert re.search(r"skip\s+rigidity\s+no \[sheet\] areal_weight_N_m2", text)
    assert re.search(r"run\s+elastica_fit\s+heavy elastica", text)
    res = run_scene(scene, tmp_path / "out", overlays=0)
    assert not [c for c in res.measurements.columns if c.endswith("_N_m")]
    assert res.measurements["l_eg_mm"].notna().all()


def test_want_decides_what_runs_and_what_the_kernel_is_asked(tmp_path):
    calls = []

    def stand_in(gray, **kwargs):
        calls.append(kwargs)
        return CantileverFrameResult("no_strip", "stand-in")

    extra = '[outputs]\nwant = ["peirce"]\n'
    scene = copy_scene(tmp_path, toml=lambda t: t.replace(
        'angle_deg = 5.0', 'angle_deg = 5.0\nx_px = -0.5\ny_px = 70.8') + extra)
    plan = plan_scene(load_scene(scene))
    assert not plan.runs("elastica_fit") and "neither l_eg nor rigidity requested" in \
        _reason(plan, "elastica_fit").reason
    assert not plan.runs("rigidity") and not plan.runs("write_centerlines")
    res = run_scene(scene, tmp_path / "out", overlays=0, kernels={"cantilever": stand_in})
    assert calls == [{"mm_per_px": 0.12, "clamp_side": "left", "clamp_angle_deg": 5.0,
                      "clamp_xy_px": (-0.5, 70.8), "areal_weight": None,
                      "fit_elastica": False}]
    assert list(res.measurements["status"]) == ["no_strip"]
    assert "l_eg_mm" not in res.measurements and "peirce_bending_length_mm" in res.measurements
    assert not (tmp_path / "out" / "centerlines.csv").exists()
    # the real kernel asked for Peirce only does not fit the elastica
    res = run_scene(scene, tmp_path / "out2", overlays=0)
    assert res.measurements["status"].iloc[0] == "ok"
    assert "l_eg_mm" not in res.measurements
    # a kernel returning the wrong kind of result is that frame's kernel_error
    res = run_scene(scene, tmp_path / "out3", overlays=0,
                    kernels={"cantilever": lambda gray, **kw: object()})
    assert list(res.measurements["status"]) == ["kernel_error"]
    assert "expected a CantileverFrameResult" in res.measurements["message"].iloc[0]


def test_half_a_clamp_point_is_refused_before_anything_is_written(tmp_path):
    scene = copy_scene(tmp_path, toml=lambda t: t.replace('angle_deg = 5.0',
                                                          'angle_deg = 5.0\nx_px = 3.0'))
    with pytest.raises(SceneError, match=r"\[clamp\] gives x_px but not y_px"):
        run_scene(scene, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_right_clamp_gives_the_same_clamp_frame(tmp_path):
    left = run_scene(copy_scene(tmp_path), tmp_path / "out_l", overlays=0)
    right_dir = tmp_path / "right"
    right_dir.mkdir()
    img = cv2.imread(str(SYNTH / "frame_0000.png"), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(right_dir / "frame_0000.png"), np.ascontiguousarray(img[:, ::-1]))
    text = (SYNTH / "scene.toml").read_text().split("[meta]")[0]
    (right_dir / "scene.toml").write_text(text.replace('side = "left"', 'side = "right"'))
    right = run_scene(right_dir, tmp_path / "out_r", overlays=0)
    a, b = left.measurements.iloc[0], right.measurements.iloc[0]
    assert b["status"] == "ok"
    for name in ("L_mm", "tip_x_mm", "tip_y_mm", "l_eg_mm", "peirce_rigidity_N_m"):
        assert b[name] == pytest.approx(a[name], rel=1e-9), name
    assert b["tip_x_px"] == pytest.approx(img.shape[1] - 1 - a["tip_x_px"], abs=1e-9)
    np.testing.assert_allclose(right.centerlines[["x_mm", "y_mm", "theta"]],
                               left.centerlines[["x_mm", "y_mm", "theta"]], atol=1e-9)
