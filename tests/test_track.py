"""Unfolding clips: the tip per frame, its speed and peak speed, the pipeline's unfold stage.

One short clip is rendered once (module fixture) from the prescribed unfolding, whose tip
position and velocity are exact at every frame's mid-exposure.
"""
import json
import math

import numpy as np
import pandas as pd
import pytest

from foldvision import columns as C
from foldvision.io import Frame
from foldvision.kernels import Table
from foldvision.pipeline import run_scene
from foldvision.pipeline.run import read_frames
from foldvision.scene import load_scene
from foldvision.speed import finite_difference, peak_speed, segments, tip_velocity
from foldvision.synth import scenes as synth_scenes
from foldvision.synth.imaging import Imaging
from foldvision.synth.options import Curve
from foldvision.synth.render import render_frame
from foldvision.track import MEASURED, TipTracker, find_unfold_table, locate_tip, track_tip

L_EG_MM, FPS, N = 15.0, 700.0, 40
IMAGING = Imaging(size=(240, 400), mm_per_px=L_EG_MM / 55, noise_pct=1.0, full_well=2e4,
                  baseline_frac=0.85)


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("unfold") / "clip"
    synth_scenes.unfold_scene(out, l_eg_mm=L_EG_MM, fps=FPS, n_frames=N, thickness_mm=0.5,
                              imaging=IMAGING, seed=3, jitter_s=1e-6)
    return out


def _frames(folder):
    return read_frames(load_scene(folder))


# ------------------------------------------------------------------------------ the kernel

def test_tip_of_a_still_curved_sheet_to_a_hundredth_of_a_pixel_both_polarities():
    s = np.linspace(0.0, 1.0, 400)[:, None]
    line = np.hstack([20 + 140 * s, 90 - 60 * s ** 2])         # ends at (160, 30), curved
    d = line[-1] - line[-2]
    for level, pol in ((0.2, -1), (0.95, 1)):
        img = render_frame([Curve(line, thickness_px=3.0, intensity=level)], size=(120, 200),
                           dtype=np.float32)
        r = locate_tip(img, Table(110.0, 0.0, 3.0, 0.7, pol, 0.0), guess=(157.0, 33.0),
                       direction=d, radius=10.0)
        assert r.status == "ok" and r.search == "tracked"
        assert np.hypot(r.xy[0] - 160.0, r.xy[1] - 30.0) < 0.02
        # mirrored image (x -> w - 1 - x): the same end, mirrored
        m = locate_tip(img[:, ::-1].copy(), Table(110.0, 0.0, 3.0, 0.7, pol, 0.0),
                       guess=(199 - 157.0, 33.0), direction=(-d[0], d[1]), radius=10.0)
        assert abs(m.xy[0] - (199 - r.xy[0])) < 0.03 and abs(m.xy[1] - r.xy[1]) < 0.03


def test_tip_rms_error_on_a_clip(clip):
    truth = pd.read_csv(clip / "truth.csv")
    df = track_tip(_frames(clip))
    ok = df.status.isin(MEASURED)
    assert ok.all(), df.status.value_counts()
    e = np.hypot(df.x_px - truth.tip_x_px, df.y_px - truth.tip_y_px)
    landed = truth.progress.to_numpy() >= 1.0
    assert np.sqrt(np.mean(e ** 2)) < 0.2          # the issue asks for 0.3 px
    assert np.sqrt(np.mean(e[~landed] ** 2)) < 0.1  # in flight
    # on the table the height is the lower layer's line (segment.find_table: ~0.2 px here)
    assert e.max() < 0.3
    # the claimed errors are of the right size (not 10x too small or too large)
    pull = np.hypot((df.x_px - truth.tip_x_px) / df.x_err_px,
                    (df.y_px - truth.tip_y_px) / df.y_err_px)
    assert 0.2 < np.sqrt(np.mean(pull ** 2) / 2) < 3.0
    # after impact the tip lies on the table and is found along it
    assert (df.search[landed] == "flat").all() and (df.search[~landed] != "flat").all()
    assert (df.search == "full").sum() <= 2        # only the first frames are searched


