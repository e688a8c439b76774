"""io: frames in natural order, bad files as statuses, lazy sequences, video, timing, atomic writes.

Every test image is non-square (H != W), so a row/column swap anywhere fails a shape check.
"""
import gc
import json
import os
import struct
import weakref
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from foldvision.io import (LUMA_WEIGHTS, FrameSourceError, TimingReport, atomic_write_bytes,
                           atomic_write_text, natural_key, open_frames, timing_report,
                           to_gray_float, write_csv_atomic, write_image_atomic, write_json_atomic)

H, W = 24, 40


def image(h=H, w=W, channels=0, dtype=np.uint8, seed=0):
    """Random pixels over the dtype's full range: any lossy step or swap shows."""
    shape = (h, w, channels) if channels else (h, w)
    return np.random.default_rng(seed).integers(0, np.iinfo(dtype).max, shape, endpoint=True,
                                                dtype=dtype)


def encoded(rgb_or_grey, ext=".png"):
    """Bytes of a file written by OpenCV itself (BGR), independent of foldvision's writer."""
    arr = cv2.cvtColor(rgb_or_grey, cv2.COLOR_RGB2BGR) if rgb_or_grey.ndim == 3 else rgb_or_grey
    ok, buf = cv2.imencode(ext, arr)
    assert ok
    return buf.tobytes()


# ---------------------------------------------------------------- folders, order, round trips

def test_natural_key_orders_numbers_as_numbers():
    names = ["f10.png", "f9.png", "F1.png", "f01.png", "f2b.png", "f2a.png", "f100.png"]
    assert sorted(names, key=natural_key) == ["F1.png", "f01.png", "f2a.png", "f2b.png",
                                              "f9.png", "f10.png", "f100.png"]


def test_folder_in_natural_order_with_any_case_extension(tmp_path):
    good = image(channels=3)
    files = {"frame_10.png": ".png", "frame_9.png": ".png", "frame_1.PNG": ".png",
             "frame_2.tif": ".tif", "frame_100.JPEG": ".jpg", "frame_0011.bmp": ".bmp",
             "frame_3.TIFF": ".tif", "frame_4.jpg": ".jpg"}
    for name, ext in files.items():
        (tmp_path / name).write_bytes(encoded(good, ext))
    (tmp_path / "notes.txt").write_text("not a frame")
    seq = open_frames(tmp_path)
    assert seq.names == ["frame_1.PNG", "frame_2.tif", "frame_3.TIFF", "frame_4.jpg",
                         "frame_9.png", "frame_10.png", "frame_0011.bmp", "frame_100.JPEG"]
    assert [f.index for f in seq] == list(range(8))
    assert all(f.ok and f.image.shape == (H, W, 3) and f.message == "" for f in seq)


@pytest.mark.parametrize("ext", [".png", ".tif"])
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("channels", [0, 3])
def test_round_trip_is_exact(tmp_path, ext, dtype, channels):
    img = image(channels=channels, dtype=dtype)
    write_image_atomic(tmp_path / f"ours{ext}", img)
    (tmp_path / f"theirs{ext}").write_bytes(encoded(img, ext))   # written by OpenCV directly
    for frame in open_frames(tmp_path):
        assert frame.ok and frame.image.dtype == dtype and frame.image.shape == img.shape
        np.testing.assert_array_equal(frame.image, img)


def test_colour_is_rgb_both_ways_and_alpha_is_dropped(tmp_path):
    bgr_red = np.zeros((H, W, 3), np.uint8)
    bgr_red[..., 2] = 255                                        # red, in OpenCV's order
    cv2.imwrite(str(tmp_path / "red.png"), bgr_red)
    bgra = np.dstack([bgr_red, np.full((H, W), 7, np.uint8)])
    cv2.imwrite(str(tmp_path / "red_alpha.png"), bgra)
    for frame in open_frames(tmp_path):
        assert frame.image.shape == (H, W, 3)
        assert tuple(frame.image[3, 5]) == (255, 0, 0)           # red stays red
    out = tmp_path / "out"
    out.mkdir()
    rgb_red = np.zeros((H, W, 3), np.uint8)
    rgb_red[..., 0] = 255
    write_image_atomic(out / "red.png", rgb_red)
    assert tuple(cv2.imread(str(out / "red.png"))[3, 5]) == (0, 0, 255)


