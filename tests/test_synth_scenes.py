"""Stack (side and top view) and cantilever scenes: written scenes load, truth follows the
physics, the drawn pixels agree with the truth, seeds fix frames, bad input is named."""
import math

import cv2
import numpy as np
import pandas as pd
import pytest
from scipy.spatial import cKDTree

from foldvision.cli import main
from foldvision.scene import load_scene
from foldvision.synth._sector import sector_coverage
from foldvision.synth.cantilever_scenes import (cantilever_layout, cantilever_scene,
                                                render_cantilever_frame, solve_overhang)
from foldvision.synth.imaging import Imaging
from foldvision.synth.stack_scenes import (Sector, render_sector, render_stack_side,
                                           stack_geometry, stack_side_scene, stack_top_scene)
from foldvision.theory import (flat_end, flip, fold_length_range, peirce_rigidity,
                               solve_cantilever)

L_EG = 8.0            # mm
SIDE = Imaging(size=(240, 720), mm_per_px=0.3, thickness_px=2.5, tilt_deg=1.5)
QUIET = dict(noise_pct=0.0, full_well=None, gradient=0.0, vignetting=0.0, table_texture=0.0)


def read(path):
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED)


# ---------------------------------------------------------------- stack, side view

@pytest.fixture(scope="module")
def side_scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("stack") / "side"
    return stack_side_scene(out, folds=3, length_mm=280.0, l_eg_mm=L_EG,
                            gaps_over_l=[1.5, 2.0, 2.4], imaging=SIDE, seed=3)


def test_side_scene_loads_with_its_truth(side_scene):
    s = load_scene(side_scene)
    assert s.kind == "stack" and s.stack_view == "side"
    assert s.sheet.length_m == pytest.approx(0.28) and s.sheet.l_eg_mm == L_EG
    assert s.meta["fold_count"] == 3
    truth = pd.read_csv(side_scene / "truth.csv")
    folds = pd.read_csv(side_scene / "truth_folds.csv")
    cl = pd.read_csv(side_scene / "truth_centerlines.csv")
    assert truth.loc[0, "fold_count"] == 3 and len(folds) == 3
    assert list(folds["end"]) == ["right", "left", "right"]
    assert np.allclose(folds["fold_length_mm"], folds["gap_mm"] + folds["b_mm"])
    assert np.allclose(folds["fold_length_mm"], s.meta["fold_lengths_mm"])
    assert cl["s_mm"].iloc[-1] == pytest.approx(280.0, abs=1e-6)   # the whole strip drawn
    assert read(side_scene / truth.loc[0, "file"]).shape == SIDE.size


def test_side_truth_follows_the_theory():
    geo = stack_geometry(3, 280.0, L_EG, 0.75, gaps_over_l=[1.5, 2.0, 2.4])
    lo, hi = fold_length_range()
    lengths = [f.length_mm / L_EG for f in geo.folds]
    assert all(lo < v < hi for v in lengths) and lengths == sorted(lengths)
    for f in geo.folds:      # each U-turn is the theory's fold at its gap, one layer up
        assert f.gap_mm / L_EG == pytest.approx(f.solution.delta, abs=1e-9)
        assert f.base_y_mm == pytest.approx((f.index - 1) * 0.75)
    # the default gap is delta_+: every loop lands flat and uses the longest fold
    flat = stack_geometry(2, 200.0, L_EG, 0.5)
    assert all(f.solution.regime == "flat_end" for f in flat.folds)
    assert all(abs(math.degrees(f.solution.end_angle) - 180) < 1e-6 for f in flat.folds)
    assert flip().delta < min(f.gap_mm / L_EG for f in flat.folds) <= flat_end().delta


