"""The time of the peak speed t*: its interval against the truth on noisy exact positions, the
study's floor (what one polynomial of the positions can reach), and the failure statuses."""
import numpy as np
import pytest

from foldvision.bench.track_study import _poly_peak, peak_layouts, peak_time_floor, prescribed_peak
from foldvision.speed import peak_speed, tip_velocity
from foldvision.synth.motion import PrescribedUnfolding

FPS, MM_PER_PX = 1397.0, 0.268


def _cubic_motion():
    # x = 4e3 t^2 - 3e4 t^3, y = 20 t: vx peaks where ax = 8e3 - 1.8e5 t = 0, t* = 4/90 s
    t = np.arange(80) / 1000.0
    return t, 4e3 * t ** 2 - 3e4 * t ** 3, 20.0 * t, 4.0 / 90.0


def test_polynomial_peak_is_exact_and_its_weights_are_its_derivatives():
    t, x, y, t_star = _cubic_motion()
    pos = np.arange(5, 75)
    est, L = _poly_peak(t, x, y, pos, 0.04, 4)
    assert est == pytest.approx(t_star, abs=1e-12)
    # the first-order weights against finite differences of the estimator itself
    for j in (0, 17, 40, 69):
        for k, arr in enumerate((x, y)):
            bumped = arr.copy()
            bumped[pos[j]] += 1e-6
            e1 = _poly_peak(t, *((bumped, y) if k == 0 else (x, bumped)), pos, 0.04, 4)[0]
            assert (e1 - est) / 1e-6 == pytest.approx(L[k, j], rel=1e-4, abs=1e-9)


def test_floor_of_a_polynomial_motion_is_its_noise_alone():
    t, x, y, t_star = _cubic_motion()
    a = peak_time_floor(t, x, y, t_star, 0.01)
    b = peak_time_floor(t, x, y, t_star, 0.02)
    assert abs(a["bias_frames"]) < 1e-6          # a cubic is fitted exactly
    assert a["frames"] == t.size                  # so the widest window wins
    assert b["rms_frames"] == pytest.approx(2 * a["rms_frames"], rel=1e-9)
    # a window that cannot hold the motion's peak is no candidate
    assert peak_time_floor(t[:10], x[:10], y[:10], t_star, 0.01)["rms_frames"] == np.inf


def test_layouts_put_the_peak_where_asked_and_end_at_impact():
    m = PrescribedUnfolding(0.022)
    for (name, t), b in zip(peak_layouts(m, FPS, before=(9.3, 20)), (9.3, 20)):
        assert (m.peak_time - t[0]) * FPS == pytest.approx(b)
        assert t[-1] < m.duration <= t[-1] + 1.0 / FPS + 1e-12
        assert np.allclose(np.diff(t), 1.0 / FPS)


def test_t_star_interval_holds_the_truth_and_is_as_wide_as_the_errors():
    # the sample clips' layout (the peak 9.3 frames after the first frame), 0.05 px of white
    # noise: t* cannot be known to a frame here (the study's floor, 1.3 frames), so what is
    # asked is an interval that says so: it holds the truth about 95% of the time and its
    # width is the size of the errors made (3.92 sigma for a normal error), neither less
    # nor much more; and the error stays near the floor
    # the truth is the definition's (the vertex through the exact speed's top 4%)
    m = PrescribedUnfolding(0.022)
    t_def = prescribed_peak(m)[0]
    name, t = next(peak_layouts(m, FPS, before=(9.3,)))
    pos = m.tip(t)[0] * 1e3
    sigma = 0.05 * MM_PER_PX
    floor = peak_time_floor(t, pos[:, 0], pos[:, 1], t_def, sigma)["rms_frames"]
    err, hit, width = [], 0, []
    for seed in range(20):
        rng = np.random.default_rng(700 + seed)
        x = pos[:, 0] + rng.normal(0, sigma, t.size)
        y = pos[:, 1] + rng.normal(0, sigma, t.size)
        pk = peak_speed(tip_velocity(t, x, y), n_boot=50, rng=seed)
        assert pk.success and pk.status == "ok"
        err.append((pk.t_star - t_def) * FPS)
        hit += pk.t_star_ci[0] <= t_def <= pk.t_star_ci[1]
        width.append((pk.t_star_ci[1] - pk.t_star_ci[0]) * FPS)
        assert pk.t_star_ci[0] <= pk.t_star <= pk.t_star_ci[1]
    rms = float(np.sqrt(np.mean(np.square(err))))
    assert 1.0 < floor < 1.6
    assert rms < 1.6 * floor
    # 16 of these 20 (92 of 100 draws from the same seeds on): a 95% interval misses 6 of
    # 20 in 0.3% of runs, an 80% one holds 15 in 80% of them
    assert hit >= 15
    assert 2.5 < np.mean(width) / rms < 6.0


def test_peak_speed_failure_and_partial_statuses():
    t = np.arange(40) / 1000.0
    x, y = 3e4 * t ** 2 - 4e5 * t ** 3, 100.0 * t
    # every frame on the table: no flight, no peak
    none = peak_speed(tip_velocity(t, x, y, contact=np.ones(t.size, bool)), n_boot=10)
    assert not none.success and none.status == "no_flight" and np.isnan(none.t_star)
    # no bootstrap asked: the estimates, but no interval, and it says so
    pk = peak_speed(tip_velocity(t, x, y), n_boot=0)
    assert pk.success and pk.status == "no_interval" and "no interval" in pk.message
    assert np.isfinite(pk.t_star) and np.isnan(pk.t_star_ci[0]) and np.isnan(pk.v_star_ci[1])


def test_t_star_band_deepens_only_where_the_clip_cuts_the_peak_band():
    # exact positions: the 4% band fits inside the whole unfolding, but not inside a flight
    # that starts 9.3 frames before the peak (the speed is within 1% for +-17 frames)
    from foldvision.speed import PEAK_BAND

    m = PrescribedUnfolding(0.022)
    got = {}
    for name, t in peak_layouts(m, FPS, before=(9.3,)):
        pos = m.tip(t)[0] * 1e3
        pk = peak_speed(tip_velocity(t, pos[:, 0], pos[:, 1], outlier_sigma=None), n_boot=0)
        got[name] = pk.t_star_band
        # t* on the truth either way; v* (on the 4% band) low by the smoothing's bias alone
        assert abs(pk.t_star - m.peak_time) * FPS < 0.25
        assert -0.002 < pk.v_star / (m.peak_speed * 1e3) - 1 < 0
    assert got == {"peak 9.3 frames in": 2 * PEAK_BAND, "whole": PEAK_BAND}


def test_a_peak_the_quadratic_cannot_place_is_the_largest_sample_and_says_so():
    # a speed that still rises at the clip's last centred frame (the peak after the clip):
    # the quadratic through the band has no maximum inside it, t* is the largest sample's
    # time, and the message and t_star_vertex say so
    t = np.arange(40) / 1000.0
    x, y = 3e4 * t ** 2, 10.0 * t
    pk = peak_speed(tip_velocity(t, x, y), n_boot=20)
    assert pk.success and not pk.t_star_vertex
    assert pk.t_star in t and "no maximum inside it" in pk.message
    # a peak inside the clip: its vertex, not a sample
    t, x, y, t_true = _cubic_motion()
    pk = peak_speed(tip_velocity(t, x, y), n_boot=20)
    assert pk.t_star_vertex and pk.t_star not in t and "no maximum" not in pk.message
    assert abs(pk.t_star - t_true) < 0.25e-3
