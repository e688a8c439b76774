"""The renderer's claims, each against geometry whose truth is exact.

Images are never square, so a row/column swap fails. Tolerances follow the claim: ~1e-4 px
or relative where the rendering is exact (straight bands, edges, moments of a ring); the
brief's 0.05 px is tightened to what the measurement itself can resolve elsewhere.
"""

import numpy as np
import pytest
from scipy.ndimage import map_coordinates
from scipy.special import ndtr

from foldvision.synth import (Camera, Curve, Distractors, Lighting, MovingCurve, Noise, Table,
                              frame_truth, render_frame)
from foldvision.synth import _distance, _profile

BG, DARK = 0.8, 0.2
FLAT = Lighting(background=BG)
SHARP = Camera(psf_sigma_px=0.0)


def render(curves, size, *, sigma=0.0, **kw):
    kw.setdefault("lighting", FLAT)
    return render_frame(curves, size=size, camera=kw.pop("camera", Camera(psf_sigma_px=sigma)),
                        dtype=kw.pop("dtype", np.float32), **kw)


def line(y, x0=-30.0, x1=330.0, step=0.5):
    x = np.arange(x0, x1 + 1e-9, step)
    return np.c_[x, np.full(x.size, y)]


# ---------------------------------------------------------------- kernels, alone

def brute_distance(xy, shape):
    rr, cc = np.mgrid[0:shape[0], 0:shape[1]]
    p = np.c_[cc.ravel(), rr.ravel()].astype(float)
    best = np.full(len(p), np.inf)
    for a, b in zip(xy[:-1], xy[1:]):
        d = b - a
        t = np.clip(((p - a) @ d) / (d @ d), 0, 1)
        best = np.minimum(best, np.hypot(*(p - a - t[:, None] * d).T))
    return best.reshape(shape)


#: lattice polylines (vertices on pixel centres, odd angles) where a centre lies exactly on a
#: bisector two slabs share, and rounding put it outside both until slabs were widened
LATTICE = [([[20, 23], [19, 21], [18, 24], [22, 21], [23, 23], [21, 21], [19, 18], [22, 15],
             [20, 12]], 2.9),
           ([[24, 20], [25, 21], [29, 18], [28, 15], [31, 15], [27, 12], [30, 11]], 0.75),
           ([[24, 20], [28, 28], [28, 32], [20, 40], [16, 38], [10, 46]], 6.1)]


@pytest.mark.parametrize("name", ["spiral", "corner", "selfcross", "on_grid", "random",
                                  "lattice0", "lattice1", "lattice2"])
def test_band_distance_is_exact_and_complete(name):
    rng = np.random.default_rng(7)
    s = np.linspace(0, 1, 300)
    radius = 6.3
    if name.startswith("lattice"):
        xy, radius = LATTICE[int(name[-1])]
        xy = np.array(xy, float)
    else:
        xy = {"spiral": np.c_[60 + 50 * np.cos(12 * s) * s, 45 + 38 * np.sin(12 * s) * s],
              "corner": np.array([[5, 5], [60, 5], [60, 70], [10, 20.5]], float),
              "selfcross": np.c_[60 + 40 * np.sin(2 * np.pi * s), 45 + 30 * np.sin(4 * np.pi * s)],
              "on_grid": np.c_[np.arange(-5, 120, 0.25), np.full(500, 40.0)],
              "random": np.cumsum(rng.normal(0, 4, (150, 2)), 0) + [60, 45]}[name]
    shape = (91, 127)
    near = _distance.band_nearest(xy, radius, shape)
    truth = brute_distance(xy, shape)
    got = np.full(shape, np.inf)
    got[near.rows, near.cols] = near.dist
    assert len(set(zip(near.rows.tolist(), near.cols.tolist()))) == near.rows.size
    assert np.array_equal(np.isfinite(got), truth < radius)      # no pixel missing or extra
    inside = truth < radius
    assert np.abs(got[inside] - truth[inside]).max() < 1e-12


