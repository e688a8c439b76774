"""The pipeline: plans, every frame accounted for, calibration, atomic outputs, the CLI.

The fold kernel is replaced by :class:`TruthKernel`, which recognises each synthetic frame by
its pixels and answers, in pixels, from the scene's truth.csv. That tests the orchestration
honestly (statuses, calibration, column names, file contents) without depending on how well
the real kernel measures.
"""
import hashlib
import logging
import json
import shutil

import cv2
import numpy as np
import pandas as pd
import pytest

from foldvision import __version__
from foldvision import columns as C
from foldvision.cli import main
from foldvision.io import open_frames, to_gray_float
from foldvision.kernels import FoldFrameResult, Table
from foldvision.pipeline import (KERNELS, FrameRecord, UnsupportedKindError, calibrate,
                                 last_stable, plan_scene, run_scene)
from foldvision.pipeline import KERNEL_SPECS, PENDING_KINDS
from foldvision.pipeline import outdir as outdir_mod
from foldvision.pipeline import run as run_mod
from foldvision.pipeline.fold import Calibration
from foldvision.pipeline.loop import Progress
from foldvision.scene import OUTPUTS, load_scene
from foldvision.synth.imaging import Imaging
from foldvision.synth.scenes import Material, fold_scene, gap_sweep_scene

SMALL = Imaging(size=(300, 520), mm_per_px=0.55, thickness_px=2.0, noise_pct=0.0,
                full_well=None, table_texture=0.0, gradient=0.0, vignetting=0.0, tilt_deg=2.0)
PET = Material(4.76e9, 75e-6, 1390, 0.3, 0.06, 0.30)
GAPS = [1.3, 1.7, 2.1, 2.4]


def _key(gray: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(gray).tobytes()).hexdigest()


class TruthKernel:
    """Stand-in for ``measure_fold_frame``: the frame is looked up by its pixels.

    ``raise_on`` / ``status_on`` name files on which it raises, or answers with that status.
    It records the ``want`` and ``l_eg_px`` of every call (in-process runs only).
    """

    ERR = {"H": 0.3, "b": 0.6, "delta": 0.4, "area": 5.0, "contact": 0.5}

    def __init__(self, folder, *, raise_on=(), status_on=None, interrupt_on=()):
        scene = load_scene(folder)
        mpp = scene.camera.mm_per_px
        truth = pd.read_csv(folder / "truth.csv")
        lines = pd.read_csv(folder / "truth_centerlines.csv")
        self.files, self.results, self.calls = {}, {}, []
        self.raise_on, self.interrupt_on = set(raise_on), set(interrupt_on)
        status_on = status_on or {}
        for frame in open_frames(folder, scene.frames):
            if frame.ok:
                self.files[_key(to_gray_float(frame.image))] = frame.name
        for _, t in truth.iterrows():
            cl = lines[lines.frame == t.frame]
            status = status_on.get(t.file, "ok")
            self.results[t.file] = FoldFrameResult(
                status=status,
                message="" if status == "ok" else f"{t.file}: stand-in says {status}",
                table=Table(row0=t.table_row_at_col0_px, slope=t.table_slope,
                            thickness_px=t.thickness_px, blur_px=0.7, polarity=-1, rms_px=0.05),
                centerline=cl[["x_px", "y_px"]].to_numpy(), s_px=cl.s_mm.to_numpy() / mpp,
                theta=cl.theta.to_numpy(), kappa_per_px=cl.kappa_per_mm.to_numpy() * mpp,
                H_px=t.H_mm / mpp, H_err=self.ERR["H"], b_px=t.b_mm / mpp, b_err=self.ERR["b"],
                delta_px=t.delta_mm / mpp, delta_err=self.ERR["delta"],
                area_px2=t.area_mm2 / mpp**2, area_err=self.ERR["area"],
                end_angle_deg=t.end_angle_deg, dead_length_px=t.dead_length_mm / mpp,
                liftoff_xy=(t.liftoff_x_px, t.liftoff_y_px), liftoff_err=self.ERR["contact"],
                touchdown_xy=(t.touchdown_x_px, t.touchdown_y_px),
                touchdown_err=self.ERR["contact"], tip_xy=(t.tip_x_px, t.tip_y_px),
                contact_method="truth")

    def __call__(self, gray, *, want, l_eg_px=None):
        self.calls.append((want, l_eg_px))
        name = self.files[_key(gray)]
        if name in self.raise_on:
            raise RuntimeError(f"stand-in fails on {name}")
        if name in self.interrupt_on:
            raise KeyboardInterrupt       # a crash: nothing may catch it
        return self.results[name]


