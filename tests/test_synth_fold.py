"""Fold and unfolding scenes: their truth is the theory's, and regeneration reproduces them."""
import math

import numpy as np
import pandas as pd
import pytest

from foldvision.scene import load_scene
from foldvision.synth.imaging import Imaging
from foldvision.synth.motion import PrescribedUnfolding
from foldvision.synth.scenes import Material, fold_scene, gap_sweep_scene, unfold_scene
from foldvision.theory import slip, solve_fold

PET = Material(4.76e9, 75e-6, 1390, 0.3, 0.06, 0.30)
SMALL = Imaging(size=(300, 520), mm_per_px=0.55, thickness_px=2.0, noise_pct=0.0,
                full_well=None, table_texture=0.0, gradient=0.0, vignetting=0.0)


def test_gap_sweep_ends_at_the_slip_gap_of_its_mu(tmp_path):
    path = gap_sweep_scene(tmp_path / "s", material=PET, mu=0.28, n_frames=4, imaging=SMALL)
    scene = load_scene(path)
    truth = pd.read_csv(path / "truth.csv")
    e = PET.thickness_m * 1e3 / PET.l_eg_mm
    assert scene.sheet.l_eg_source == "material"
    assert truth.delta_over_l.iloc[-1] == pytest.approx(slip(0.28, end_height=e).delta, rel=1e-9)
    assert np.all(np.diff(truth.delta_over_l) < 0)
    assert scene.meta["sweep_mu"] == 0.28
    ref = solve_fold(delta=float(truth.delta_over_l.iloc[1]), end_height=e)
    assert truth.b_mm.iloc[1] == pytest.approx(ref.b * PET.l_eg_mm, rel=1e-9)
    assert truth.H_mm.iloc[1] == pytest.approx(ref.H * PET.l_eg_mm, rel=1e-9)
    # contacts in the image: lift-off and tip one gap apart along the table
    dx = truth.liftoff_x_px - truth.tip_x_px
    dy = truth.liftoff_y_px - truth.tip_y_px
    assert np.allclose(np.hypot(dx, dy) * SMALL.mm_per_px, truth.delta_mm, rtol=1e-3)


def test_rendered_sheet_sits_on_the_truth(tmp_path):
    """Darkness-weighted row centroid of a column through the loop's top equals the truth."""
    path = fold_scene(tmp_path / "f", [1.8], l_eg_mm=60.0, imaging=SMALL, thickness_mm=None)
    img = np.asarray(__import__("cv2").imread(str(path / "frame_0000.png"), 0), float) / 255
    cl = pd.read_csv(path / "truth_centerlines.csv")
    top = cl.iloc[int(np.argmin(cl.y_px))]
    col = int(round(top.x_px))
    rows = np.arange(int(top.y_px) - 6, int(top.y_px) + 7)
    dark = np.clip(SMALL.background - img[rows, col], 0, None)
    centroid = float(np.sum(rows * dark) / np.sum(dark))
    assert centroid == pytest.approx(top.y_px, abs=0.1)


def test_same_seed_same_scene(tmp_path):
    im = Imaging(size=(300, 520), mm_per_px=0.55, thickness_px=2.0)
    a = fold_scene(tmp_path / "a", [1.5, 2.0], l_eg_mm=60.0, imaging=im, seed=7)
    b = fold_scene(tmp_path / "b", [1.5, 2.0], l_eg_mm=60.0, imaging=im, seed=7)
    c = fold_scene(tmp_path / "c", [1.5, 2.0], l_eg_mm=60.0, imaging=im, seed=8)
    for name in ("frame_0000.png", "frame_0001.png"):
        assert (a / name).read_bytes() == (b / name).read_bytes()
        assert (a / name).read_bytes() != (c / name).read_bytes()


def test_fold_that_does_not_fit_is_refused(tmp_path):
    with pytest.raises(ValueError, match="does not fit"):
        fold_scene(tmp_path / "x", [2.0], l_eg_mm=200.0, imaging=SMALL)
    assert not (tmp_path / "x").exists()


def test_prescribed_unfolding_peak_and_closed_form_velocity():
    m = PrescribedUnfolding(0.015, C=2.92)
    assert m.peak_speed == pytest.approx(2.92 * math.sqrt(9.81 * 0.015))
    t = np.linspace(0, m.duration, 2001)
    pos, vel = m.tip(t)
    speed = np.hypot(*vel.T)
    assert speed.max() == pytest.approx(m.peak_speed, rel=1e-6)
    assert 0.7 < m.peak_time / m.duration < 0.95          # shortly before impact
    h = 1e-7
    for ti in (0.2 * m.duration, m.peak_time, 0.97 * m.duration):
        (p1, _), (p0, _) = m.tip(ti + h), m.tip(ti - h)
        assert np.allclose((p1 - p0) / (2 * h), m.tip(ti)[1], rtol=1e-5, atol=1e-6)
    assert np.allclose(pos[-1], [m.l_eg_m * 3.5721194907, 0.0], atol=1e-9)   # flat at impact
    assert np.all(np.hypot(*m.tip(-0.01)[1].T) == 0)                        # at rest before


def test_unfold_scene_truth(tmp_path):
    im = Imaging(size=(240, 400), mm_per_px=15.0 / 55, noise_pct=0.5)
    path = unfold_scene(tmp_path / "u", l_eg_mm=15.0, fps=1069.0, n_frames=60, thickness_mm=0.5,
                        imaging=im, jitter_s=2e-6)
    scene = load_scene(path)
    truth = pd.read_csv(path / "truth.csv")
    assert scene.kind == "unfold" and scene.camera.fps == 1069.0
    assert scene.camera.timestamps == "timestamps.csv" and (path / "timestamps.csv").exists()
    assert np.allclose(np.diff(truth.t_s), 1 / 1069.0)
    assert truth.tip_speed_m_s.max() <= scene.meta["peak_speed_m_s"] + 1e-12
    assert len(list(path.glob("frame_*.png"))) == len(truth)