def test_side_layers_touch_and_loops_never_cross():
    t = 0.75
    geo = stack_geometry(4, 420.0, L_EG, t, gaps_over_l=[1.5, 2.4, 2.0, 2.4])
    cl, _ = geo.centreline(0.05)
    assert cl["s"][-1] == pytest.approx(420.0, abs=1e-9)
    # U-turns: where the heading reverses (cos theta changes sign between flat layers)
    heading = np.sign(np.cos(cl["theta"]))
    heading = heading[heading != 0]
    assert np.count_nonzero(np.diff(heading)) == 4
    # flat parts lie exactly at k t: layer k on layer k - 1
    flat = cl["kappa"] == 0
    levels = np.unique(np.round(cl["y"][flat] / t, 9))
    assert set(levels) <= set(np.arange(5.0))
    # no two points of the strip closer than a thickness unless neighbours along it
    # (layers lying on each other are exactly t apart; across a kinked landing, below
    # delta_+, the chord is shorter than the arc by cos(kink / 2))
    xy = np.c_[cl["x"], cl["y"]]
    pairs = np.array(sorted(cKDTree(xy).query_pairs(t * (1 - 1e-6))))
    assert np.all(np.abs(cl["s"][pairs[:, 0]] - cl["s"][pairs[:, 1]]) < 1.2 * t)


def test_side_apex_truth_is_on_the_drawn_sheet(side_scene):
    folds = pd.read_csv(side_scene / "truth_folds.csv")
    cl = pd.read_csv(side_scene / "truth_centerlines.csv")
    img = read(side_scene / "frame_0000.png").astype(float)
    bg = np.median(img[:20])
    for _, f in folds.iterrows():
        # the nose is the loop's outermost point: no centreline point near it lies further out
        # (to the 1.5 degree tilt, which moves the image's outermost point by ~0.002 px)
        near = np.hypot(cl.x_px - f.apex_x_px, cl.y_px - f.apex_y_px) < 5
        out = cl.x_px[near].max() if f.end == "right" else -cl.x_px[near].min()
        assert out == pytest.approx(f.apex_x_px if f.end == "right" else -f.apex_x_px, abs=0.01)
        r, c = int(round(f.apex_y_px)), int(round(f.apex_x_px))
        assert img[r, c] < bg - 0.3 * 255 * SIDE.contrast        # dark sheet drawn there


def test_side_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="folds"):
        stack_geometry(0, 200.0, L_EG, 0.5)
    with pytest.raises(ValueError, match=r"length_mm.*at least"):
        stack_geometry(5, 80.0, L_EG, 0.5)
    with pytest.raises(ValueError, match="gaps_over_l"):
        stack_geometry(2, 200.0, L_EG, 0.5, gaps_over_l=[2.0, 2.0, 2.0])
    with pytest.raises(ValueError, match="gaps_over_l"):
        stack_geometry(1, 200.0, L_EG, 0.5, gaps_over_l=0.8)       # below the flip
    with pytest.raises(ValueError, match="l_eg_mm"):
        stack_geometry(1, 200.0, -1.0, 0.5)
    with pytest.raises(ValueError, match="does not fit"):
        render_stack_side(stack_geometry(2, 600.0, L_EG, 0.75), SIDE)


# ---------------------------------------------------------------- stack, top view

def supersampled(size, apex, R, start, alpha, k=64):
    off = (np.arange(k) + 0.5) / k - 0.5
    rows, cols = np.mgrid[0:size[0], 0:size[1]]
    X = cols[..., None, None] + off[None, None, None, :] - apex[0]
    Y = rows[..., None, None] + off[None, None, :, None] - apex[1]
    ang = np.mod(np.arctan2(Y, X) - start, 2 * np.pi)
    return ((np.hypot(X, Y) <= R) & (ang <= alpha)).mean(axis=(2, 3))


@pytest.mark.parametrize("folds, apex, R, start", [
    (1, (20.3, 17.8), 11.7, 0.4), (3, (21.5, 16.5), 12.3, 5.4528),   # apex on a corner
    (5, (20.0, 15.0), 14.0, -np.pi / 4), (0, (22.2, 18.9), 9.6, 1.0)])