@pytest.fixture(scope="module")
def base_scene(tmp_path_factory):
    return fold_scene(tmp_path_factory.mktemp("scenes") / "fold", GAPS, l_eg_mm=60.0,
                      imaging=SMALL)


@pytest.fixture
def scene_dir(base_scene, tmp_path):
    return shutil.copytree(base_scene, tmp_path / "scene")


def set_toml(folder, extra="", **replace):
    """Rewrite scene.toml: drop [meta], replace top-level lines, append ``extra``."""
    text = (folder / "scene.toml").read_text().split("[meta]")[0]
    for key, line in replace.items():
        text = "\n".join(line if l.startswith(f"{key} =") else l for l in text.splitlines())
    (folder / "scene.toml").write_text(text + "\n" + extra)


def add_bad_files(folder):
    good = (folder / "frame_0000.png").read_bytes()
    (folder / "frame_0000a.png").write_bytes(good[: len(good) // 2])           # truncated
    (folder / "frame_0001a.png").write_bytes(b"this is not a PNG at all" * 10)  # corrupt
    (folder / "frame_0002a.png").write_bytes(b"")                              # zero bytes
    ok, png = cv2.imencode(".png", np.full((100, 160), 128, np.uint8))         # wrong size
    (folder / "frame_0003a.png").write_bytes(png.tobytes())


# ---------------------------------------------------------------- plans

def test_default_plan_of_a_fold_scene_runs_everything_available(scene_dir):
    plan = plan_scene(load_scene(scene_dir))
    for stage in ("read_frames", "measure_fold", "contacts", "curvature", "calibrate",
                  "scale_by_l_eg", "write_centerlines", "last_stable", "draw_overlays",
                  "write_summary"):
        assert plan.runs(stage), stage
    assert not plan.runs("fit_l_eg") and not plan.runs("report_timing")
    assert "contacts" in plan.kernel_want and "l_eg" not in plan.kernel_want
    text = plan.describe().splitlines()
    assert len(text) == 2 + len(plan.stages)            # heading, want, one line per stage
    assert all(s.reason for s in plan.stages)


def test_asking_only_for_H_skips_contact_finding(scene_dir):
    set_toml(scene_dir, '[outputs]\nwant = ["H"]\n')
    plan = plan_scene(load_scene(scene_dir))
    assert not plan.runs("contacts") and not plan.runs("write_centerlines")
    assert not plan.runs("last_stable") and plan.kernel_want == frozenset({"H"})
    kernel = TruthKernel(scene_dir)
    res = run_scene(scene_dir, scene_dir / "out", kernels={"fold": kernel}, overlays=0)
    assert {w for w, _ in kernel.calls} == {frozenset({"H"})}
    assert list(res.measurements.columns) == [
        "frame", "file", "status", "message", "H_mm", "H_err_mm", "table_tilt_deg",
        "thickness_mm", "H_over_l", "H_err_over_l"]
    assert sorted(p.name for p in (scene_dir / "out").iterdir()) == ["measurements.csv",
                                                                     "summary.json"]


def test_last_stable_alone_brings_in_the_gap_and_contacts(scene_dir):
    set_toml(scene_dir, '[outputs]\nwant = ["last_stable"]\n')
    plan = plan_scene(load_scene(scene_dir))
    assert plan.kernel_want == frozenset({"delta", "contacts"})
    assert plan.runs("last_stable") and plan.runs("contacts")


def test_nothing_per_frame_wanted_runs_no_kernel_but_reads_every_frame(scene_dir):
    set_toml(scene_dir, '[outputs]\nwant = ["l_eg"]\n')
    (scene_dir / "frame_0001.png").write_bytes(b"")
    kernel = TruthKernel(scene_dir)
    res = run_scene(scene_dir, scene_dir / "out", kernels={"fold": kernel}, overlays=0)
    assert kernel.calls == [] and not res.plan.runs("measure_fold")
    assert res.measurements.status.tolist() == ["ok", "empty_file", "ok", "ok"]
    assert res.summary["results"]["l_eg_fit"]["status"] == "not_available"


def test_without_l_eg_there_is_no_scaling_and_no_over_l(scene_dir):
    set_toml(scene_dir)
    text = (scene_dir / "scene.toml").read_text().replace("l_eg_mm = 60.0", "")
    (scene_dir / "scene.toml").write_text(text)
    scene = load_scene(scene_dir)
    assert scene.sheet.l_eg_mm is None
    plan = plan_scene(scene)
    assert not plan.runs("scale_by_l_eg")
    assert "no l_eg" in next(s.reason for s in plan.stages if s.name == "scale_by_l_eg")
    kernel = TruthKernel(scene_dir)
    res = run_scene(scene, scene_dir / "out", kernels={"fold": kernel}, overlays=0)
    assert not [c for c in res.measurements.columns if "_over_l" in c]
    assert {l for _, l in kernel.calls} == {None}
    assert "volume_mm3" not in res.measurements     # no width either


@pytest.mark.parametrize("kind, extra", [("stack", "")])
def test_kinds_without_a_kernel_are_refused_before_anything_is_written(tmp_path, kind, extra,
                                                                       monkeypatch):
    # every kind has a kernel now: pretend this one is still waiting for its module
    monkeypatch.delitem(KERNEL_SPECS, kind)
    monkeypatch.setitem(PENDING_KINDS, kind, f"foldvision.no_such_{kind}_module")
    (tmp_path / "s").mkdir()
    toml = f'kind = "{kind}"\n[camera]\nmm_per_px = 0.1\n{extra}'
    (tmp_path / "s" / "scene.toml").write_text(toml)
    with pytest.raises(UnsupportedKindError, match="not supported yet"):
        plan_scene(load_scene(tmp_path / "s"))
    with pytest.raises(UnsupportedKindError, match="not supported yet"):
        run_scene(tmp_path / "s", tmp_path / "out")
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- every frame accounted for

def test_every_frame_has_a_row_whatever_went_wrong(scene_dir):
    add_bad_files(scene_dir)
    kernel = TruthKernel(scene_dir, raise_on={"frame_0002.png"},
                         status_on={"frame_0003.png": "no_contacts"})
    res = run_scene(scene_dir, scene_dir / "out", kernels={"fold": kernel}, overlays=0)
    table = pd.read_csv(scene_dir / "out" / "measurements.csv", keep_default_na=False,
                        na_values=[""])
    assert table.frame.tolist() == list(range(8))
    assert dict(zip(table.file, table.status)) == {
        "frame_0000.png": "ok", "frame_0000a.png": "truncated", "frame_0001.png": "ok",
        "frame_0001a.png": "not_an_image", "frame_0002.png": "kernel_error",
        "frame_0002a.png": "empty_file", "frame_0003.png": "no_contacts",
        "frame_0003a.png": "size_mismatch"}
    for _, row in table[table.status != "ok"].iterrows():
        assert row.file in row.message                # every reason names its file
    err = table.set_index("file").loc["frame_0002.png"]
    assert "RuntimeError" in err.message and "stand-in fails" in err.message
    assert np.isnan(err.H_mm)
    assert table.H_mm[table.status == "ok"].notna().all()
    assert res.summary["frames"]["by_status"] == {
        "empty_file": 1, "kernel_error": 1, "no_contacts": 1, "not_an_image": 1, "ok": 2,
        "size_mismatch": 1, "truncated": 1}
    # centrelines only for ok frames: frame numbers match measurements.csv
    lines = pd.read_csv(scene_dir / "out" / "centerlines.csv")
    assert sorted(lines.frame.unique()) == [0, 2]


def test_a_kernel_result_that_cannot_be_calibrated_is_a_row_not_a_crash():
    bad = FoldFrameResult("ok", "", table=Table(10, 0, 2, 0.7, -1, 0.1),
                          centerline=np.zeros((5, 3)), H_px=4.0)
    recs = [FrameRecord(0, "a.png", None, "ok", "", bad)]
    cols = C.fold_columns({"H", "centerline", "contacts"}, l_eg=False, width=False, timed=False)
    table, lines = calibrate(recs, Calibration(0.5), cols, centerlines=True)
    assert table.status.tolist() == ["kernel_error"] and "shape (5, 3)" in table.message[0]
    assert lines.empty and list(lines.columns) == list(C.CENTERLINE_COLUMNS)


def test_an_empty_result_is_still_a_table_with_the_columns():
    cols = C.fold_columns(set(OUTPUTS["fold"]), l_eg=True, width=True, timed=True)
    table, lines = calibrate([], Calibration(0.5, 60.0, 60.0), cols, centerlines=True)
    assert list(table.columns) == cols and len(table) == 0
    assert list(lines.columns) == list(C.CENTERLINE_COLUMNS)


# ---------------------------------------------------------------- calibration and columns

def test_columns_are_calibrated_against_the_kernels_pixels(scene_dir):
    kernel = TruthKernel(scene_dir)
    run_scene(scene_dir, scene_dir / "out", kernels={"fold": kernel}, overlays=0)
    got = pd.read_csv(scene_dir / "out" / "measurements.csv")
    truth = pd.read_csv(scene_dir / "truth.csv")
    assert list(got.columns) == C.fold_columns(
        {"centerline", "contacts", "H", "b", "delta", "area", "end_angle", "curvature"},
        l_eg=True, width=False, timed=False)
    mpp = SMALL.mm_per_px
    for col in ("H_mm", "b_mm", "delta_mm", "area_mm2", "end_angle_deg", "dead_length_mm",
                "H_over_l", "b_over_l", "delta_over_l", "liftoff_x_px", "tip_y_px"):
        np.testing.assert_allclose(got[col], truth[col], rtol=1e-9, atol=1e-9, err_msg=col)
    np.testing.assert_allclose(got.H_err_mm, TruthKernel.ERR["H"] * mpp, rtol=1e-9)
    np.testing.assert_allclose(got.area_err_mm2, TruthKernel.ERR["area"] * mpp**2, rtol=1e-9)
    np.testing.assert_allclose(got.b_err_over_l, TruthKernel.ERR["b"] * mpp / 60.0, rtol=1e-9)
    np.testing.assert_allclose(got.area_over_l2, truth.area_mm2 / 60.0**2, rtol=1e-9)
    np.testing.assert_allclose(got.thickness_mm, 2.0 * mpp, rtol=1e-9)
    np.testing.assert_allclose(got.table_tilt_deg, SMALL.tilt_deg, atol=1e-9)
    assert (got.contact_method == "truth").all() and (got.status == "ok").all()
    # centrelines in the table frame: the theory's x, y and s, recovered through the tilt
    lines = pd.read_csv(scene_dir / "out" / "centerlines.csv")
    ref = pd.read_csv(scene_dir / "truth_centerlines.csv")
    assert list(lines.columns) == list(C.CENTERLINE_COLUMNS)
    for col in ("frame", "s_mm", "x_mm", "y_mm", "theta", "kappa_per_mm"):
        np.testing.assert_allclose(lines[col], ref[col], rtol=1e-6, atol=2e-5, err_msg=col)


def test_volume_needs_the_width_and_l_eg_can_come_from_the_material(tmp_path):
    path = gap_sweep_scene(tmp_path / "sweep", material=PET, mu=0.28, n_frames=3,
                           imaging=SMALL)
    res = run_scene(path, tmp_path / "out", kernels={"fold": TruthKernel(path)}, overlays=0)
    t = res.measurements
    np.testing.assert_allclose(t.volume_mm3, t.area_mm2 * 60.0, rtol=1e-12)
    np.testing.assert_allclose(t.volume_err_mm3, t.area_err_mm2 * 60.0, rtol=1e-12)
    assert res.summary["scene"]["sheet"]["l_eg_source"] == "material"
    np.testing.assert_allclose(t.delta_over_l, pd.read_csv(path / "truth.csv").delta_over_l,
                               rtol=1e-9)


def test_fps_gives_times_and_a_timing_report(scene_dir):
    set_toml(scene_dir, "", **{"mm_per_px": "mm_per_px = 0.55\nfps = 50.0"})
    seen = []
    res = run_scene(scene_dir, scene_dir / "out", kernels={"fold": TruthKernel(scene_dir)},
                    overlays=0, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(1, 4), (2, 4), (3, 4), (4, 4)]
    np.testing.assert_allclose(res.measurements.t_s, np.arange(4) / 50.0)
    assert res.summary["timing"]["nominal_fps"] == 50.0


# ---------------------------------------------------------------- outputs

def test_summary_holds_the_scene_plan_counts_and_a_listing_of_the_files(scene_dir):
    res = run_scene(scene_dir, scene_dir / "out", kernels={"fold": TruthKernel(scene_dir)},
                    overlays=2)
    out = scene_dir / "out"
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] and s["versions"]["foldvision"] == __version__
    assert s["scene"]["kind"] == "fold" and s["scene"]["sheet"]["l_eg_mm"] == 60.0
    assert s["plan"]["stages"][0]["name"] == "read_frames"
    assert s["frames"] == {**s["frames"], "total": 4, "ok": 4, "by_status": {"ok": 4}}
    for name, entry in s["outputs"].items():
        if name == "overlays":
            assert sorted(entry) == ["frame_00000.png", "frame_00003.png"]
            continue
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == entry["sha256"]
    pic = cv2.imread(str(out / "overlays" / "frame_00003.png"), cv2.IMREAD_UNCHANGED)
    assert pic.shape == (*SMALL.size, 3)
    assert not np.array_equal(pic[..., 0], pic[..., 2])          # drawn in colour
    assert s["results"]["per_frame_stats"]["H_mm"]["n"] == 4
    assert s["plan"] == res.plan.as_dict()


def test_jobs_2_gives_the_same_files_as_jobs_1(scene_dir):
    add_bad_files(scene_dir)
    kernel = TruthKernel(scene_dir, raise_on={"frame_0001.png"})
    run_scene(scene_dir, scene_dir / "one", kernels={"fold": kernel}, jobs=1, overlays=0)
    run_scene(scene_dir, scene_dir / "two", kernels={"fold": kernel}, jobs=2, overlays=0)
    for name in ("measurements.csv", "centerlines.csv"):
        assert (scene_dir / "one" / name).read_bytes() == (scene_dir / "two" / name).read_bytes()


def _complete(out) -> bool:
    """What a reader must check: summary.json there, and every file as it lists."""
    marker = out / "summary.json"
    if not marker.is_file():
        return False
    listing = json.loads(marker.read_text())["outputs"]
    return all(hashlib.sha256((out / n).read_bytes()).hexdigest() == e["sha256"]
               for n, e in listing.items() if n != "overlays")


def test_a_crash_mid_run_leaves_nothing_that_looks_like_a_result(scene_dir):
    kernel = TruthKernel(scene_dir, interrupt_on={"frame_0002.png"})
    with pytest.raises(KeyboardInterrupt):
        run_scene(scene_dir, scene_dir / "out", kernels={"fold": kernel})
    assert not (scene_dir / "out").exists()          # we made it, nothing came of it
    # into a folder holding an earlier complete result: that result stays whole
    run_scene(scene_dir, scene_dir / "out", kernels={"fold": TruthKernel(scene_dir)})
    before = {p.name: p.read_bytes() for p in (scene_dir / "out").iterdir() if p.is_file()}
    with pytest.raises(KeyboardInterrupt):
        run_scene(scene_dir, scene_dir / "out", kernels={"fold": kernel})
    after = {p.name: p.read_bytes() for p in (scene_dir / "out").iterdir() if p.is_file()}
    assert after == before and _complete(scene_dir / "out")
    assert not [p for p in (scene_dir / "out").iterdir() if p.name.startswith(".")]


def test_a_crash_while_committing_leaves_no_marker(scene_dir, monkeypatch):
    out = scene_dir / "out"
    run_scene(scene_dir, out, kernels={"fold": TruthKernel(scene_dir)}, overlays=0)
    set_toml(scene_dir, '[outputs]\nwant = ["H"]\n')       # a different result this time
    real = outdir_mod.os.replace

    def replace(src, dst):
        if str(dst) == str(out / "summary.json"):
            raise OSError("disk full")
        return real(src, dst)

    monkeypatch.setattr(outdir_mod.os, "replace", replace)
    with pytest.raises(OSError):
        run_scene(scene_dir, out, kernels={"fold": TruthKernel(scene_dir)}, overlays=0)
    assert not (out / "summary.json").exists() and not _complete(out)
    assert not (out / "centerlines.csv").exists()   # the old run's file does not linger
    monkeypatch.setattr(outdir_mod.os, "replace", real)
    run_scene(scene_dir, out, kernels={"fold": TruthKernel(scene_dir)}, overlays=0)
    assert _complete(out)


def test_a_failing_stage_before_the_commit_leaves_the_old_result(scene_dir, monkeypatch):
    out = scene_dir / "out"
    run_scene(scene_dir, out, kernels={"fold": TruthKernel(scene_dir)}, overlays=0)
    monkeypatch.setattr(run_mod, "write_summary", lambda *a: (_ for _ in ()).throw(OSError("x")))
    with pytest.raises(OSError):
        run_scene(scene_dir, out, kernels={"fold": TruthKernel(scene_dir)}, overlays=0)
    assert _complete(out)


# ---------------------------------------------------------------- the sweep's last stable frame

def test_last_stable_frame_of_a_gap_sweep(tmp_path):
    path = gap_sweep_scene(tmp_path / "sweep", material=PET, mu=0.28, n_frames=4, imaging=SMALL)
    truth = pd.read_csv(path / "truth.csv")
    scene = load_scene(path)
    res = run_scene(path, tmp_path / "a", kernels={"fold": TruthKernel(path)}, overlays=0)
    ls = res.summary["results"]["last_stable"]
    assert ls["status"] == "ok" and ls["frame"] == 3 and ls["n_frames_in_sweep"] == 4
    assert ls["delta_over_l"] == pytest.approx(scene.meta["last_stable_delta_over_l"], rel=1e-9)
    assert ls["delta_mm"] == pytest.approx(truth.delta_mm.iloc[3], rel=1e-9)
    # the sheet slipped on the last frame: the frame before is the last stable one
    kernel = TruthKernel(path, status_on={"frame_0003.png": "no_fold"})
    ls = run_scene(path, tmp_path / "b", kernels={"fold": kernel},
                   overlays=0).summary["results"]["last_stable"]
    assert ls["frame"] == 2 and ls["followed_by"]["status"] == "no_fold"


def test_last_stable_stops_where_the_gap_grows():
    t = pd.DataFrame({"frame": range(5), "file": list("abcde"), "status": ["ok"] * 5,
                      "delta_mm": [30.0, 25.0, 20.0, 28.0, 18.0], "delta_err_mm": [0.1] * 5})
    ls = last_stable(t)
    assert ls["frame"] == 2 and ls["ended_by"]["frame"] == 3 and "grows" in ls["message"]
    # within the uncertainty a gap does not grow
    t.loc[3, "delta_mm"] = 20.3
    assert last_stable(t)["frame"] == 4
    assert last_stable(t.assign(status="no_fold"))["status"] == "no_ok_frames"


# ---------------------------------------------------------------- the command line

def test_cli_bad_scene_toml_exits_2_and_writes_nothing(tmp_path, capsys):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "scene.toml").write_text('kind = "fold"\n[camera]\nmm_per_pix = 0.1\n')
    assert main(["analyze", str(tmp_path / "s"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "mm_per_pix" in err and "did you mean 'mm_per_px'" in err
    assert not (tmp_path / "out").exists()
    (tmp_path / "s" / "scene.toml").write_text('kind = "fold"\n[camera\n')
    assert main(["analyze", str(tmp_path / "s"), "--out", str(tmp_path / "out")]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_cli_unsupported_kind_exits_2_with_a_clear_message(tmp_path, capsys, monkeypatch):
    monkeypatch.delitem(KERNEL_SPECS, "stack")
    monkeypatch.setitem(PENDING_KINDS, "stack", "foldvision.stack")
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "scene.toml").write_text('kind = "stack"\n[camera]\nmm_per_px = 0.1\n')
    assert main(["analyze", str(tmp_path / "s"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "stack scenes are not supported yet" in err and "foldvision.stack" in err
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_cli_no_frames_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(KERNELS, "fold", lambda gray, **kw: None)
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "scene.toml").write_text('kind = "fold"\n[camera]\nmm_per_px = 0.1\n')
    assert main(["analyze", str(tmp_path / "s"), "--out", str(tmp_path / "out")]) == 2
    assert "no frames in" in capsys.readouterr().err and not (tmp_path / "out").exists()


def test_cli_plan_and_run(scene_dir, capsys, monkeypatch):
    assert main(["analyze", str(scene_dir), "--plan"]) == 0
    text = capsys.readouterr().out
    assert "run   measure_fold" in text and "4 files matching '*.png'" in text
    assert "skip  fit_l_eg" in text
    monkeypatch.setitem(KERNELS, "fold", TruthKernel(scene_dir))
    out = scene_dir / "out"
    assert main(["analyze", str(scene_dir), "--out", str(out), "--overlays", "1"]) == 0
    assert "analyzed 4 frames (4 ok)" in capsys.readouterr().out
    assert _complete(out) and len(list((out / "overlays").iterdir())) == 1
    assert json.loads((out / "summary.json").read_text())["command"].startswith(
        "foldvision analyze")


def test_progress_is_logged_every_few_percent(caplog):
    tick = Progress(200, interval_s=0.0)
    with caplog.at_level(logging.INFO, logger="foldvision.pipeline"):
        for _ in range(200):
            tick.advance()
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 20 and lines[-1].startswith("measured 200 of 200 frames (100%)")
    caplog.clear()
    fast = Progress(200)                  # a fast run logs its end only
    with caplog.at_level(logging.INFO, logger="foldvision.pipeline"):
        for _ in range(200):
            fast.advance()
    assert len(caplog.records) == 1


def test_column_names_carry_units():
    units = ("_mm", "_mm2", "_mm3", "_s", "_m_s", "_per_mm", "_over_l", "_over_l2", "_deg",
             "_px")
    for col in C.BY_KIND["fold"]:
        if col.name not in C.FRAME_COLUMNS and col.name != "contact_method":
            assert col.name.endswith(units), col.name
    assert "| `H_mm` |" in C.markdown("fold")
    assert C.empty_table(["frame", "H_mm"]).dtypes.tolist() == [np.int64, np.float64]


def test_a_failed_workers_frames_are_still_rows():
    from types import SimpleNamespace

    from foldvision.pipeline.loop import worker_failed_records
    frames = SimpleNamespace(indices=[10, 11, 12, 13])
    chunk = SimpleNamespace(positions=[1, 2], names=["b.png", "c.png"])
    rows = worker_failed_records(frames, chunk, RuntimeError("segfault"), "measuring")
    assert [r.index for r in rows] == [11, 12] and [r.name for r in rows] == ["b.png", "c.png"]
    assert all(r.status == "worker_error" for r in rows)
    assert rows[0].message == "b.png: the worker process measuring it failed (RuntimeError: segfault)"
