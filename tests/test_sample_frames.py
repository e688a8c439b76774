"""The shipped sample scenes: they load, their truth is complete, and they regenerate."""
import shlex
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from foldvision.cli import main
from foldvision.io import open_frames
from foldvision.scene import load_scene
from foldvision.synth.motion import PrescribedUnfolding

ROOT = Path(__file__).resolve().parents[1] / "sample_frames"
SYNTHETIC = sorted(p.parent for p in ROOT.glob("*/truth.csv"))


def test_samples_are_present_and_small():
    kinds = {load_scene(p).kind for p in ROOT.iterdir() if (p / "scene.toml").exists()}
    assert {"fold", "unfold", "cantilever"} <= kinds
    size = sum(f.stat().st_size for f in ROOT.rglob("*") if f.is_file())
    assert size < 20e6


@pytest.mark.parametrize("scene", SYNTHETIC, ids=lambda p: p.name)
def test_every_frame_has_truth(scene):
    truth = pd.read_csv(scene / "truth.csv")
    s = load_scene(scene)
    frames = open_frames(scene, s.frames)
    assert list(truth.file) == list(frames.names)
    assert all(frames[i].ok for i in (0, len(frames) - 1))
    assert "command" in s.meta and s.meta["command"].startswith("foldvision synth")


def test_sweep_regenerates_byte_for_byte(tmp_path):
    scene = ROOT / "sweep_pet_040um"
    argv = shlex.split(load_scene(scene).meta["command"])[1:]
    argv[1] = str(tmp_path / "again")
    assert main(argv) == 0
    for f in sorted(scene.glob("frame_*.png")):
        assert (tmp_path / "again" / f.name).read_bytes() == f.read_bytes(), f.name
    a, b = pd.read_csv(scene / "truth.csv"), pd.read_csv(tmp_path / "again" / "truth.csv")
    pd.testing.assert_frame_equal(a, b)


@pytest.mark.parametrize("scene", [p for p in SYNTHETIC if p.name.startswith("unfold")
                                   and load_scene(p).meta.get("motion") == "prescribed"],
                         ids=lambda p: p.name)
def test_clip_truth_is_the_closed_form_motion(scene):
    s = load_scene(scene)
    truth = pd.read_csv(scene / "truth.csv")
    motion = PrescribedUnfolding(s.meta["l_eg_mm"] * 1e-3, C=s.meta["C"])
    t = truth.t_s.to_numpy()
    pos, vel = motion.tip(t)
    assert np.allclose(pos[:, 0] * 1e3, truth.tip_x_mm, atol=1e-6)
    # the speed jumps to zero at impact: skip a frame whose rounded time straddles it
    away = np.abs(t - motion.duration) > 1e-8
    assert np.allclose(np.hypot(*vel.T)[away], truth.tip_speed_m_s[away], rtol=1e-7)
    i = int(np.argmax(truth.tip_speed_m_s))
    assert 0 < i < len(truth) - 1                       # the peak is inside the clip
    assert abs(truth.t_s[i] - motion.peak_time) <= 1 / s.camera.fps