@pytest.mark.parametrize("sigma", [0.0, 0.8])
def test_band_profile_equals_supersampled_pixel_integral(sigma):
    """For a straight band the analytic coverage is the pixel integral, at any angle."""
    rng = np.random.default_rng(3)
    n = 400                                   # sub-samples per pixel side
    g = (np.arange(n) + 0.5) / n - 0.5
    gx, gy = np.meshgrid(g, g)
    for _ in range(12):
        angle, t, d = rng.uniform(0, np.pi), rng.uniform(0.3, 6), rng.uniform(0, 4)
        nx, ny = -np.sin(angle), np.cos(angle)
        u = d + gx * nx + gy * ny                # distance of sub-samples from the centreline
        if sigma == 0:
            exact = np.mean(np.abs(u) < t / 2)
        else:
            exact = np.mean(ndtr((t / 2 - u) / sigma) - ndtr((-t / 2 - u) / sigma))
        a, b = _profile.box_widths(np.cos(angle), np.sin(angle))
        assert _profile.band_coverage(d, t, a, b, sigma) == pytest.approx(exact, abs=3e-5)


# ---------------------------------------------------------------- geometry

@pytest.mark.parametrize("t", [1.0, 3.0, 10.0])
def test_centroid_across_sine_is_on_the_curve(t):
    """Blur-free sine, amplitude 30 px: column-wise centroid on near-horizontal stretches.

    The measurement itself is biased by up to ~0.01 px (a column sums bin-integrated
    coverage, exact only when the band's vertical extent is a whole number of pixels), so
    the bound is 0.025 px on each column and 0.003 px on the mean.
    """
    size, lam, amp, y0 = (200, 560), 420.0, 30.0, 97.3
    x = np.arange(-20, 580, 0.25)
    xy = np.c_[x, y0 + amp * np.sin(2 * np.pi * x / lam + 0.4)]
    dark = BG - render([Curve(xy, thickness_px=t, intensity=DARK)], size).astype(float)
    cols = np.arange(5, size[1] - 5)
    phase = 2 * np.pi * cols / lam + 0.4
    near_flat = np.abs(amp * 2 * np.pi / lam * np.cos(phase)) < 0.25
    errs = []
    for c, yc in zip(cols[near_flat], y0 + amp * np.sin(phase[near_flat])):
        r = np.arange(int(yc - t / 2 - 4), int(yc + t / 2 + 5))
        w = dark[r, c]
        errs.append((r * w).sum() / w.sum() - yc)
    errs = np.array(errs)
    assert len(errs) > 150
    assert np.abs(errs).max() < 0.025
    assert abs(errs.mean()) < 0.003


@pytest.mark.parametrize("t", [1.0, 3.0, 10.0])
def test_centroid_along_normals_of_blurred_sine(t):
    """With optical blur the image is smooth enough to sample along normals (cubic)."""
    size, lam, amp, y0 = (190, 520), 380.0, 30.0, 92.6
    x = np.arange(-20, 540, 0.25)
    xy = np.c_[x, y0 + amp * np.sin(2 * np.pi * x / lam)]
    dark = BG - render([Curve(xy, thickness_px=t, intensity=DARK)], size, sigma=1.0)
    xs = np.linspace(20, size[1] - 20, 300)
    ys = y0 + amp * np.sin(2 * np.pi * xs / lam)
    slope = amp * 2 * np.pi / lam * np.cos(2 * np.pi * xs / lam)
    n = np.c_[-slope, np.ones_like(slope)] / np.hypot(slope, 1)[:, None]
    u = np.arange(-(t / 2 + 5), t / 2 + 5 + 1e-9, 0.05)
    px, py = xs[:, None] + u * n[:, :1], ys[:, None] + u * n[:, 1:]
    v = map_coordinates(dark.astype(float), [py.ravel(), px.ravel()], order=3).reshape(px.shape)
    err = (v * u).sum(axis=1) / v.sum(axis=1)
    assert np.abs(err).max() < 0.005