def test_track_loss_falls_back_to_a_full_search_and_says_so(clip):
    frames = list(_frames(clip))
    # a frame from much later spliced in: the prediction is far off, twice
    order = list(range(0, 12)) + [24] + list(range(12, N))
    seq = [Frame(i, frames[k].name, frames[k].path, frames[k].image, "ok", "",
                 frames[0].timestamp_s + i / FPS) for i, k in enumerate(order)]
    truth = pd.read_csv(clip / "truth.csv").iloc[order].reset_index(drop=True)
    df = track_tip(seq)
    assert df.status[12] == "reacquired" and df.search[12] == "full"
    assert "track lost" in df.message[12] and "full-frame search" in df.message[12]
    # the frames after it are searched until two agree on a motion, then tracked again
    assert (df.search[13:16] == "full").any() and (df.search[18:29] == "tracked").all()
    assert df.status.isin(MEASURED).all()
    e = np.hypot(df.x_px - truth.tip_x_px, df.y_px - truth.tip_y_px)
    assert e.max() < 0.3


def test_tip_out_of_frame_and_a_repeated_frame_are_statuses(clip):
    frames = list(_frames(clip))
    truth = pd.read_csv(clip / "truth.csv")
    table, _ = find_unfold_table([frames[0].image, frames[-1].image])
    cut = 300                                     # the tip sweeps past column 300
    tracker = TipTracker(table)
    got = []
    for k, f in enumerate(frames[:25]):
        img = f.image[:, :cut].copy()
        got.append(tracker.update(img, f.timestamp_s, index=k).status)
        if k == 5:
            got.append(tracker.update(img, f.timestamp_s + 0.5 / FPS, index=k).status)
    assert got[6] == "duplicate_frame"
    statuses = got[:6] + got[7:]
    x = truth.tip_x_px[:25].to_numpy()
    # past the edge, or too near it for the profile beyond the end to be seen (~8 px)
    assert all(s == "tip_out_of_frame" for s, xk in zip(statuses, x) if xk > cut - 1)
    assert all(s in MEASURED for s, xk in zip(statuses, x) if xk < cut - 12)


# ------------------------------------------------------------------------------- the speed

def test_smoothing_differentiator_beats_a_finite_difference_and_follows_real_times():
    rng = np.random.default_rng(1)
    fps = 1000.0
    t = np.arange(200) / fps + rng.normal(0, 2e-6, 200)            # a jittery clock
    keep = np.ones(200, bool)
    keep[[60, 61, 120]] = False                                     # dropped frames
    t = t[keep]
    x = 80.0 * np.sin(9.0 * t) + rng.normal(0, 0.1, t.size)         # px, 0.1 px noise
    y = 40.0 * t ** 2 + rng.normal(0, 0.1, t.size)
    vx_true, vy_true = 720.0 * np.cos(9.0 * t), 80.0 * t
    v = tip_velocity(t, x, y)
    fd = finite_difference(t, x, y)
    inner = slice(5, -5)
    err = np.hypot(v.vx - vx_true, v.vy - vy_true)[inner]
    err_fd = np.hypot(fd.vx - vx_true, fd.vy - vy_true)[inner]
    rms, rms_fd = np.sqrt(np.nanmean(err ** 2)), np.sqrt(np.nanmean(err_fd ** 2))
    assert rms < rms_fd / 4
    assert v.window >= 5                           # the data asked for smoothing
    # the claimed uncertainty is about the error made
    pull = ((v.vx - vx_true) / v.vx_err)[inner]
    assert 0.6 < np.sqrt(np.nanmean(pull ** 2)) < 1.6
    # a frame whose time does not advance is left out, not differentiated through
    t2 = t.copy()
    t2[50] = t2[49]
    v2 = tip_velocity(t2, x, y)
    assert np.isnan(v2.vx[50]) and np.isfinite(v2.vx[49]) and np.isfinite(v2.vx[51])


def test_segments_split_at_contact_and_long_gaps():
    t = np.arange(20.0)
    valid = np.ones(20, bool)
    valid[8:13] = False                            # five frames lost
    contact = np.zeros(20, bool)
    contact[16:] = True
    assert segments(t, valid, contact) == [(0, 8), (13, 16), (16, 20)]