def test_sector_coverage_is_exact(folds, apex, R, start):
    alpha = np.pi / 2.0 ** (folds - 1)
    cov = sector_coverage((36, 44), apex, R, start, alpha)
    assert cov.sum() == pytest.approx(0.5 * alpha * R * R, rel=1e-12)
    assert 0 <= cov.min() and cov.max() <= 1
    # against 64 x 64 samples a pixel: the sampling's own error is below ~1/64 at an edge
    assert np.abs(cov - supersampled((36, 44), apex, R, start, alpha)).max() < 0.02


@pytest.mark.parametrize("folds", [1, 2, 4])
def test_top_scene_truth_and_measured_area(tmp_path, folds):
    imaging = Imaging(size=(300, 420), mm_per_px=0.25, gradient=0.0, vignetting=0.0,
                      table_texture=0.0, tilt_deg=2.0)
    path = stack_top_scene(tmp_path / "top", folds=folds, radius_mm=30.0, rotation_deg=33.0,
                           l_eg_mm=L_EG, imaging=imaging, seed=folds)
    s = load_scene(path)
    assert s.kind == "stack" and s.stack_view == "top" and s.sheet.radius_m == 0.03
    row = pd.read_csv(path / "truth.csv").iloc[0]
    assert row.fold_count == folds == s.meta["fold_count"]
    assert row.sector_angle_rad == pytest.approx(np.pi / 2 ** (folds - 1))
    assert row.radius_px == pytest.approx(120.0)
    assert row.bisector_deg == pytest.approx(35.0)              # rotation plus the tilt
    img = read(path / row.file).astype(float) / 255.0
    norm = (imaging.background - img) / (imaging.background - imaging.sheet_intensity)
    assert norm.sum() == pytest.approx(0.5 * row.sector_angle_rad * row.radius_px ** 2, rel=0.01)
    # the apex and the axis are where the truth says: inside along the bisector, plate beyond
    b = np.radians(row.bisector_deg)
    for frac, dark in ((0.5, True), (1.15, False)):
        x = row.apex_x_px + frac * row.radius_px * np.cos(b)
        y = row.apex_y_px + frac * row.radius_px * np.sin(b)
        assert (norm[int(round(y)), int(round(x))] > 0.8) == dark


def test_top_render_without_noise_is_exact_in_area():
    imaging = Imaging(size=(200, 260), mm_per_px=0.5, psf_sigma_px=0.9, dtype="uint16", **QUIET)
    sec = Sector(2, (131.3, 97.7), 70.0, 1.1)
    img = render_sector(sec, imaging, rng=0).astype(float) / 65535
    # the levels as quantised (the plate's rounding, summed over the frame, would show)
    plate = np.median(img[:10])
    sheet = img[int(97.7 + 35 * np.sin(1.1)), int(131.3 + 35 * np.cos(1.1))]
    norm = (plate - img) / (plate - sheet)
    assert norm.sum() == pytest.approx(0.5 * sec.alpha * 70.0 ** 2, rel=1e-4)


def test_top_bad_input_names_the_argument(tmp_path):
    im = Imaging(size=(200, 300), mm_per_px=0.5)
    with pytest.raises(ValueError, match="folds"):
        stack_top_scene(tmp_path / "a", folds=-1, radius_mm=20.0, imaging=im)
    with pytest.raises(ValueError, match="radius_mm"):
        stack_top_scene(tmp_path / "a", folds=2, radius_mm=0.0, imaging=im)
    with pytest.raises(ValueError, match="radius_mm.*does not fit"):
        stack_top_scene(tmp_path / "a", folds=2, radius_mm=150.0, imaging=im)
    with pytest.raises(ValueError, match="apex_px"):
        stack_top_scene(tmp_path / "a", folds=2, radius_mm=20.0, apex_px=(1, 2, 3), imaging=im)
    assert not (tmp_path / "a").exists()


# ---------------------------------------------------------------- cantilever

CANT = Imaging(size=(400, 640), mm_per_px=0.15, thickness_px=3.0)


@pytest.fixture(scope="module")
def cant_scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("cant") / "c"
    return cantilever_scene(out, overhangs_mm=[40.0, 60.0], l_eg_mm=25.0, areal_weight_N_m2=1.3,
                            width_m=0.025, clamp_angle_deg=4.0, imaging=CANT, seed=5)