@pytest.mark.parametrize("t", [1.0, 3.0, 10.0])
def test_ring_moments_give_centre_and_radius(t):
    """A closed ring (round caps: the two ends union exactly): its darkness-weighted centre
    is the circle's centre, its mean radius the annulus's area-weighted radius."""
    size, (cx, cy), radius = (180, 260), (131.37, 88.61), 62.0
    a = np.linspace(0, 2 * np.pi, 2000)
    ring = Curve(np.c_[cx + radius * np.cos(a), cy + radius * np.sin(a)], thickness_px=t,
                 intensity=DARK, cap="round")
    dark = (BG - render([ring], size)).astype(float)
    rr, cc = np.mgrid[0:size[0], 0:size[1]]
    m = dark.sum()
    assert (dark * cc).sum() / m == pytest.approx(cx, abs=2e-3)
    assert (dark * rr).sum() / m == pytest.approx(cy, abs=2e-3)
    r1, r2 = radius - t / 2, radius + t / 2
    mean_r = (2 / 3) * (r2 ** 3 - r1 ** 3) / (r2 ** 2 - r1 ** 2)
    assert (dark * np.hypot(cc - cx, rr - cy)).sum() / m == pytest.approx(mean_r, abs=3e-3)
    # and the integrated darkness is the annulus area (polygon of 2000 sides: 1e-5 short)
    assert m / (BG - DARK) == pytest.approx(2 * np.pi * radius * t, rel=1e-4)


@pytest.mark.parametrize("sigma", [0.0, 1.0])
@pytest.mark.parametrize("t", [0.5, 2.2, 9.0, 40.0])
def test_integrated_darkness_is_thickness_times_contrast(t, sigma):
    size = (140, 300)
    for y in (60.0, 60.37, 60.5, 61.81):
        img = render([Curve(line(y), thickness_px=t, intensity=DARK)], size, sigma=sigma)
        per_col = (BG - img[:, 20:-20].astype(float)).sum(axis=0) / (BG - DARK)
        assert per_col == pytest.approx(np.full(per_col.size, t), rel=1e-5)
        if float(t).is_integer() or y == 60.0:
            continue
        r = np.arange(size[0])[:, None]
        w = BG - img[:, 20:-20].astype(float)
        if sigma:   # smooth: the column centroid is exact too
            assert ((r * w).sum(0) / w.sum(0)) == pytest.approx(np.full(w.shape[1], y), abs=1e-4)


def test_tilted_straight_band_is_exact_per_column():
    """A straight band at 20 degrees: each column holds t / cos(20 deg) of coverage."""
    size, t, ang = (220, 330), 3.3, np.radians(20.0)
    x = np.array([-50.0, 400.0])
    xy = np.c_[x, 40.2 + np.tan(ang) * x]
    img = render([Curve(xy, thickness_px=t, intensity=DARK)], size, sigma=0.7)
    cols = np.arange(10, 300)
    per_col = (BG - img[:, cols].astype(float)).sum(axis=0) / (BG - DARK)
    assert per_col == pytest.approx(np.full(cols.size, t / np.cos(ang)), rel=1e-5)


def test_polarity_follows_intensity():
    size, y = (120, 250), 50.4
    for level, darker in ((0.1, True), (0.95, False)):
        img = render([Curve(line(y), thickness_px=4.0, intensity=level)], size, sigma=0.6)
        on, off = img[50, 20:-20], img[100, 20:-20]
        assert np.all(on < off) if darker else np.all(on > off)
        assert np.allclose(off, BG, atol=1e-6)
        assert on.mean() == pytest.approx(level, abs=0.02)


