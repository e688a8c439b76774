"""Synthetic clips of the simulated unfolding: the motion object, and the shipped clips."""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from foldvision.dynamics import predicted_prefactor
from foldvision.scene import load_scene
from foldvision.synth.simulated_motion import SimulatedUnfolding, make_motion
from foldvision.theory.material import G

ROOT = Path(__file__).resolve().parents[1] / "sample_frames"
SIMULATED = sorted(p for p in ROOT.glob("unfold_sim_*") if (p / "scene.toml").exists())


@pytest.fixture(scope="module")
def coarse_motion():
    return SimulatedUnfolding(0.022, n_free=16, dt=1e-2)


def test_motion_is_the_simulation_in_metres_and_seconds(coarse_motion):
    m = coarse_motion
    T = np.sqrt(0.022 / G)
    assert m.duration == pytest.approx(m.run.impact_time * T)
    assert m.peak_speed == pytest.approx(m.run.peak_speed * np.sqrt(G * 0.022))
    assert 0 < m.duration - m.peak_time < 0.2 * m.duration
    # the drawn sheet ends at the tip, and the tip's velocity is its displacement rate
    for t in (0.3 * m.duration, m.peak_time, 0.99 * m.duration):
        shp = m.shape(t)
        pos, vel = m.tip(t)
        assert np.hypot(shp["x"][-1] - pos[0, 0], shp["y"][-1] - pos[0, 1]) < 1e-9
        dt = 0.5 * m.dt * T
        fd = (m.tip(t + dt)[0] - m.tip(t - dt)[0]) / (2 * dt)
        assert np.allclose(fd[0], vel[0], rtol=0.02, atol=1e-3 * m.peak_speed)
        assert m.lift_off_x(t) <= shp["x"].max()
        assert shp["y"].min() > -1e-9


def test_motion_choice_is_checked():
    assert make_motion("prescribed", 0.02).C == 2.92
    with pytest.raises(ValueError, match="--C"):
        make_motion("simulated", 0.02, C=3.0)
    with pytest.raises(ValueError, match="motion"):
        make_motion("kinematic", 0.02)
    with pytest.raises(ValueError, match="l_eg_m"):
        SimulatedUnfolding(-0.01)


@pytest.mark.parametrize("scene", SIMULATED, ids=lambda p: p.name)
def test_shipped_simulated_clip_carries_the_simulations_C(scene):
    s = load_scene(scene)
    meta = s.meta
    assert meta["motion"] == "simulated" and "--motion simulated" in meta["command"]
    p = predicted_prefactor()
    assert abs(meta["C"] - p.C) <= p.C_err          # the clip's run is one of the study's
    g_l = G * meta["l_eg_mm"] * 1e-3
    assert meta["peak_speed_m_s"] == pytest.approx(meta["C"] * np.sqrt(g_l))
    truth = pd.read_csv(scene / "truth.csv")
    i = int(np.argmax(truth.tip_speed_m_s))
    assert 0 < i < len(truth) - 1                   # the peak is inside the clip
    # the simulated peak is flat-topped with a +-0.2% flexural ripple, so the best frame can
    # sit a few frames from the instant of the maximum
    assert abs(truth.t_s[i] - meta["peak_time_s"]) <= 5 / s.camera.fps
    assert 0.99 * meta["peak_speed_m_s"] < truth.tip_speed_m_s[i] <= meta["peak_speed_m_s"] * 1.001


def test_smooth_peak_is_the_trend_under_the_ripple(coarse_motion):
    """The smooth peak is the vertex of the speed's top band: below the largest sample (a
    ripple crest rides on it) by well under 1%, inside the band in time, and a quadratic
    through the band has no residual larger than the band."""
    m = coarse_motion
    r = m.run
    T = np.sqrt(0.022 / G)
    t_s, c_s = m.smooth_peak()
    k = int(np.searchsorted(r.t_half, r.impact_time))
    v = r.tip_speed[:k]
    band = r.t_half[:k][v >= 0.96 * v.max()]
    assert band[0] * T <= t_s <= band[-1] * T
    assert 0.99 * v.max() < c_s <= v.max()
    assert m.smooth_peak_time() == t_s
    meta = m.meta()
    assert meta["C_smooth"] == c_s and meta["peak_time_smooth_s"] == t_s


@pytest.mark.parametrize("scene", SIMULATED, ids=lambda p: p.name)
def test_shipped_simulated_clip_records_the_smooth_peak(scene):
    meta = load_scene(scene).meta
    assert meta["C"] * 0.99 < meta["C_smooth"] < meta["C"]
    assert abs(meta["peak_time_smooth_s"] - meta["peak_time_s"]) < 0.05 * meta["peak_time_s"]
