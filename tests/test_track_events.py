"""What can happen to a tip in a real clip, each on a rendered clip with exact truth: it strikes
the table and bounces, it leaves the frame and comes back, the camera repeats or drops a frame,
and its timestamps disagree with the rate it was set to. Each frame's status says what
happened.

Two clips (module fixtures, 1-2 s each to render): the prescribed unfolding with a restitution
of 0.5 at 700 fps, from 10 frames before the first impact through a 17-frame bounce (11.6 px
high), a second bounce of 9 frames (2.9 px) and the sheet coming to rest; and a whole
unfolding from release at 250 fps.
"""
import dataclasses
import shutil

import numpy as np
import pandas as pd
import pytest

from foldvision.bench.track import make_clip
from foldvision.io import Frame
from foldvision.pipeline import run_scene
from foldvision.pipeline.run import read_frames
from foldvision.scene import load_scene
from foldvision.synth.imaging import Imaging
from foldvision.synth.motion import PrescribedUnfolding
from foldvision.track import MEASURED, find_unfold_table, locate_tip, track_tip
from foldvision.track.window import geometry

L_EG_MM, FPS, N = 15.0, 700.0, 46
IMAGING = Imaging(size=(240, 400), mm_per_px=L_EG_MM / 55, noise_pct=1.0, full_well=2e4,
                  baseline_frac=0.85)
MOTION = PrescribedUnfolding(L_EG_MM * 1e-3, restitution=0.5)


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("bounce") / "clip"
    times = MOTION.duration + (np.arange(N) - 10) / FPS
    return make_clip(out, l_eg_mm=L_EG_MM, fps=FPS, n_frames=N, thickness_mm=0.5,
                     imaging=IMAGING, seed=7, times=times, motion=MOTION, jitter_s=1e-6,
                     n_sub=6)          # 2.6 px of smear at impact: 0.4 px sub-steps


def _frames(folder):
    return read_frames(load_scene(folder))


def _height_px(truth):
    return truth.tip_y_mm.to_numpy() / IMAGING.mm_per_px


def test_the_bouncing_motion_is_continuous_and_comes_to_rest():
    t = MOTION.duration + np.linspace(-0.05, 0.4, 4001) * MOTION.duration
    pos, vel = MOTION.tip(t)
    assert np.all(pos[:, 1] >= -1e-12)                   # never below the table
    # the velocity is the derivative of the position (away from the impacts)
    h = 1e-7
    for tk in MOTION.duration * np.array([0.5, 1.05, 1.12, 1.2]):
        a, b = MOTION.tip([tk - h, tk + h])[0]
        np.testing.assert_allclose((b - a) / (2 * h), MOTION.tip(tk)[1][0], rtol=1e-5)
    # each impact reverses the vertical velocity, scaled by the restitution
    (a0, b0), (a1, _) = MOTION.bounces()[:2]
    v_in = MOTION.tip(a0 - 1e-9)[1][0]
    v_out = MOTION.tip(a0 + 1e-9)[1][0]
    assert v_in[1] < 0 < v_out[1]
    np.testing.assert_allclose(np.hypot(*v_out), 0.5 * np.hypot(*v_in), rtol=1e-4)
    assert b0 == a1 and MOTION.tip(t[-1])[1][0].tolist() == [0.0, 0.0]   # at rest at the end
    with pytest.raises(ValueError, match="restitution"):
        PrescribedUnfolding(0.01, restitution=1.2)


def test_a_tip_that_strikes_the_table_and_bounces(clip):
    truth = pd.read_csv(clip / "truth.csv")
    df = track_tip(_frames(clip))
    assert df.status.isin(MEASURED).all(), df.status.value_counts()
    e = np.hypot(df.x_px - truth.tip_x_px, df.y_px - truth.tip_y_px).to_numpy()
    h = _height_px(truth)
    search = df.search.to_numpy()
    clear = h > 3.5                       # the end's band clear of the layer's
    assert (search[clear] != "flat").all() and e[clear].max() < 0.3
    assert np.sqrt(np.mean(e[clear] ** 2)) < 0.12
    # at rest on the table (and lifted by under a pixel) the end is found along the table
    assert (search[h < 0.3] == "flat").all()
    # in between, where the end's band overlaps the layer's, never off by more than the lift
    # plus a little (the flat model alone was off by the whole lift: up to 2.9 px); a
    # landing frame is put on the table's line, off by the lift at mid-exposure (0.98 px
    # here), which its error covers (below)
    assert (e <= h + 0.3).all() and e.max() < 1.0
    low = (h >= 1.0) & (h <= 3.5)
    assert (search[low] != "flat").mean() > 0.8
    # the claimed errors cover what the overlap costs
    pull = np.hypot((df.x_px - truth.tip_x_px) / df.x_err_px,
                    (df.y_px - truth.tip_y_px) / df.y_err_px).to_numpy()
    assert np.sqrt(np.mean(pull[low] ** 2) / 2) < 3.0


