"""The stress bench's renders: each stress does what it says, and every frame gets a row."""
import numpy as np

from foldvision.bench.stress import (STRESSES, jpeg_round_trip, measure_row, render_stressed,
                                     stressed_imaging)

CASE = {"thickness_px": 4.0, "l_eg_px": 150.0, "gap": 1.8, "polarity": "dark", "tilt_deg": 1.0,
        "noise_pct": 1.0, "psf_px": 1.0, "fibres": 0, "dust": 0, "contrast": 0.4, "seed": 7}


def test_sizes_scale_l_eg_and_keep_the_fold_in_the_frame():
    for stress, shape in (("size_640", (512, 640)), ("size_2048", (1536, 2048)), ("none", (1024, 1280))):
        f, par = render_stressed(CASE, stress, np.random.default_rng(0))
        assert f["gray"].shape == shape
        t = f["truth"]
        assert abs(t.l_eg_mm / f["mpp"] - par["l_eg_px"]) < 1e-9
        assert 0 <= t.tip_x_px < shape[1] and 0 <= t.liftoff_x_px < shape[1]
    # the small frame keeps the l_eg >= 80 px
    assert stressed_imaging({**CASE, "l_eg_px": 80.0}, "size_640", None)[1]["l_eg_px"] >= 80.0


def test_illumination_gradient_points_along_its_drawn_angle():
    rng = np.random.default_rng(3)
    kw, par = stressed_imaging(CASE, "illumination", rng)
    assert kw["gradient"] == 0.3 and kw["vignetting"] == 0.3
    clean = {**CASE, "noise_pct": 0.0}
    f, par = render_stressed(clean, "illumination", np.random.default_rng(3))
    g = f["gray"]
    a = np.radians(par["gradient_angle_deg"])
    # background rows well above the fold: brighter towards the angle's direction in x
    top = g[20:60].mean(axis=0)
    assert np.sign(top[-100:].mean() - top[:100].mean()) == np.sign(np.cos(a))


def test_jpeg_round_trip_is_lossy_but_close():
    img = (np.linspace(0, 255, 64 * 64).reshape(64, 64)).astype(np.uint8)
    out = jpeg_round_trip(img)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert np.abs(out.astype(int) - img).max() < 20


def test_every_frame_gets_a_status():
    assert measure_row(None)["status"] == "not_rendered"
    bad = {"gray": np.full((64, 64), np.nan, np.float32)}
    assert measure_row(bad)["status"] == "exception"
    assert "none" in STRESSES and len(set(STRESSES)) == len(STRESSES)