def test_cantilever_scene_loads_without_leaking_l_eg(cant_scene):
    s = load_scene(cant_scene)
    assert s.kind == "cantilever" and s.clamp.side == "left" and s.clamp.angle_deg == 4.0
    assert s.clamp.x_px is None                      # clamp at the image's edge
    assert s.sheet.areal_weight_N_m2 == 1.3 and s.sheet.width_m == 0.025
    assert s.sheet.l_eg_mm is None and s.meta["l_eg_mm"] == 25.0   # measured, not given
    truth = pd.read_csv(cant_scene / "truth.csv")
    assert list(truth.overhang_mm) == [40.0, 60.0]
    assert np.allclose(truth.clamp_x_px, -0.5)


def test_cantilever_truth_matches_the_theory(cant_scene):
    truth = pd.read_csv(cant_scene / "truth.csv")
    cl = pd.read_csv(cant_scene / "truth_centerlines.csv")
    for _, row in truth.iterrows():
        sol = solve_cantilever(row.overhang_mm / 25.0, clamp_angle=np.radians(4.0))
        assert row.tip_x_mm == pytest.approx(sol.tip_x * 25.0, rel=1e-9)
        assert row.tip_drop_mm == pytest.approx(sol.tip_drop * 25.0, rel=1e-9)
        assert row.chord_angle_deg == pytest.approx(np.degrees(sol.chord_angle), rel=1e-9)
        assert row.peirce_rigidity_N_m == pytest.approx(
            peirce_rigidity(1.3, row.overhang_mm * 1e-3, sol.chord_angle), rel=1e-9)
        assert row.elastica_rigidity_N_m == pytest.approx(1.3 * 0.025 ** 3, rel=1e-12)
        c = cl[cl.frame == row.frame]
        assert c.s_mm.iloc[-1] == pytest.approx(row.overhang_mm, rel=1e-12)
        assert (c.x_px.iloc[-1], c.y_px.iloc[-1]) == pytest.approx((row.tip_x_px, row.tip_y_px))
        assert (c.x_px.iloc[0], c.y_px.iloc[0]) == pytest.approx((row.clamp_x_px, row.clamp_y_px))
        # the centreline in mm and in px is one curve: the scale and the tilt (none) apart
        assert np.allclose(np.diff(c.x_px), np.diff(c.x_mm) / CANT.mm_per_px, atol=1e-4)


@pytest.mark.parametrize("tilt, clamp_px", [(0.0, None), (2.5, (120.0, 90.0))])
def test_cantilever_pixels_follow_the_truth_centreline(tilt, clamp_px):
    imaging = Imaging(size=(400, 640), mm_per_px=0.15, thickness_px=3.0, tilt_deg=tilt,
                      dtype="uint16", **QUIET)
    sol = solve_overhang(55.0, 25.0, 0.0)
    layout = cantilever_layout([sol], 25.0, imaging, clamp_px=clamp_px)
    img, row, cl = render_cantilever_frame(sol, 25.0, imaging, layout, thickness_mm=None,
                                           areal_weight_N_m2=1.0, rng=1)
    dark = imaging.background - img.astype(float) / 65535
    x, y, th = cl["x_px"], cl["y_px"], cl["theta"]
    cols = np.linspace(x[0] + 25, x[np.flatnonzero(np.abs(th) < np.radians(55))[-1]], 6)
    for c in np.round(cols).astype(int):
        y_true = np.interp(c, x, y)
        rows = np.arange(int(y_true) - 12, int(y_true) + 13)
        w = dark[rows, c]
        assert abs((rows * w).sum() / w.sum() - y_true) < 0.2
    if clamp_px is not None:        # the block is drawn behind the clamp, dark
        cx, cy = clamp_px
        assert img[int(cy), int(cx) - 10] < 0.1 * 65535