def test_peak_speed_and_its_time_against_the_truth(clip):
    scene = load_scene(clip)
    truth = pd.read_csv(clip / "truth.csv")
    df = track_tip(_frames(clip))
    mpp = scene.camera.mm_per_px
    ok = df.status.isin(MEASURED).to_numpy()
    vel = tip_velocity(df.t_s, df.x_px * mpp, -df.y_px * mpp, valid=ok,
                       contact=(df.search == "flat").to_numpy())
    pk = peak_speed(vel, rng=np.random.default_rng(0))
    v_star = scene.meta["peak_speed_m_s"]
    # the clip's clock against the motion's (0 at release)
    t_star = scene.meta["peak_time_s"] - truth.t_s[0] + df.t_s[0]
    assert pk.success and abs(pk.v_star / 1e3 / v_star - 1) < 0.02
    assert abs(pk.t_star - t_star) * FPS < 1.0
    assert pk.v_star_ci[0] < pk.v_star < pk.v_star_ci[1]
    # speeds in flight within 1% of the truth, and no smoothing across the impact
    fly = ok & (truth.progress.to_numpy() < 1)
    rel = np.abs(vel.speed[fly] / 1e3 / truth.tip_speed_m_s[fly] - 1)
    assert np.median(rel) < 0.01
    assert np.all(vel.speed[truth.progress.to_numpy() >= 1][1:] / 1e3 < 0.05)
    # the same seed gives the same interval
    assert peak_speed(vel, rng=np.random.default_rng(0)).v_star_ci == pk.v_star_ci


# ------------------------------------------------------------------------------ the pipeline

def test_analyze_writes_the_columns_summary_and_chronophotograph(clip, tmp_path):
    out = tmp_path / "out"
    res = run_scene(clip, out, overlays=2)
    got = pd.read_csv(out / "measurements.csv", keep_default_na=False, na_values=[""])
    assert list(got.columns) == C.unfold_columns({"tip", "speed"}, l_eg=True)
    for name in ("t_s", "tip_x_mm", "tip_y_mm", "tip_vx_m_s", "tip_vy_m_s", "tip_speed_m_s",
                 "tip_x_err_mm", "tip_y_err_mm", "tip_vx_err_m_s", "tip_vy_err_m_s",
                 "tip_speed_err_m_s"):
        assert name in got
    truth = pd.read_csv(clip / "truth.csv")
    ok = got.status.isin(MEASURED)
    assert ok.all()
    # velocities in the table frame (x along +column, y up) are the theory frame's here
    fly = (truth.progress < 1).to_numpy() & ok.to_numpy()
    assert np.median(np.abs(got.tip_vx_m_s - truth.tip_vx_m_s)[fly]) < 0.01
    assert np.median(np.abs(got.tip_vy_m_s - truth.tip_vy_m_s)[fly]) < 0.01
    # heights above the lower layer's centreline, in mm
    assert np.median(np.abs(got.tip_y_mm - truth.tip_y_mm)[ok]) < 0.03
    summary = json.loads((out / "summary.json").read_text())
    pk = summary["results"]["peak_speed"]
    meta = load_scene(clip).meta
    assert abs(pk["v_star_m_s"] / meta["peak_speed_m_s"] - 1) < 0.02
    lo, hi = pk["v_star_ci_m_s"]
    assert lo < pk["v_star_m_s"] < hi
    # how t* was placed is in the summary, and the message says so where the clip starts on
    # the top (this short clip does); t*'s interval holds t*
    assert isinstance(pk["t_star_vertex"], bool) and isinstance(pk["t_star_cut"], bool)
    assert pk["t_star_cut"] == ("cuts the" in pk["message"])
    t_lo, t_hi = pk["t_star_ci_s"]
    assert t_lo <= pk["t_star_s"] <= t_hi
    assert abs(pk["C"] / 2.92 - 1) < 0.02 and pk["l_eg_mm"] == pytest.approx(L_EG_MM)
    assert summary["timing"]["n_timestamps"] == N and summary["timing"]["agree"]
    assert (out / "chronophotograph.png").stat().st_size > 10000
    assert summary["results"]["chronophotograph"] == "chronophotograph.png"
    assert "chronophotograph.png" in summary["outputs"]
    assert len(summary["overlays"]) == 2
    assert res.plan.runs("track_tip") and res.plan.runs("peak_speed")


def test_unreadable_frame_still_has_a_row_and_the_rest_are_tracked(scene_copy, tmp_path):
    bad = scene_copy / "frame_0020.png"
    bad.write_bytes(bad.read_bytes()[:500])
    res = run_scene(scene_copy, tmp_path / "out", overlays=0, jobs=2)
    t = res.measurements
    assert len(t) == N and t.frame.tolist() == list(range(N))
    row = t.set_index("file").loc["frame_0020.png"]
    assert row.status == "truncated" and "frame_0020.png" in row.message
    assert np.isnan(row.tip_x_mm) and np.isnan(row.tip_speed_m_s)
    others = t[t.file != "frame_0020.png"]
    assert others.status.isin(MEASURED).all()
    assert np.isfinite(others.tip_speed_m_s).all()   # the gap of one frame is bridged


