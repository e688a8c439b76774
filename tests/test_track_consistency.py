"""A tracked tip checked against the smooth motion through its neighbours."""
import numpy as np
import pandas as pd
from foldvision.track import MEASURED
from foldvision.track.consistency import inconsistent_frames
from foldvision.track.tracker import check_neighbours

FPS = 1397.0


def _flight(n=70, sd=0.05, seed=0):
    """A tip sweeping an arc of radius 60 px at up to ~3.6 px a frame, speeding up, with
    Gaussian noise of the stated one-sigma ``sd`` px in x and y."""
    t = np.arange(n) / FPS
    phi = 0.3 + 2.2 * (t / t[-1]) ** 2
    rng = np.random.default_rng(seed)
    x = 200 + 60 * np.cos(phi) + rng.normal(0, sd, n)
    y = 150 - 60 * np.sin(phi) + rng.normal(0, sd, n)
    return t, x, y, np.full(n, sd), np.full(n, sd)


def test_a_frame_off_its_neighbours_beyond_its_error_is_flagged_with_its_miss():
    t, x, y, ex, ey = _flight()
    x[40] += 0.8
    y[40] -= 0.6                       # 1 px off, stated 0.05: a fibre moved the step
    got = inconsistent_frames(t, x, y, ex, ey, np.ones(t.size, bool))
    assert list(got) == [40]
    dx, dy = got[40]
    assert abs(dx - 0.8) < 0.15 and abs(dy + 0.6) < 0.15


def test_honest_noise_flags_nothing():
    # 20 tracks of 70 frames whose errors are as stated: at 5 sigma none is flagged
    for seed in range(20):
        t, x, y, ex, ey = _flight(sd=0.1, seed=seed)
        assert inconsistent_frames(t, x, y, ex, ey, np.ones(t.size, bool)) == {}


def test_a_miss_within_the_stated_error_is_not_flagged():
    t, x, y, ex, ey = _flight()
    x[30] += 1.0
    ex[30] = ey[30] = 1.0              # the fit itself said it was uncertain by 1 px
    assert inconsistent_frames(t, x, y, ex, ey, np.ones(t.size, bool)) == {}


def test_two_neighbouring_bad_frames_do_not_excuse_each_other():
    t, x, y, ex, ey = _flight()
    x[38] += 1.5
    x[39] += 1.0
    assert sorted(inconsistent_frames(t, x, y, ex, ey, np.ones(t.size, bool))) == [38, 39]


def test_a_kink_between_segments_is_not_a_miss_and_ends_are_not_judged():
    t, x, y, ex, ey = _flight()
    # after frame 35 the tip stops dead (a landing): one flight, then a rest
    x[36:], y[36:] = x[35], y[35]
    use = np.ones(t.size, bool)
    assert inconsistent_frames(t, x, y, ex, ey, use) != {}       # across the kink: misses
    seg = (np.arange(t.size) >= 36).astype(int)
    assert inconsistent_frames(t, x, y, ex, ey, use, segment=seg) == {}
    # a frame with fewer than two usable neighbours on a side is never judged
    x[0] += 5.0
    assert 0 not in inconsistent_frames(t, x, y, ex, ey, use, segment=seg)


def _table(t, x, y, ex, ey, status="ok", search="tracked"):
    n = t.size
    return pd.DataFrame({"frame": np.arange(n), "file": [f"f{i}.png" for i in range(n)],
                         "status": status, "message": "", "t_s": t, "x_px": x, "y_px": y,
                         "x_err_px": ex, "y_err_px": ey, "height_px": 20.0, "search": search})


def test_check_neighbours_marks_the_frame_uncertain_with_an_error_covering_the_miss():
    t, x, y, ex, ey = _flight()
    x[45] += 0.9
    df = check_neighbours(_table(t, x, y, ex, ey))
    assert df.status[45] == "tip_uncertain" and "tip_uncertain" not in MEASURED
    # the grown error covers the frame's real 0.9 px offset (pull near 1, not 18)
    assert 0.9 / df.x_err_px[45] < 1.2 and df.y_err_px[45] < 0.2      # y was not moved
    assert "off the smooth motion" in df.message[45]
    assert (df.status.drop(index=45) == "ok").all()
    assert df.x_px[45] == x[45]                      # the position is kept


def test_check_neighbours_leaves_a_reacquired_frame_alone():
    # a frame out of order (found again by a full search) is a new start, not a miss
    t, x, y, ex, ey = _flight()
    x[12], y[12] = x[24], y[24]
    df = _table(t, x, y, ex, ey)
    df.loc[12, ["status", "search"]] = ["reacquired", "full"]
    out = check_neighbours(df)
    assert (out.status == df.status).all()