def test_cantilever_with_a_clamp_point_and_material(tmp_path):
    from foldvision.synth.scenes import Material

    mat = Material(4.76e9, 250e-6, 1390.0, 0.3, 0.03)
    path = cantilever_scene(tmp_path / "m", overhangs_mm=[100.0], material=mat,
                            clamp_px=(150.0, 60.0), imaging=Imaging(size=(300, 800),
                                                                    mm_per_px=0.2))
    s = load_scene(path)
    assert (s.clamp.x_px, s.clamp.y_px) == (150.0, 60.0)
    assert s.sheet.areal_weight_N_m2 == pytest.approx(1390.0 * 9.81 * 250e-6)
    assert s.sheet.l_eg_mm is None and s.meta["l_eg_mm"] == pytest.approx(mat.l_eg_mm)


def test_cantilever_bad_input_names_the_argument(tmp_path):
    kw = dict(l_eg_mm=25.0, areal_weight_N_m2=1.0, imaging=CANT)
    for bad, match in ((dict(overhangs_mm=[-3.0]), "overhangs_mm"),
                       (dict(overhangs_mm=[40.0], clamp_angle_deg=95.0), "clamp_angle_deg"),
                       (dict(overhangs_mm=[40.0], side="up"), "side"),
                       (dict(overhangs_mm=[40.0], clamp_px=(1.0,)), "clamp_px"),
                       (dict(overhangs_mm=[400.0]), "overhangs_mm.*leaves")):
        with pytest.raises(ValueError, match=match):
            cantilever_scene(tmp_path / "x", **{**kw, **bad})
    with pytest.raises(ValueError, match="areal_weight"):
        cantilever_scene(tmp_path / "x", overhangs_mm=[40.0], l_eg_mm=25.0, imaging=CANT)
    with pytest.raises(ValueError, match="l_eg_mm"):
        cantilever_scene(tmp_path / "x", overhangs_mm=[40.0], areal_weight_N_m2=1.0)


# ---------------------------------------------------------------- determinism, CLI

def test_rendering_is_deterministic_per_seed():
    geo = stack_geometry(2, 200.0, L_EG, 0.75)
    a, b, c = (render_stack_side(geo, SIDE, rng=s)[0] for s in (4, 4, 5))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    im = Imaging(size=(120, 160), mm_per_px=0.5, dust=3, shadow_depth=0.2)
    sec = Sector(3, (80.0, 60.0), 40.0, 0.3)
    a, b, c = (render_sector(sec, im, rng=s) for s in (4, 4, 5))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    im = Imaging(size=(200, 320), mm_per_px=0.3, thickness_px=2.0, fibres=3)
    sol = solve_overhang(40.0, 25.0, 0.0)
    lay = cantilever_layout([sol], 25.0, im)
    a, b, c = (render_cantilever_frame(sol, 25.0, im, lay, thickness_mm=None,
                                       areal_weight_N_m2=1.0, rng=s)[0] for s in (4, 4, 5))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_cli_makes_each_kind(tmp_path, capsys):
    small = ["--size", "240x480", "--seed", "2"]
    runs = {
        "side": ["--kind", "stack", "--folds", "2", "--length-m", "0.2", "--l-eg-mm", "8",
                 "--thickness-px", "2.5", "--mm-per-px", "0.3"],
        "top": ["--kind", "stack", "--view", "top", "--radius-mm", "20", "--folds", "3",
                "--mm-per-px", "0.25"],
        "cant": ["--kind", "cantilever", "--overhang-mm", "30,45", "--l-eg-mm", "25",
                 "--areal-weight", "1.1", "--thickness-px", "3", "--mm-per-px", "0.2",
                 "--clamp-angle-deg", "3"],
    }
    for name, args in runs.items():
        assert main(["synth", str(tmp_path / name), *args, *small]) == 0
        s = load_scene(tmp_path / name)
        assert s.meta["command"].startswith("foldvision synth")
    assert load_scene(tmp_path / "top").stack_view == "top"
    assert len(pd.read_csv(tmp_path / "cant" / "truth.csv")) == 2
    assert main(["synth", str(tmp_path / "bad"), "--kind", "stack", "--length-m", "0.2",
                 "--l-eg-mm", "8"]) == 2
    assert "--folds" in capsys.readouterr().err