def test_touching_layers_add_up_to_one_band():
    """An upper layer lying on the lower one (centrelines t apart) renders as a 2t band."""
    size, t, y = (120, 260), 3.0, 60.3
    two = render([Curve(line(y), thickness_px=t, intensity=DARK),
                  Curve(line(y - t), thickness_px=t, intensity=DARK)], size, sigma=0.8)
    one = render([Curve(line(y - t / 2), thickness_px=2 * t, intensity=DARK)], size, sigma=0.8)
    assert np.abs(two - one).max() < 1e-6


def test_square_caps_join_without_a_seam():
    size = (100, 230)
    xy = np.c_[np.linspace(-20, 250, 541), np.full(541, 47.3) + np.linspace(0, 9, 541)]
    whole = render([Curve(xy, thickness_px=5.0, intensity=DARK)], size, sigma=0.7)
    split = render([Curve(xy[:200], thickness_px=5.0, intensity=DARK),
                    Curve(xy[199:], thickness_px=5.0, intensity=DARK)], size, sigma=0.7)
    assert np.abs(whole - split).max() < 1e-6


@pytest.mark.parametrize("cap", ["square", "round"])
def test_caps_area(cap):
    size, t, length = (90, 170), 6.0, 100.0
    xy = np.array([[35.0, 40.3], [35.0 + length * np.cos(0.3), 40.3 + length * np.sin(0.3)]])
    img = render([Curve(xy, thickness_px=t, intensity=DARK, cap=cap)], size, sigma=0.5)
    area = (BG - img.astype(float)).sum() / (BG - DARK)
    expect = t * length + (np.pi * t * t / 4 if cap == "round" else 0.0)
    assert area == pytest.approx(expect, rel=2e-3)


def test_mirrored_scene_renders_mirrored():
    size = (150, 310)
    x = np.arange(-10, 320, 0.3)
    xy = np.c_[x, 75 + 25 * np.sin(x / 37.0) + 0.01 * x]
    mirrored = np.c_[size[1] - 1 - xy[:, 0], xy[:, 1]]
    a = render([Curve(xy, thickness_px=2.7, intensity=DARK)], size, sigma=0.7)
    b = render([Curve(mirrored, thickness_px=2.7, intensity=DARK)], size, sigma=0.7)
    assert np.abs(a[:, ::-1] - b).max() < 1e-6


# ---------------------------------------------------------------- table and tilt

def test_table_tilt_and_truth():
    size, tilt = (240, 400), 2.5
    table = Table(y_px=150.0, intensity=0.3)
    img, truth = render_frame([], size=size, table=table, lighting=FLAT,
                              camera=Camera(tilt_deg=tilt, psf_sigma_px=0.9),
                              dtype=np.float32, return_truth=True)
    # column integral of the table's coverage from row 0 to a row well inside it gives the
    # edge row exactly (a half-plane's pixel coverage is exact, blur or not)
    bottom = 230
    cover = (BG - img[:bottom + 1].astype(float)) / (BG - 0.3)
    edge = bottom + 0.5 - cover.sum(axis=0)
    cols = np.arange(size[1])
    slope, icpt = np.polyfit(cols, edge, 1)
    assert slope == pytest.approx(np.tan(np.radians(tilt)), abs=1e-5)
    assert edge == pytest.approx(truth.table.row_at(cols), abs=1e-3)
    # the pivot is the image centre; the line passes through the rotated (pivot_x, y_px)
    pivot = ((size[1] - 1) / 2, (size[0] - 1) / 2)
    assert truth.transform.pivot_px == pivot
    px, py = truth.transform.apply([[pivot[0], 150.0]])[0]
    assert truth.table.row_at(px) == pytest.approx(py, abs=1e-9)
    assert truth.table.signed_distance([[px, py + 1.0]]) == pytest.approx(np.cos(np.radians(tilt)))


