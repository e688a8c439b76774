"""What t* is (foldvision.speed.peak, "What t* is"): the vertex of the quadratic through the
speed's top 4%, computed from the exact motion for the bench's truth; and how the estimate
and its interval behave where the clip starts on the top or the top is flat."""
import numpy as np
import pytest

from foldvision.bench.track import ROOT, true_peak
from foldvision.bench.track_study import prescribed_peak
from foldvision.scene import load_scene
from foldvision.speed import peak_speed, tip_velocity
from foldvision.speed.peak import top_vertex
from foldvision.synth.motion import PrescribedUnfolding
from foldvision.synth.simulated_motion import SimulatedUnfolding


def test_top_vertex_is_the_centre_of_a_rippled_top_not_its_highest_crest():
    t = np.linspace(0.0, 1.0, 20001)
    smooth = 1.0 - 2.0 * (t - 0.4) ** 2              # within 4% of 1 for |t - 0.4| < 0.141
    tv, vv = top_vertex(t, smooth)
    assert tv == pytest.approx(0.4, abs=1e-9) and vv == pytest.approx(1.0, abs=1e-9)
    # a 0.3% ripple with 20 crests over the top and one 0.4% bump on it: the largest sample
    # jumps to the bump's crest, the vertex stays at the centre
    rippled = (smooth + 0.003 * np.cos(2 * np.pi * (t - 0.43) / 0.014)
               + 0.004 * np.exp(-((t - 0.43) / 0.01) ** 2))
    tv, vv = top_vertex(t, rippled)
    assert abs(t[np.argmax(rippled)] - 0.4) > 0.02
    assert abs(tv - 0.4) < 0.002 and abs(vv - 1.0) < 0.001
    # a speed still rising at the end has no vertex: NaN, not a number made up
    assert np.isnan(top_vertex(t, t)[0]) and np.isnan(top_vertex(t[:2], t[:2])[1])


def test_the_definition_on_the_prescribed_motion_lies_just_before_its_maximum():
    # the prescribed top rises slowly and falls faster before the impact: the quadratic's
    # vertex lies before the closed-form maximum, by 0.1-0.26 frames at these rates
    for l_eg, fps in ((0.008, 1069.0), (0.022, 1397.0), (0.034, 1397.0)):
        m = PrescribedUnfolding(l_eg)
        tv, vv = prescribed_peak(m)
        assert -0.3 < (tv - m.peak_time) * fps < -0.08, (l_eg, fps)
        assert -2e-3 < vv / m.peak_speed - 1 < 0


def test_bench_truth_reads_the_motion_by_the_definition():
    sim = load_scene(ROOT / "unfold_sim_l08mm")
    t, v = true_peak(sim)
    assert t == sim.meta["peak_time_smooth_s"]
    assert v / sim.meta["peak_speed_m_s"] == pytest.approx(sim.meta["C_smooth"] / sim.meta["C"])
    # the simulated clip's largest sample rides a crest 1.6 frames after the top's centre
    assert 1.2 < (sim.meta["peak_time_s"] - t) * sim.camera.fps < 2.0
    pre = load_scene(ROOT / "unfold_l22mm")
    assert true_peak(pre) == prescribed_peak(PrescribedUnfolding(pre.meta["l_eg_mm"] * 1e-3))
    # a [meta] that does not rebuild its motion is refused, with the folder named
    pre.meta["peak_time_s"] += 1e-3
    with pytest.raises(ValueError, match="unfold_l22mm.*does not rebuild"):
        true_peak(pre)


def test_a_peak_before_the_first_centred_frame_is_that_frame_and_the_interval_reaches_it():
    # the speed 100 - 1e4 t^2 peaks at t = 0, before the first frame whose window is
    # centred: t* is the band's first frame (not the largest sample's, not the vertex
    # beyond the data), says so, and its interval reaches back over the true peak
    t = np.arange(40) / 1000.0
    rng = np.random.default_rng(1)
    x = 100.0 * t - 1e4 * t ** 3 / 3 + rng.normal(0, 1e-4, t.size)
    y = 1.0 * t + rng.normal(0, 1e-4, t.size)
    vel = tip_velocity(t, x, y, window=3, outlier_sigma=None)
    pk = peak_speed(vel, n_boot=50)
    first = t[np.flatnonzero(vel.centred)[0]]
    assert pk.success and not pk.t_star_vertex and pk.t_star == pytest.approx(first)
    assert "frame nearest the quadratic's maximum" in pk.message
    assert pk.t_star_ci[0] <= 0.0 < pk.t_star_ci[1]
    assert pk.t_star_span[0] <= 0.0


@pytest.fixture(scope="module")
def coarse_sim():
    # a coarse simulation (1 s): flat, rippled top like the shipped simulated clips'
    return SimulatedUnfolding(0.008, n_free=24, dt=6e-3)


def test_simulated_top_cut_by_the_clip_start_is_within_a_frame_and_its_interval_says_so(coarse_sim):
    # the simulated sample clips' layout: the flight starts ~4 frames before the top's
    # centre, so the 4% band is one-sided; against the definition from the simulation's own
    # speeds, t* within a frame and the interval (which reaches over the one-sided fit's
    # model error) holding it, on most noise draws
    m, fps = coarse_sim, 1069.0
    t_def = m.smooth_peak_time()
    t = t_def - 4.2 / fps + np.arange(40) / fps
    t = t[t < m.duration]
    pos = m.tip(t)[0] * 1e3
    s_mm = 0.03 * 0.14                            # 0.03 px at the l08 clip's 0.14 mm/px
    err, hit = [], 0
    for seed in range(8):
        rng = np.random.default_rng(40 + seed)
        x, y = pos[:, 0] + rng.normal(0, s_mm, t.size), pos[:, 1] + rng.normal(0, s_mm, t.size)
        pk = peak_speed(tip_velocity(t, x, y), n_boot=60, rng=seed)
        assert pk.success and pk.t_star_cut
        err.append((pk.t_star - t_def) * fps)
        hit += pk.t_star_ci[0] <= t_def <= pk.t_star_ci[1]
    err = np.asarray(err)
    assert np.sqrt(np.mean(err ** 2)) < 1.0 and np.sum(np.abs(err) <= 1.0) >= 6
    assert hit >= 6