def test_jittery_timestamps_and_a_dropped_frame(scene_copy, tmp_path):
    stamps = pd.read_csv(scene_copy / "timestamps.csv")
    names = sorted(p.name for p in scene_copy.glob("frame_*.png"))
    drop = names[17]
    (scene_copy / drop).unlink()                     # the camera lost frame 17
    # timestamps by file name, so that they follow the files, not the positions
    stamps = pd.DataFrame({"frame": names, "t_s": stamps.t_s}).query("frame != @drop")
    stamps.to_csv(scene_copy / "timestamps.csv", index=False, float_format="%.9f")
    res = run_scene(scene_copy, tmp_path / "out", overlays=0)
    timing = res.summary["timing"]
    assert timing["dropped_frames"] == 1 and list(timing["gaps_after"]) == [16]
    assert "dropped" in timing["message"] and timing["max_jitter_s"] < 2e-5
    t = res.measurements
    # the frame after the gap says so, and stays measured
    assert t.status[17] in MEASURED and "1 frame(s) dropped before this one" in t.message[17]
    assert not any("dropped" in str(m) for m in t.message.drop(17))
    assert res.summary["results"]["speed"]["clock"]["status"] == "regular"
    assert len(t) == N - 1
    np.testing.assert_allclose(t.t_s, stamps.t_s, rtol=0, atol=1e-9)
    truth = pd.read_csv(scene_copy / "truth.csv").query("file != @drop").reset_index(drop=True)
    fly = (truth.progress < 1).to_numpy()
    around = fly & (np.abs(np.arange(N - 1) - 16.5) < 4)
    rel = np.abs(t.tip_speed_m_s / truth.tip_speed_m_s - 1)[around]
    assert rel.max() < 0.01, rel


def test_an_unfold_scene_without_fps_but_with_timestamps_is_timed(scene_copy, tmp_path):
    text = (scene_copy / "scene.toml").read_text().replace("fps = 700.0\n", "")
    (scene_copy / "scene.toml").write_text(text)
    res = run_scene(scene_copy, tmp_path / "out", overlays=0,)
    assert res.summary["timing"]["nominal_fps"] is None
    assert math.isfinite(res.summary["results"]["peak_speed"]["v_star_m_s"])


def test_peak_time_of_exact_positions_within_a_quarter_frame():
    # the method's own bias (no noise): exact tip positions of the prescribed motion,
    # the peak in the middle of a clip from release and 9 frames from a late clip's start
    from foldvision.synth.motion import PrescribedUnfolding

    for l_eg, fps, late in ((0.008, 1069.0, False), (0.022, 1397.0, False),
                            (0.022, 1397.0, True), (0.008, 500.0, False)):
        m = PrescribedUnfolding(l_eg)
        if late:
            t = m.duration + (10 - np.arange(70)[::-1]) / fps
        else:
            t = (np.arange(int(m.duration * fps) + 16) - 5) / fps
        pos, _ = m.tip(t)
        flight = t < m.duration
        for window in (None, 4):               # the data's own choice (2 here), and a wider
            vel = tip_velocity(t, pos[:, 0], pos[:, 1], valid=flight, window=window,
                               outlier_sigma=None)
            pk = peak_speed(vel, n_boot=20)
            assert abs(pk.t_star - m.peak_time) * fps < 0.25, (l_eg, fps, late, window)
            if window is None:   # v* low by the smoothing's bias only (0.42% at 500 fps)
                assert -0.005 < pk.v_star / m.peak_speed - 1 < 0