def test_tilt_rotates_curves_with_the_table():
    size, tilt = (200, 360), -3.0
    cam = Camera(tilt_deg=tilt, pivot_px=(100.0, 120.0), psf_sigma_px=0.8)
    curve = Curve(line(90.2, -60, 420), thickness_px=2.0, intensity=DARK)
    img, truth = render_frame([curve], size=size, lighting=FLAT, camera=cam,
                              dtype=np.float32, return_truth=True)
    assert np.allclose(truth.curves[0].xy_px, truth.transform.apply(curve.xy_px))
    assert np.allclose(truth.transform.inverse(truth.curves[0].xy_px), curve.xy_px)
    xs = truth.curves[0].xy_px
    cols = np.arange(20, 340)
    expect = np.interp(cols, xs[:, 0], xs[:, 1])
    w = BG - img.astype(float)
    r = np.arange(size[0])[:, None]
    got = (r * w[:, cols]).sum(0) / w[:, cols].sum(0)
    assert got == pytest.approx(expect, abs=0.003)
    assert np.polyfit(cols, got, 1)[0] == pytest.approx(np.tan(np.radians(tilt)), abs=1e-4)
    assert frame_truth([curve], size=size, camera=cam).curves[0].xy_px == pytest.approx(xs)


def test_sheet_on_the_table_stays_on_its_edge_when_tilted():
    """Curves and table turn together: a sheet lying on the table (its centreline t/2 above
    the table line in the scene) keeps its lower face on the tilted table edge."""
    size, t, tilt = (200, 380), 4.0, 3.0
    table = Table(y_px=140.0, intensity=0.45)
    sheet = Curve(line(140.0 - t / 2, -60, 440), thickness_px=t, intensity=DARK)
    img, truth = render_frame([sheet], size=size, table=table, lighting=FLAT,
                              camera=Camera(tilt_deg=tilt, psf_sigma_px=0.0),
                              dtype=np.float32, return_truth=True)
    d = truth.table.signed_distance(truth.curves[0].xy_px)
    assert d == pytest.approx(np.full(d.size, -t / 2), abs=1e-9)
    # in each column: background above, sheet, then table; no background gap in between
    cols = np.arange(20, 360)
    edge = truth.table.row_at(cols)
    for c, e in zip(cols[::17], edge[::17]):
        r_sheet = int(round(e - t / 2 / np.cos(np.radians(tilt))))
        assert img[r_sheet, c] == pytest.approx(DARK, abs=1e-6)
        assert img[int(e) + 3, c] == pytest.approx(0.45, abs=1e-6)
        top = e - t / np.cos(np.radians(tilt))       # the sheet's upper face
        between = img[int(np.ceil(top + 0.75)): int(e) + 3, c]
        assert between.size >= 4 and between.max() < 0.45 + 1e-6   # never the background


# ---------------------------------------------------------------- motion blur

def test_motion_blur_spreads_around_mid_exposure():
    size, t, y0, travel = (160, 240), 2.0, 60.0, 20.0
    moving = MovingCurve(lambda tau: line(y0 + travel * tau), thickness_px=t,
                         intensity=DARK, n_sub=41)
    img, truth = render_frame([moving], size=size, lighting=FLAT, camera=SHARP,
                              dtype=np.float32, return_truth=True)
    w = BG - img[:, 30:-30].astype(float)
    r = np.arange(size[0])[:, None]
    assert (w.sum(0) / (BG - DARK)) == pytest.approx(np.full(w.shape[1], t), rel=1e-5)
    assert ((r * w).sum(0) / w.sum(0)) == pytest.approx(np.full(w.shape[1], y0 + travel / 2),
                                                         abs=1e-3)
    profile = w[:, 50]
    lo, hi = int(y0), int(y0 + travel)
    assert profile[lo + 3: hi - 2].min() > 0.8 * profile.max()   # a plateau
    assert profile.max() < 0.15 * (BG - DARK)                    # spread thin
    assert np.abs(profile[: lo - 2]).max() < 1e-6 and np.abs(profile[hi + 3:]).max() < 1e-6
    assert truth.curves[0].xy_px[:, 1] == pytest.approx(y0 + travel / 2)
    # the same exposure given as a list of sub-exposure polylines
    listed = MovingCurve([line(y0 + travel * tau) for tau in moving.taus()], thickness_px=t,
                         intensity=DARK)
    img2 = render_frame([listed], size=size, lighting=FLAT, camera=SHARP, dtype=np.float32)
    assert np.abs(img2 - img).max() < 1e-6