def test_a_landing_frame_says_so_and_its_error_covers_the_lift(clip):
    # the first frame found lying on the table after frames in the air: the tip landed
    # during the interval and may still have been up to the clearance above the line at
    # mid-exposure; the flat model puts it on the line
    truth = pd.read_csv(clip / "truth.csv")
    df = track_tip(_frames(clip))
    flat = (df.search == "flat").to_numpy() & df.status.isin(MEASURED).to_numpy()
    landed = flat & ~np.r_[True, flat[:-1]]
    assert landed.sum() >= 2                       # the impact and the end of the bounce
    assert all("landed" in m for m in df.message[landed])
    assert not any("landed" in m for m in df.message[flat & ~landed])
    dy = (df.y_px - truth.tip_y_px).to_numpy()
    assert (np.abs(dy[landed]) < 3 * df.y_err_px.to_numpy()[landed]).all()


def test_the_pipeline_splits_the_speed_at_each_impact(clip, tmp_path):
    res = run_scene(clip, tmp_path / "out", overlays=0)
    m = res.measurements
    truth = pd.read_csv(clip / "truth.csv")
    speed = res.summary["results"]["speed"]
    first = int(np.argmax(truth.progress.to_numpy() >= 1.0))
    assert speed["impact_frames"][0] == first and len(speed["impact_frames"]) >= 2
    # the fits do not reach across an impact: the bounce's take-off speed is half the
    # impact speed (restitution 0.5), not a blend of the two
    h = _height_px(truth)
    air = (h > 3.5) & (np.arange(N) > first) & m.status.isin(MEASURED).to_numpy()
    rel = np.abs(m.tip_speed_m_s / truth.tip_speed_m_s - 1)[air]
    assert np.median(rel) < 0.05 and rel.max() < 0.25, rel
    up = air & (truth.tip_vy_m_s.to_numpy() > 0)
    assert (m.tip_vy_m_s[up] > 0).all()
    assert res.summary["results"]["speed"]["clock"]["status"] == "regular"


def first_rest(truth) -> int:
    return int(np.argmax(truth.progress.to_numpy() >= 1.0))


@pytest.fixture(scope="module")
def from_release(tmp_path_factory):
    """A clip from release to rest at 250 fps with a short shutter (0.15 of the interval:
    2.5 px of smear at the peak speed), whose tip rises 148 px over the top."""
    out = tmp_path_factory.mktemp("release") / "clip"
    motion = PrescribedUnfolding(L_EG_MM * 1e-3)
    fps = 250.0
    n = int(motion.duration * fps) + 6
    imaging = dataclasses.replace(IMAGING, exposure=0.15)
    return make_clip(out, l_eg_mm=L_EG_MM, fps=fps, n_frames=n, thickness_mm=0.5,
                     imaging=imaging, seed=9, times=(np.arange(n) - 3) / fps, motion=motion,
                     n_sub=4)          # 2.5 px of smear: 0.6 px sub-steps


def test_a_tip_that_leaves_the_frame_and_comes_back(from_release):
    frames = list(_frames(from_release))
    truth = pd.read_csv(from_release / "truth.csv")
    table = find_unfold_table([frames[0].image, frames[-1].image])[0]
    # the frame's top 60 rows cut off: the tip rises out of the picture and falls back in
    top = 60
    seq = [Frame(f.index, f.name, f.path, f.image[top:].copy(), "ok", "", f.timestamp_s)
           for f in frames]
    df = track_tip(seq, table=dataclasses.replace(table, row0=table.row0 - top))
    y = truth.tip_y_px.to_numpy() - top
    st = df.status.to_numpy()
    out = y < 0
    assert out.sum() >= 4 and (st[out] == "tip_out_of_frame").all(), st[out]
    assert "out of the frame" in df.message[np.flatnonzero(out)[0]]
    # within the profile's reach of the edge (8 px here) it is out of frame or measured
    edge = (y >= 0) & (y < 10)
    assert all(s in ("tip_out_of_frame", *MEASURED) for s in st[edge])
    # the first frame it is seen again says so; the frames clear of the edge are measured
    # (those before release rest on the lower layer)
    back = np.flatnonzero((st != "tip_out_of_frame") & (np.arange(len(st)) >
                                                       np.flatnonzero(out)[-1]))[0]
    assert st[back] == "reacquired" and "back in the frame" in df.message[back]
    assert df.search[back] == "full"
    moving = _height_px(truth) > 3.5       # off the layer and the table
    clear = (y > 10) & moving
    assert all(s in MEASURED for s in st[clear]), st[clear]
    e = np.hypot(df.x_px - truth.tip_x_px, df.y_px + top - truth.tip_y_px).to_numpy()
    # above the background filter's reach of the layer, 0.4 px at most; within it (the
    # first frames off the layer) the filter's window holds the layer, which pulls the end
    # by up to half a pixel (0.46 px measured at 4.8 px of height, a known shortfall that
    # its error, 0.1 px, does not show)
    _, _, _, cut, reach = geometry(table)
    above = clear & (_height_px(truth) > cut + reach)
    assert above.sum() > 20 and np.nanmax(e[above]) < 0.4
    assert np.nanmax(e[clear & ~above]) < 0.5
    # the same clip uncut: the tip is measured throughout its flight
    whole = track_tip(frames)
    assert whole.status[clear | (out & moving)].isin(MEASURED).all()