def test_regular_clock_takes_out_stamp_jitter_and_keeps_drops_and_uneven_clocks():
    from foldvision.track.clock import regular_clock

    rng = np.random.default_rng(4)
    k = np.r_[0:30, 32:60]                                   # two frames dropped
    true = 0.2 + k / 1397.0
    fit = regular_clock(true + rng.normal(0, 2e-6, k.size), nominal_fps=1397.0)
    assert fit.success and fit.status == "regular"
    np.testing.assert_array_equal(fit.steps, k)
    assert np.abs(fit.times - true).max() < 1.5e-6            # better than any one stamp
    assert 1e-6 < fit.residual_rms_s < 3e-6
    # a nominal rate 0.5% off: the steps still come from the stamps, the period is fitted
    fit = regular_clock(true, nominal_fps=1390.0)
    assert fit.status == "regular" and abs(1 / fit.period_s - 1397.0) < 1e-6
    # frames that really are uneven (a webcam): the stamps are used as they are
    uneven = np.cumsum(rng.uniform(0.025, 0.045, 40))
    fit = regular_clock(uneven, nominal_fps=30.0)
    assert not fit.success and fit.status == "irregular" and "uneven" in fit.message
    np.testing.assert_array_equal(fit.times, uneven)
    # too little to fit, and NaN (unknown) times left alone
    assert regular_clock([0.0, np.nan, 0.1]).status == "too_few"
    t = true.copy()
    t[5] = np.nan
    assert np.isnan(regular_clock(t).times[5])


def test_the_intervals_reach_the_truth_when_the_smoothing_biases_the_estimate():
    # exact positions, a wide window imposed: the estimates are off by the smoothing's and
    # the quadratic's biases alone, which a bootstrap of residuals cannot see
    from foldvision.synth.motion import PrescribedUnfolding

    m = PrescribedUnfolding(0.008)
    fps = 500.0
    t = np.arange(int(m.duration * fps)) / fps
    pos, _ = m.tip(t)
    rng = np.random.default_rng(2)
    x, y = pos[:, 0] + rng.normal(0, 1e-7, t.size), pos[:, 1] + rng.normal(0, 1e-7, t.size)
    pk = peak_speed(tip_velocity(t, x, y, window=6, outlier_sigma=None), n_boot=100)
    bias = pk.v_star - m.peak_speed
    assert bias < -0.02 * m.peak_speed                 # biased low by 3%: the premise
    assert pk.v_star_ci[0] <= pk.v_star < pk.v_star_ci[1]
    # the interval reaches up to the truth but for the bias's higher orders (the estimate
    # is its leading term: 93% of it here)
    assert m.peak_speed - pk.v_star_ci[1] < 0.1 * abs(bias)
    assert pk.v_star_ci[1] - pk.v_star_ci[0] < 1.5 * abs(bias)
    assert pk.t_star_ci[0] <= pk.t_star <= pk.t_star_ci[1]


def test_frames_that_claim_a_larger_error_weigh_less():
    # a speck on the end moves a few frames by 1 px, and the tracker says those frames are
    # uncertain (its fit's error): weighted by it, the speed does not follow them
    rng = np.random.default_rng(5)
    t = np.arange(80) / 1000.0
    x, y = 3e4 * t ** 2, 500.0 * t
    err = np.full(t.size, 0.03)
    bad = np.array([20, 21, 40, 57])
    err[bad] = 0.8
    xm = x + rng.normal(0, 0.03, t.size)
    ym = y + rng.normal(0, 0.03, t.size)
    xm[bad] += 1.0 * rng.choice([-1, 1], bad.size)
    ym[bad] -= 0.7
    vx_true = 6e4 * t
    plain = tip_velocity(t, xm, ym, outlier_sigma=None)
    weighted = tip_velocity(t, xm, ym, outlier_sigma=None, err=err)
    e_plain = np.sqrt(np.nanmean((plain.vx - vx_true) ** 2 + (plain.vy - 500.0) ** 2))
    e_w = np.sqrt(np.nanmean((weighted.vx - vx_true) ** 2 + (weighted.vy - 500.0) ** 2))
    assert e_w < e_plain / 3
    # the claimed velocity errors stay the size of the errors made
    pull = ((weighted.vx - vx_true) / weighted.vx_err)[5:-5]
    assert 0.5 < np.sqrt(np.nanmean(pull ** 2)) < 2.0
    # claimed errors below the typical one do not make a frame weigh more
    err2 = err.copy()
    err2[30] = 1e-6
    again = tip_velocity(t, xm, ym, outlier_sigma=None, err=err2)
    np.testing.assert_allclose(again.vx, weighted.vx)


def test_worker_processes_are_not_forked_from_a_process_that_ran_opencv():
    # a fork copies OpenCV's thread-pool locks as they are; workers come from a server
    from foldvision.pipeline.loop import worker_context

    assert worker_context().get_start_method() in ("forkserver", "spawn")