# ---------------------------------------------------------------- output, noise, seeds

def busy_scene(rng, **kw):
    x = np.arange(-10, 330, 0.5)
    sheet = Curve(np.c_[x, 90 + 20 * np.sin(x / 30)], thickness_px=3.0, intensity=0.15)
    return render_frame([sheet], size=(180, 320), table=Table(y_px=150, texture=0.03),
                        lighting=Lighting(gradient=0.2, vignetting=0.3),
                        noise=Noise(full_well=5000, read_pct=2.0),
                        distractors=Distractors(fibres=4, dust=5, shadow_depth=0.3),
                        camera=Camera(tilt_deg=1.0), rng=rng, **kw)


def test_same_seed_same_frame_different_seed_different_frame():
    a, b = busy_scene(11), busy_scene(np.random.default_rng(11))
    assert np.array_equal(a, b)
    c = busy_scene(12)
    assert (a != c).mean() > 0.3


@pytest.mark.parametrize("dtype,top", [(np.uint8, 255), (np.uint16, 65535), (np.float32, 1.0)])
@pytest.mark.parametrize("channels", [1, 3])
def test_dtype_and_channels(dtype, top, channels):
    img = busy_scene(1, dtype=dtype, channels=channels)
    assert img.dtype == np.dtype(dtype)
    assert img.shape == ((180, 320) if channels == 1 else (180, 320, 3))
    assert 0.5 * top < img.max() <= top


def test_16_bit_uses_the_range():
    img = busy_scene(2, dtype=np.uint16)
    assert img.max() > 40000
    assert np.unique(img).size > 2000
    assert np.any(img % 257 != 0)            # not an 8-bit image scaled up


def test_colour_tint_and_independent_channel_noise():
    x = np.arange(-10, 330, 0.5)
    sheet = Curve(np.c_[x, np.full(x.size, 60.0)], thickness_px=3.0, intensity=0.2)
    kw = dict(size=(120, 320), lighting=FLAT, dtype=np.float32, channels=3, rng=0)
    clean = render_frame([sheet], camera=Camera(tint=(1.0, 0.8, 0.5)), **kw)
    assert clean[100, 100] == pytest.approx([0.8, 0.64, 0.4], abs=1e-6)
    noisy = render_frame([sheet], camera=Camera(tint=(1.0, 0.8, 0.5)),
                         noise=Noise(full_well=None, read_pct=5.0), **kw)
    d = noisy - clean
    assert abs(np.corrcoef(d[..., 0].ravel(), d[..., 1].ravel())[0, 1]) < 0.05


def test_noise_levels():
    size = (200, 300)
    clean = render_frame([], size=size, lighting=FLAT, dtype=np.float32)
    read = render_frame([], size=size, lighting=FLAT, dtype=np.float32, rng=3,
                        noise=Noise(full_well=None, read_pct=4.0, contrast=0.5))
    assert (read - clean).std() == pytest.approx(0.04 * 0.5, rel=0.02)
    assert abs((read - clean).mean()) < 3e-4
    shot = render_frame([], size=size, lighting=FLAT, dtype=np.float32, rng=3,
                        noise=Noise(full_well=2000, read_pct=0.0))
    assert (shot - clean).var() == pytest.approx(BG / 2000, rel=0.03)