def test_single_image_file_is_a_one_frame_sequence(tmp_path):
    (tmp_path / "photo.jpg").write_bytes(encoded(image(), ".jpg"))
    seq = open_frames(tmp_path / "photo.jpg")
    assert len(seq) == 1 and seq[0].ok and seq[0].image.shape == (H, W)


# ---------------------------------------------------------------- bad files

def test_every_bad_file_is_a_frame_with_its_status(tmp_path):
    good = image(channels=3)
    png, jpg = encoded(good), encoded(good, ".jpg")
    tif, bmp = encoded(good, ".tif"), encoded(good, ".bmp")
    files = {
        "f00.png": png,
        "f01.png": b"",                                           # zero bytes
        "f02.png": png[: len(png) // 2],                          # cut mid-way
        "f03.png": png[:-12],                                     # only IEND missing
        "f04.jpg": jpg[: len(jpg) // 2],
        "f05.jpg": jpg[:-2],                                      # only FF D9 missing
        "f06.png": b"this is a text file, not a picture\n",
        "f07.png": encoded(image(W, H, channels=3)),              # transposed size
        "f08.tif": tif[: len(tif) // 2],
        "f09.bmp": bmp[:-10],
        "f11.png": png,
    }
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    os.symlink(tmp_path / "gone.png", tmp_path / "f10.png")      # a link to nothing
    # never frames: the scene's files, hidden files, sub-folders, other extensions
    (tmp_path / "scene.toml").write_text('kind = "fold"\n')
    (tmp_path / "truth.csv").write_text("frame,H_px\n")
    (tmp_path / ".f00.png.1234abcd.tmp").write_bytes(png)
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "f12.png").write_bytes(png)
    (tmp_path / "notes.txt").write_text("x")

    frames = list(open_frames(tmp_path))
    statuses = {f.name: f.status for f in frames}
    assert statuses == {
        "f00.png": "ok", "f01.png": "empty_file", "f02.png": "truncated", "f03.png": "truncated",
        "f04.jpg": "truncated", "f05.jpg": "truncated", "f06.png": "not_an_image",
        "f07.png": "size_mismatch", "f08.tif": "truncated", "f09.bmp": "truncated",
        "f10.png": "unreadable", "f11.png": "ok"}
    assert [f.name for f in frames] == sorted(statuses)           # in order, none lost
    for f in frames:
        if f.status in ("ok", "size_mismatch"):
            continue
        assert f.image is None
        assert f.message.startswith(f.name) and "expected" in f.message
    np.testing.assert_array_equal(frames[0].image, good)
    np.testing.assert_array_equal(frames[-1].image, good)
    odd = frames[7]
    assert odd.image.shape == (W, H, 3)                          # still attached, for QA
    assert f"{W}x{H}" in odd.message and f"{H}x{W}" in odd.message and "f00.png" in odd.message


def tiny_tiff(grey):
    """An uncompressed one-strip TIFF, directory first and pixels last (OpenCV writes the
    directory last, so cutting its files never reaches the strip check)."""
    h, w = grey.shape
    tags = [(256, 3, w), (257, 3, h), (258, 3, 8), (259, 3, 1), (262, 3, 1), (273, 4, 0),
            (277, 3, 1), (278, 3, h), (279, 4, h * w)]
    start = 8 + 2 + 12 * len(tags) + 4
    entries = b"".join(struct.pack("<HHII", tag, typ, 1, start if tag == 273 else value)
                       for tag, typ, value in tags)
    return (b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", len(tags)) + entries
            + b"\x00" * 4 + grey.tobytes())


def test_truncated_tiff_strip_is_caught(tmp_path):
    grey = image()
    data = tiny_tiff(grey)
    (tmp_path / "a.tif").write_bytes(data)
    (tmp_path / "b.tif").write_bytes(data[:-W])                  # last row missing
    full, cut = open_frames(tmp_path)
    assert full.ok
    np.testing.assert_array_equal(full.image, grey)              # the builder is a real TIFF
    assert cut.status == "truncated" and "pixel data" in cut.message


def test_truncation_is_caught_even_when_opencv_returns_pixels(tmp_path, monkeypatch):
    # OpenCV 4.x hands back a grey-filled array for a cut JPEG; the bytes decide, not it
    good = image(channels=3)
    (tmp_path / "a.png").write_bytes(encoded(good)[:-30])
    (tmp_path / "b.jpg").write_bytes(encoded(good, ".jpg")[:-200])
    monkeypatch.setattr(cv2, "imdecode", lambda buf, flags: np.zeros((H, W, 3), np.uint8))
    assert [f.status for f in open_frames(tmp_path)] == ["truncated", "truncated"]


def test_first_readable_frame_sets_the_size_in_any_read_order(tmp_path):
    (tmp_path / "a0.png").write_bytes(b"")
    (tmp_path / "a1.png").write_bytes(encoded(image()))
    (tmp_path / "a2.png").write_bytes(encoded(image(W, H)))
    (tmp_path / "a3.png").write_bytes(encoded(image()))
    seq = open_frames(tmp_path)
    assert seq[2].status == "size_mismatch"                      # read before a1
    assert [f.status for f in seq] == ["empty_file", "ok", "size_mismatch", "ok"]
    assert [f.status for f in open_frames(tmp_path)] == ["empty_file", "ok", "size_mismatch", "ok"]


def test_no_frames_says_what_was_looked_for_and_where(tmp_path):
    with pytest.raises(FrameSourceError, match="no frames") as err:
        open_frames(tmp_path)
    assert str(tmp_path) in str(err.value) and ".png" in str(err.value)
    (tmp_path / "a.png").write_bytes(encoded(image()))
    (tmp_path / "scene.toml").write_text("")
    with pytest.raises(ValueError) as err:                       # FrameSourceError is one
        open_frames(tmp_path, "*.tif")
    assert "'*.tif'" in str(err.value) and str(tmp_path) in str(err.value)
    assert "a.png" in str(err.value)                              # what is there instead
    with pytest.raises(FrameSourceError, match="no such folder"):
        open_frames(tmp_path / "missing")
    with pytest.raises(FrameSourceError, match="names a path"):
        open_frames(tmp_path, "sub/*.png")
    with pytest.raises(FrameSourceError, match="give its folder"):
        open_frames(tmp_path / "scene.toml")


def test_pattern_is_case_insensitive_and_never_takes_scene_files(tmp_path):
    png = encoded(image())
    for name in ("a.PNG", "b.png", "c.tif", ".hidden.png"):
        (tmp_path / name).write_bytes(png)
    (tmp_path / "scene.toml").write_text("")
    (tmp_path / "truth_fold.csv").write_text("")
    (tmp_path / "README.md").write_text("notes")
    (tmp_path / "x.png").mkdir()                                  # a folder named like a frame
    assert open_frames(tmp_path, "*.png").names == ["a.PNG", "b.png"]
    everything = open_frames(tmp_path, "*")
    assert everything.names == ["a.PNG", "b.png", "c.tif", "README.md"]
    assert everything[-1].status == "not_an_image"               # matched, so it is a frame


# ---------------------------------------------------------------- laziness and indexing

def test_sequence_is_lazy_and_caches_no_pixels(tmp_path, monkeypatch):
    data = encoded(image(4, 6))
    for i in range(500):
        (tmp_path / f"f_{i}.png").write_bytes(data)
    calls = []
    real = cv2.imdecode
    monkeypatch.setattr(cv2, "imdecode", lambda *a: calls.append(1) or real(*a))
    seq = open_frames(tmp_path)
    sub = seq[100:400:3][::-1]
    assert len(seq) == 500 and len(sub) == 100 and calls == []
    assert sub.names[0] == "f_397.png" and calls == []
    frame = sub[0]
    assert frame.index == 397 and frame.ok
    assert len(calls) <= 2                      # that frame, and frame 0 for the expected size
    calls.clear()
    assert [f.index for f in seq[10:15]] == [10, 11, 12, 13, 14]
    assert len(calls) == 5                      # once each, no re-reads
    ref = weakref.ref(frame.image)
    del frame
    gc.collect()
    assert ref() is None                        # nobody kept the pixels


def test_indexing_like_a_sequence(tmp_path):
    for i in range(5):
        (tmp_path / f"f{i}.png").write_bytes(encoded(image(seed=i)))
    seq = open_frames(tmp_path)
    assert isinstance(seq, Sequence)
    assert seq[-1].index == 4 and seq[np.int64(2)].index == 2
    assert seq[1:][1:].indices == (2, 3, 4) and seq[[4, 0, -2]].indices == (4, 0, 3)
    assert [f.index for f in reversed(seq)] == [4, 3, 2, 1, 0]
    for bad in (5, -6):
        with pytest.raises(IndexError, match="out of range"):
            seq[bad]
    for bad in (1.0, "f1.png"):
        with pytest.raises(TypeError):
            seq[bad]
    np.testing.assert_array_equal(seq[3].image, image(seed=3))


# ---------------------------------------------------------------- video

def write_clip(path, n, fps=25.0, h=48, w=80):
    """MJPG clip; frame i has a flat left half at grey level 4 + 8 i and a red right half."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    assert writer.isOpened()
    for i in range(n):
        bgr = np.zeros((h, w, 3), np.uint8)
        bgr[:, : w // 2] = 4 + 8 * i
        bgr[:, w // 2:, 2] = 220
        writer.write(bgr)
    writer.release()


def level(frame):
    return int(round((frame.image[8:-8, 8:30].mean() - 4) / 8))


def test_video_reads_every_frame_sequentially_and_seeks_only_when_needed(tmp_path, monkeypatch):
    path = tmp_path / "clip.avi"
    write_clip(path, 30)
    seeks, releases = [], []
    real = cv2.VideoCapture

    class Capture:
        # a proxy, not a subclass: Python subclasses of cv2 types crash the garbage collector
        def __init__(self, *args):
            self._cap = real(*args)

        def set(self, prop, value):
            if prop == cv2.CAP_PROP_POS_FRAMES:
                seeks.append(int(value))
            return self._cap.set(prop, value)

        def release(self):
            releases.append(1)
            return self._cap.release()

        def __getattr__(self, name):
            return getattr(self._cap, name)

    monkeypatch.setattr(cv2, "VideoCapture", Capture)
    with open_frames(path) as seq:
        assert len(seq) == 30 and seq.is_video
        assert [level(f) for f in seq] == list(range(30)) and seeks == []
        assert level(seq[17]) == 17 and level(seq[3]) == 3 and level(seq[-1]) == 29
        assert seeks == [17, 3, 29]
        assert level(seq[12]) == 12 and level(seq[13]) == 13 and level(seq[20]) == 20
        assert seeks == [17, 3, 29, 12]            # short forward steps read through
        assert [level(f) for f in seq[5:30:6]] == [5, 11, 17, 23, 29]
        frame = seq[5]
        assert frame.image.shape == (48, 80, 3) and frame.image.dtype == np.uint8
        r, g, b = frame.image[24, 70].astype(int)
        assert r > 180 and g < 60 and b < 60       # red stays red (RGB order)
        assert frame.name == "clip.avi#5" and frame.path == path
        assert frame.timestamp_s == pytest.approx(5 / 25)
    assert releases                                 # the context manager let go of the file
    assert level(seq[2]) == 2                       # and a later read reopens it
    seq.close()


def test_folder_holding_one_video_and_its_rate(tmp_path):
    write_clip(tmp_path / "drop.avi", 6, fps=25.0)
    (tmp_path / "scene.toml").write_text('kind = "unfold"\n')
    with open_frames(tmp_path) as seq:
        assert len(seq) == 6 and seq.fps == 25.0
        assert "video file" in seq.timing_report().message
    with open_frames(tmp_path, fps=1069.0) as seq:
        report = seq.timing_report()
        assert seq[3].timestamp_s == pytest.approx(3 / 1069.0)
        assert report.container_fps == 25.0 and "says 25 fps" in report.message


# ---------------------------------------------------------------- timing

def frames_folder(tmp_path, n):
    data = encoded(image(4, 6))
    for i in range(n):
        (tmp_path / f"f_{i}.png").write_bytes(data)
    return tmp_path


def test_timing_report_finds_a_drop_a_duplicate_and_jitter(tmp_path):
    t = np.array([0, .01, .0202, .03, .04, .05, .07, .08, .09, .09, .10, .11])
    #  frame 2 is 0.2 ms late (jitter); a frame is missing between 5 and 6; 9 repeats 8's time
    seq = open_frames(frames_folder(tmp_path, len(t)), timestamps=t, fps=100.0)
    r = seq.timing_report()
    assert isinstance(r, TimingReport) and r.n_timestamps == 12
    assert (r.dropped_frames, r.gaps_after) == (1, (5,))
    assert (r.duplicated_frames, r.duplicates_at) == (1, (9,))
    assert r.max_jitter_s == pytest.approx(2e-4, abs=1e-9)
    assert r.median_fps == pytest.approx(100.0) and r.agree
    assert "dropped" in r.message and "duplicated" in r.message
    assert [f.timestamp_s for f in seq][:3] == [0, .01, .0202]    # times follow the timestamps
    off = open_frames(tmp_path, timestamps=t, fps=90.0).timing_report()
    assert not off.agree and "90 fps" in off.message and "+11.1%" in off.message
    # a strided view is judged per frame step, not per listed frame
    assert open_frames(tmp_path, timestamps=np.arange(12) * .01, fps=100.0)[::3] \
        .timing_report().dropped_frames == 0


def test_timing_report_without_nominal_rate():
    r = timing_report(np.arange(6) * 0.002, range(6), nominal_fps=None)
    assert r.median_fps == pytest.approx(500.0) and r.agree and "no nominal rate" in r.message


def test_timestamps_csv_by_name_or_by_index(tmp_path):
    frames_folder(tmp_path, 4)
    pd.DataFrame({"frame": ["f_0.png", "f_1.png", "f_3"], "t_s": [0.0, 0.001, 0.003]}) \
        .to_csv(tmp_path / "times.csv", index=False)
    seq = open_frames(tmp_path, "*", timestamps="times.csv", fps=1000.0)   # beside the frames
    assert "times.csv" not in seq.names and len(seq) == 4
    assert [f.timestamp_s for f in seq] == [0.0, 0.001, None, 0.003]
    assert seq.timing_report().n_timestamps == 3 and seq.timing_report().agree
    pd.DataFrame({"frame": [3, 0], "t_s": [0.3, 0.0]}).to_csv(tmp_path / "idx.csv", index=False)
    np.testing.assert_array_equal(open_frames(tmp_path, timestamps=tmp_path / "idx.csv")
                                  .timestamps_s, [0.0, np.nan, np.nan, 0.3])


@pytest.mark.parametrize("table, match", [
    ({"frame": [0], "time": [0.0]}, "need columns frame, t_s"),
    ({"frame": [4], "t_s": [0.0]}, "frame 4 is out of range"),
    ({"frame": [1, 1], "t_s": [0.0, 1.0]}, "has 2 rows"),
    ({"frame": ["other.png"], "t_s": [0.0]}, "no row names a frame"),
    ({"frame": [0], "t_s": ["soon"]}, "is not a number"),
])
def test_bad_timestamps_are_named(tmp_path, table, match):
    frames_folder(tmp_path, 4)
    pd.DataFrame(table).to_csv(tmp_path / "t.csv", index=False)
    with pytest.raises(FrameSourceError, match=match) as err:
        open_frames(tmp_path, timestamps=tmp_path / "t.csv")
    assert "t.csv" in str(err.value)
    with pytest.raises(FrameSourceError, match=r"shape \(3,\)"):
        open_frames(tmp_path, timestamps=[0.0, 0.1, 0.2])


def test_times_from_fps_alone_or_unknown(tmp_path):
    seq = open_frames(frames_folder(tmp_path, 3), fps=50.0)
    assert [f.timestamp_s for f in seq] == [0.0, 0.02, 0.04]
    assert "no per-frame timestamps" in seq.timing_report().message
    bare = open_frames(tmp_path)
    assert bare[1].timestamp_s is None and np.isnan(bare.timestamps_s).all()
    assert "no timing" in bare.timing_report().message


# ---------------------------------------------------------------- atomic writes

def test_atomic_writers_write_what_they_say(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "one\ntwo\n")
    assert (tmp_path / "a.txt").read_bytes() == b"one\ntwo\n"
    atomic_write_bytes(tmp_path / "b.bin", b"\x00\xff")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\xff"
    table = pd.DataFrame({"frame": ["f_0.png", "f_1.png"], "H_mm": [1.5, np.nan]})
    write_csv_atomic(tmp_path / "m.csv", table)
    assert (tmp_path / "m.csv").read_text().splitlines()[0] == "frame,H_mm"
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "m.csv"), table)
    report = timing_report([0.0, 0.01], range(2), nominal_fps=100.0)
    write_json_atomic(tmp_path / "s.json", {
        "n": np.int64(3), "x": np.float32(0.5), "gap": float("nan"), "big": np.inf,
        "ok": np.bool_(True), "xs": np.array([[1.0, np.nan], [3.0, 4.0]]), "where": tmp_path,
        np.int64(7): "numpy key", "timing": report})
    text = (tmp_path / "s.json").read_text()
    back = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in strict JSON"))
    assert back["n"] == 3 and back["x"] == 0.5 and back["gap"] is None and back["big"] is None
    assert back["ok"] is True and back["xs"] == [[1.0, None], [3.0, 4.0]]
    assert back["where"] == str(tmp_path) and back["7"] == "numpy key"
    assert back["timing"]["nominal_fps"] == 100.0
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.bin", "m.csv", "s.json"]


def test_failed_rename_keeps_the_old_file_and_leaves_no_temp(tmp_path, monkeypatch):
    target = tmp_path / "summary.json"
    target.write_text("old")
    tried = []

    def broken_replace(src, dst):
        tried.append(Path(src))
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(os, "replace", broken_replace)
    writers = [lambda: atomic_write_text(target, "new"),
               lambda: atomic_write_bytes(target, b"new"),
               lambda: write_json_atomic(target, {"a": 1}),
               lambda: write_csv_atomic(target, pd.DataFrame({"a": [1]}))]
    for write in writers:
        with pytest.raises(OSError, match="simulated"):
            write()
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["summary.json"]
    assert len(tried) == 4
    for tmp in tried:                  # beside the target, hidden, recognisable
        assert tmp.parent == tmp_path and tmp.name.startswith(".summary.json.")
        assert tmp.name.endswith(".tmp")


def test_exception_mid_write_leaves_nothing_behind(tmp_path, monkeypatch):
    target = tmp_path / "measurements.csv"
    target.write_text("old\n")

    def crash_half_way(self, fh, **kwargs):
        fh.write("frame,H_mm\nf_0.png,")
        raise RuntimeError("crash mid-write")

    monkeypatch.setattr(pd.DataFrame, "to_csv", crash_half_way)
    for path in (target, tmp_path / "new.csv"):
        with pytest.raises(RuntimeError, match="mid-write"):
            write_csv_atomic(path, pd.DataFrame({"a": [1]}))
    assert target.read_text() == "old\n" and os.listdir(tmp_path) == ["measurements.csv"]
    with pytest.raises(TypeError, match="cannot write object"):
        write_json_atomic(tmp_path / "s.json", {"x": object()})
    with pytest.raises(ValueError, match="dtype float64"):
        write_image_atomic(tmp_path / "qa.png", np.zeros((H, W)))
    with pytest.raises(ValueError, match="image format"):
        write_image_atomic(tmp_path / "qa.xyz", np.zeros((H, W), np.uint8))
    assert os.listdir(tmp_path) == ["measurements.csv"]


# ---------------------------------------------------------------- to_gray_float

def test_to_gray_float_scales_and_weighs():
    np.testing.assert_array_equal(to_gray_float(np.array([[0, 51, 255]], np.uint8)),
                                  np.float32([[0, .2, 1]]))
    np.testing.assert_array_equal(to_gray_float(np.array([[0, 65535]], np.uint16)), [[0, 1]])
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[:, :10, 0] = rgb[:, 10:20, 1] = rgb[:, 20:30, 2] = 255
    rgb[:, 30:] = 255
    grey = to_gray_float(rgb)
    assert grey.dtype == np.float32 and grey.shape == (H, W)
    np.testing.assert_allclose(grey[0, [0, 10, 20, 30]], [*LUMA_WEIGHTS, 1.0], rtol=1e-6)
    assert grey.min() >= 0 and grey.max() <= 1
    src = np.linspace(0, 1, H * W, dtype=np.float32).reshape(H, W, 1)
    out = to_gray_float(src)
    out[:] = 0                                            # a new array, not a view
    assert src.max() == 1 and to_gray_float(src).shape == (H, W)
    assert to_gray_float(np.eye(3, 4, dtype=bool)).sum() == 3


@pytest.mark.parametrize("bad, match", [
    (np.zeros((2, H, W, 3), np.uint8), "stack of frames"),
    (np.zeros((0, W), np.uint8), "empty"),
    (np.zeros((H, W, 4), np.uint8), "alpha"),
    (np.zeros((3, H, W), np.uint8), "channels come last"),
    (np.zeros(W, np.uint8), r"shape \(40,\)"),
    (np.zeros((H, W), np.int32), "dtype int32"),
    (np.full((H, W), 2.0), r"expected values in \[0, 1\]"),
    (np.full((H, W), np.nan), "NaN"),
])
def test_to_gray_float_refuses_what_it_cannot_read(bad, match):
    with pytest.raises(ValueError, match=match):
        to_gray_float(bad)