def test_a_repeated_frame_is_a_status_and_the_speed_goes_on(scene_copy, tmp_path):
    names = sorted(p.name for p in scene_copy.glob("frame_*.png"))
    # the camera wrote frame 5's pixels again as frame 6 (with frame 6's timestamp)
    shutil.copy(scene_copy / names[5], scene_copy / names[6])
    res = run_scene(scene_copy, tmp_path / "out", overlays=0)
    m = res.measurements
    assert len(m) == N and m.status[6] == "duplicate_frame"
    assert "identical" in m.message[6] and np.isnan(m.tip_speed_m_s[6])
    truth = pd.read_csv(scene_copy / "truth.csv")
    around = [3, 4, 7, 8]
    rel = np.abs(m.tip_speed_m_s / truth.tip_speed_m_s - 1)[around]
    assert rel.max() < 0.02, rel


def test_timestamps_that_disagree_with_the_nominal_rate(scene_copy, tmp_path):
    # the camera was set to 686 fps but ran at 700 (the timestamps say so): the frame
    # times follow the stamps, the summary says they disagree, the speeds are right
    text = (scene_copy / "scene.toml").read_text().replace("fps = 700.0", "fps = 686.0")
    (scene_copy / "scene.toml").write_text(text)
    res = run_scene(scene_copy, tmp_path / "out", overlays=0)
    timing = res.summary["timing"]
    assert not timing["agree"] and "686" in timing["message"]
    clock = res.summary["results"]["speed"]["clock"]
    assert clock["status"] == "regular" and abs(clock["fps"] / FPS - 1) < 1e-4
    m = res.measurements
    truth = pd.read_csv(scene_copy / "truth.csv")
    stamps = pd.read_csv(scene_copy / "timestamps.csv").t_s
    np.testing.assert_allclose(m.t_s, stamps, rtol=0, atol=1e-9)
    fly = (truth.progress.to_numpy() < 1) & (np.arange(N) < first_rest(truth))
    rel = np.abs(m.tip_speed_m_s / truth.tip_speed_m_s - 1)[fly]
    assert np.median(rel) < 0.01, rel
    # and without timestamps the nominal rate is all there is: the speeds are 2% off,
    # as they must be
    (scene_copy / "timestamps.csv").unlink()
    text = text.replace('timestamps = "timestamps.csv"\n', "")
    (scene_copy / "scene.toml").write_text(text)
    res = run_scene(scene_copy, tmp_path / "out2", overlays=0)
    rel = (res.measurements.tip_speed_m_s / truth.tip_speed_m_s)[fly]
    assert abs(np.median(rel) - 686.0 / 700.0) < 0.01


def test_every_frame_of_a_bounce_searched_without_a_prediction(clip):
    # as after a lost track: no memory of the last frame. An end lifted off the table by
    # less than the search's cut is found along the table and then looked at as the tracker
    # looks at a tip that lay there (it was put on the table, up to 4.6 px off)
    frames = list(_frames(clip))
    truth = pd.read_csv(clip / "truth.csv")
    table = find_unfold_table([frames[0].image, frames[-1].image])[0]
    h = _height_px(truth)
    # the end's travel during the exposure: at the impact (1.02 m/s) it is 2.7 px of the fall,
    # and the end seen is that smear's, above the mid-exposure truth on the table
    smear = truth.tip_speed_m_s.to_numpy() * 1e3 * IMAGING.exposure / FPS / IMAGING.mm_per_px
    impact = (smear > 2.0) & (h < 0.5 * smear)   # the exposure reaches the table
    assert impact.sum() == 1
    for k, f in enumerate(frames):
        r = locate_tip(f.image, table)
        assert r.ok, (k, r)
        e = np.hypot(r.xy[0] - truth.tip_x_px[k], r.xy[1] - truth.tip_y_px[k])
        if impact[k]:
            # there the stated error must cover the miss
            assert e <= 2.0 * np.hypot(*r.err), (k, e, r)
        else:
            # off by no more than the lift where the end's band overlaps the layer's
            assert e <= max(h[k], 0.0) + 0.3, (k, e, h[k], r)