def test_lighting_field():
    size = (101, 201)
    img = render_frame([], size=size, dtype=np.float32,
                       lighting=Lighting(background=0.5, gradient=0.2, vignetting=0.1))
    assert img[50, 100] == pytest.approx(0.5, abs=1e-6)
    assert img[50, 200] == pytest.approx(0.5 * (1 + 0.2 * 100 / np.hypot(100, 50))
                                         * (1 - 0.1 * (100 / np.hypot(100, 50)) ** 2), rel=1e-5)
    # a corner is one half-diagonal out (full vignetting), 100 px against the gradient
    assert img[0, 0] == pytest.approx(0.5 * (1 - 0.2 * 100 / np.hypot(100, 50)) * 0.9,
                                      rel=1e-5)


# ---------------------------------------------------------------- distractors

def test_fibres_grow_from_the_sheet_edge_and_are_reported():
    size, t, y = (200, 340), 6.0, 100.0
    sheet = Curve(line(y), thickness_px=t, intensity=DARK)
    img, truth = render_frame([sheet], size=size, lighting=FLAT, camera=SHARP,
                              dtype=np.float32, rng=5, return_truth=True,
                              distractors=Distractors(fibres=8, dust=6))
    assert len(truth.fibres) == 8 and truth.dust.shape == (6, 4)
    plain = render_frame([sheet], size=size, lighting=FLAT, camera=SHARP, dtype=np.float32)
    for f in truth.fibres:
        start, tip = f.xy_px[0], f.xy_px[-1]
        assert abs(start[1] - y) <= t / 2                    # rooted inside the sheet
        assert abs(tip[1] - y) > abs(start[1] - y)           # and growing away from it
        c, r = np.round(f.xy_px[len(f.xy_px) // 2]).astype(int)
        if 0 <= r < size[0] and 0 <= c < size[1] and abs(r - y) > t:
            assert img[r, c] < plain[r, c] - 0.05             # drawn
    for x, yy, rad, depth in truth.dust:
        r, c = int(round(yy)), int(round(x))
        assert img[r, c] < plain[r, c] * (1 - 0.3 * depth)


def test_soft_shadow_darkens_by_its_depth():
    size = (160, 300)
    clean = render_frame([], size=size, lighting=FLAT, dtype=np.float32)
    img, truth = render_frame([], size=size, lighting=FLAT, dtype=np.float32, rng=4,
                              return_truth=True,
                              distractors=Distractors(shadow_depth=0.4, shadow_softness_px=12))
    ratio = img / clean
    (cx, cy), depth = truth.shadow["centre_px"], truth.shadow["depth"]
    assert ratio[int(round(cy)), int(round(cx))] == pytest.approx(1 - depth, abs=0.01)
    assert ratio.max() <= 1 + 1e-6 and ratio.min() >= 1 - depth - 1e-6
    assert 0.05 < (ratio < 1 - depth / 2).mean() < 0.8


def test_image_blur_keeps_the_integrated_darkness():
    size, t, y = (120, 260), 2.0, 60.3
    sheet = Curve(line(y), thickness_px=t, intensity=DARK)
    sharp = render([sheet], size, sigma=0.5)
    soft = render([sheet], size, camera=Camera(psf_sigma_px=0.5, image_blur_sigma_px=2.0))
    w0, w1 = BG - sharp[:, 30:-30].astype(float), BG - soft[:, 30:-30].astype(float)
    assert w1.sum(0) == pytest.approx(w0.sum(0), rel=1e-5)
    r = np.arange(size[0])[:, None]
    spread = lambda w: np.sqrt(((r - y) ** 2 * w).sum(0) / w.sum(0))
    assert spread(w1) == pytest.approx(np.sqrt(spread(w0) ** 2 + 4.0), rel=1e-2)


# ---------------------------------------------------------------- bad input, speed

@pytest.mark.parametrize("make,word", [
    (lambda: Curve(line(5.0), thickness_px=-1.0), "thickness_px"),
    (lambda: Curve(line(5.0), thickness_px=0.0), "thickness_px"),
    (lambda: Curve(np.empty((0, 2))), "xy_px"),
    (lambda: Curve(np.array([[0.0, 1.0], [np.nan, 2.0], [3.0, 4.0]])), "xy_px"),
    (lambda: Curve(np.zeros((5, 3))), "xy_px"),
    (lambda: Curve(np.array([[1.0, 1.0], [1.0, 1.0]])), "xy_px"),
    (lambda: Curve(line(5.0), intensity=1.5), "intensity"),
    (lambda: Curve(line(5.0), cap="butt"), "cap"),
    (lambda: MovingCurve([]), "path"),
    (lambda: render_frame([Curve(line(5.0))], size=(100,)), "size"),
    (lambda: render_frame([Curve(line(5.0))], size=(100, 200, 3)), "size"),
    (lambda: render_frame([Curve(line(5.0))], size=(100.0, 200)), "size"),
    (lambda: render_frame([Curve(line(5.0))], size=(0, 200)), "size"),
    (lambda: render_frame([line(5.0)], size=(100, 200)), "curves"),
    (lambda: render_frame([], size=(100, 200), dtype=np.int32), "dtype"),
    (lambda: render_frame([], size=(100, 200), channels=2), "channels"),
    (lambda: Table(y_px=float("nan")), "y_px"),
    (lambda: Camera(tilt_deg=60), "tilt_deg"),
    (lambda: Noise(read_pct=-1), "read_pct"),
    (lambda: Distractors(fibres=-2), "fibres"),
])
def test_bad_input_names_the_argument(make, word):
    with pytest.raises(ValueError, match=word):
        make()


def test_moving_path_returning_nans_names_the_path():
    bad = MovingCurve(lambda tau: np.full((4, 2), np.nan))
    with pytest.raises(ValueError, match="path"):
        render_frame([bad], size=(50, 80))


def test_megapixel_fold_frame_works_only_in_the_band(monkeypatch):
    """1280 x 1024, a fold-length curve (~1700 px of sheet), everything on: the per-pixel
    work (the nearest-segment search) is confined to the band around the curve, not the
    frame. (This was a wall-clock bound, ~50 ms against 250 ms; a timed test fails on a
    loaded runner and says nothing on a fast one, so the band's pixel count is checked.)"""
    s = np.arange(0, 1700, 0.25)
    loop = s > 800
    theta = np.where(loop, np.minimum((s - 800) / 450 * np.pi, np.pi), 0.0)
    xy = np.c_[-20 + np.cumsum(np.cos(theta)) * 0.25, 850 - np.cumsum(np.sin(theta)) * 0.25]
    sheet = Curve(xy, thickness_px=2.2, intensity=0.15)
    kw = dict(size=(1024, 1280), table=Table(y_px=851.1, texture=0.02),
              lighting=Lighting(gradient=0.1, vignetting=0.2), noise=Noise(),
              camera=Camera(tilt_deg=2.0), rng=0)
    from foldvision.synth import _distance
    seen = []
    real = _distance.band_nearest

    def spy(xy_, radius, shape, **k):
        out = real(xy_, radius, shape, **k)
        length = float(np.sum(np.hypot(*np.diff(xy_, axis=0).T)))
        seen.append((out.rows.size, radius, length))
        return out
    monkeypatch.setattr(_distance, "band_nearest", spy)
    img = render_frame([sheet], **kw)
    assert img.shape == (1024, 1280)
    assert seen, "the renderer did not search the band"
    for n_pixels, radius, length in seen:
        # a band of half-width `radius` about a curve of that length, with its round caps
        # and the pixel grid's rounding (one pixel each side)
        assert n_pixels <= (2 * radius + 2) * (length + 2 * radius + 2)
        assert n_pixels < 0.2 * img.size
