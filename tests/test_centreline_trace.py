"""The loop's centreline against rendered truth: a sub-pixel ridge, a 40 px band, fibres and
dust, a tip nearly touching the lower layer; the region of interest changes nothing; the
smoother is the cubic smoothing spline's discrete twin."""
import dataclasses

import numpy as np
import pytest
from scipy.interpolate import make_smoothing_spline
from scipy.spatial import cKDTree

from foldvision.centerline import smooth_centreline, trace_loop
from foldvision.io import to_gray_float
from foldvision.segment import find_table
from foldvision.smoothing import smooth_curve, whittaker_smooth
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

L_EG, MPP = 37.1, 0.25          # l_eg = 148 px


def _frame(t_px, *, polarity="dark", tilt=1.0, noise=2.0, psf=0.8, fibres=0, dust=2,
           delta=1.7, size=(720, 1100), seed=5):
    im = Imaging(size=size, mm_per_px=MPP, thickness_px=t_px, tilt_deg=tilt, polarity=polarity,
                 noise_pct=noise, psf_sigma_px=psf, fibres=fibres, dust=dust, contrast=0.4,
                 background=0.55 if polarity == "bright" else 0.78)
    sol = fold_for_gap(delta, t_px * MPP / L_EG)
    img, row, cl = render_fold_frame(sol, L_EG, im, thickness_mm=t_px * MPP, rng=seed)
    truth = np.stack([cl["x_px"], cl["y_px"]], 1)
    return to_gray_float(img), row, truth


def _dense(truth):
    seg = np.linspace(0.0, 1.0, 50)[:, None]
    return (truth[:-1, None, :] * (1 - seg) + truth[1:, None, :] * seg).reshape(-1, 2)


def _distances(truth, xy):
    """Distance of each point to the true centreline and the true arc fraction there."""
    dense = _dense(truth)
    d, j = cKDTree(dense).query(xy)
    return d, j / (len(dense) - 1)


def _trace(g, **opts):
    table, msg = find_table(g)
    assert table is not None, msg
    trace, msg = trace_loop(g, table, **opts)
    assert trace is not None, msg
    return table, trace


def test_a_sheet_thinner_than_a_pixel_is_found_as_a_ridge():
    # 0.5 px, blurred to 0.8 px: a ridge in the intensity, no binary mask has its width
    g, row, truth = _frame(0.5, noise=2.0)
    _, trace = _trace(g)
    d, frac = _distances(truth, trace.xy)
    assert np.sqrt(np.mean(d**2)) <= 0.25
    assert frac.max() - frac.min() > 0.6            # most of the sheet between the feet
    # the plain centroid over the whole profile window is what the ridge step replaced
    _, plain = _trace(g, ridge=False)
    d_plain, _ = _distances(truth, plain.xy)
    assert np.sqrt(np.mean(d**2)) < 0.7 * np.sqrt(np.mean(d_plain**2))


def test_a_forty_pixel_band_gives_its_medial_line():
    g, row, truth = _frame(40.0, polarity="bright", tilt=1.0, noise=3.0, delta=1.9, size=(1024, 1280))
    table, trace = _trace(g)
    assert table.thickness_px == pytest.approx(40.0, abs=0.5)
    d, frac = _distances(truth, trace.xy)
    assert np.sqrt(np.mean(d**2)) <= 0.5
    # from foot to foot: both ends within a thickness of the cut above the lower layer,
    # most of the sheet between (kinks of a thin fibre's size only are cut at the ends, not
    # the band's own curvature: chords of 2 t once cut 40% of this loop away)
    assert frac.max() - frac.min() > 0.6
    h = table.height(trace.xy)
    assert max(h[0], h[-1]) < trace.cut_height + 40.0


def test_fibres_and_dust_do_not_become_branches():
    g, row, truth = _frame(2.2, fibres=8, dust=8, noise=3.0, seed=11)
    _, trace = _trace(g)
    d, frac = _distances(truth, trace.xy)
    # a branch would follow a fibre (6 to 30 px long) off the sheet: every point stays
    # within half the shortest fibre; a fibre's root may pull a few points by a pixel
    assert d.max() < 3.0
    assert np.mean(d > 0.5) < 0.03
    assert np.sqrt(np.mean(d**2)) <= 0.25
    # ... and the path runs one way along the sheet, never out along a fibre and back
    assert np.all(np.diff(frac) * np.sign(frac[-1] - frac[0]) > -2e-3)


def test_a_tip_nearly_touching_the_lower_layer_does_not_close_the_loop():
    # just above delta_- (1.21 l_eg) the end comes down steeply a thickness above the layer:
    # the masks of tip and layer touch, and a closed loop would have no two feet
    g, row, truth = _frame(4.0, delta=1.23, psf=1.2, noise=2.0)
    table, trace = _trace(g)
    d, frac = _distances(truth, trace.xy)
    assert np.sqrt(np.mean(d**2)) <= 0.5
    ends = sorted([frac[0], frac[-1]])
    assert ends[0] < 0.25 and ends[1] > 0.75          # one foot at each end of the sheet
    assert np.all(np.diff(frac) * np.sign(frac[-1] - frac[0]) > -2e-3)
    # both ends are near the layer, not somewhere up the loop
    h = table.height(trace.xy)
    assert h[0] < 0.3 * h.max() and h[-1] < 0.3 * h.max()


def test_the_region_of_interest_changes_the_time_not_the_result():
    g, row, truth = _frame(1.2, polarity="bright", tilt=-3.0, noise=3.0, size=(1024, 1280))
    table, roi = _trace(g, roi_factor=4)
    whole, msg = trace_loop(g, table, roi_factor=1)
    assert whole is not None, msg
    assert roi.origin != (0, 0) and whole.origin == (0, 0)    # the crop was used
    assert roi.residual.size < 0.5 * whole.residual.size
    d_roi, _ = _distances(truth, roi.xy)
    d_whole, _ = _distances(truth, whole.xy)
    assert abs(len(roi.xy) - len(whole.xy)) <= 0.02 * len(whole.xy)
    assert np.sqrt(np.mean(d_roi**2)) == pytest.approx(np.sqrt(np.mean(d_whole**2)), abs=0.02)


def test_a_crop_cutting_the_loop_is_widened_to_the_frames_edge_not_redone_whole(monkeypatch):
    # the shrunk frame's region made to miss the loop's left half, as it misses a resting
    # end's upper band that reaches along the layer farther than the shrunk frame sees
    import foldvision.centerline as C

    g, row, truth = _frame(1.2, polarity="bright", tilt=-3.0, noise=3.0, size=(1024, 1280))
    table, msg = find_table(g)
    assert table is not None, msg
    real_roi = C.sheet_roi

    def cut_roi(gray, tab, **kw):
        (rows, cols), (crop, small), *rest = real_roi(gray, tab, **kw)
        c0 = (cols.start + cols.stop) // 2
        return ((rows, slice(c0, cols.stop)), (crop[:, c0 - cols.start:], small), *rest)

    crops = []
    real_trace = C._trace

    def spy(gray, tab, roi, *a, **kw):
        crops.append(roi)
        return real_trace(gray, tab, roi, *a, **kw)

    monkeypatch.setattr(C, "sheet_roi", cut_roi)
    monkeypatch.setattr(C, "_trace", spy)
    grown, msg = C.trace_loop(g, table)
    assert grown is not None, msg
    whole, msg = C.trace_loop(g, table, roi_factor=1)
    assert whole is not None, msg
    # the cut crop, grown first by C._first_growth (half the loop is more than that), then
    # the same rows reaching the frame's left edge; never the whole frame
    assert crops[0][1].start > 0 and crops[2][1].start == 0
    assert crops[1][1].start == max(0, crops[0][1].start - C._first_growth(table))
    assert crops[1][0] == crops[2][0] == crops[0][0]
    assert crops[1][1].stop == crops[2][1].stop == crops[0][1].stop
    assert len(crops) == 4                                              # (4: the roi_factor=1 call)
    assert grown.origin == (0, crops[0][0].start)
    d_grown, _ = _distances(truth, grown.xy)
    d_whole, _ = _distances(truth, whole.xy)
    assert abs(len(grown.xy) - len(whole.xy)) <= 0.02 * len(whole.xy)
    assert np.sqrt(np.mean(d_grown**2)) == pytest.approx(np.sqrt(np.mean(d_whole**2)), abs=0.02)


def test_grown_crop_reaches_the_frames_edge_on_the_named_sides_only():
    from foldvision.centerline import _grown

    roi = (slice(100, 300), slice(200, 700))
    assert _grown(roi, frozenset(), (1024, 1280)) == roi
    assert _grown(roi, frozenset({"left"}), (1024, 1280)) == (slice(100, 300), slice(0, 700))
    assert _grown(roi, frozenset({"top", "right", "bottom"}), (1024, 1280)) == (slice(0, 1024), slice(200, 1280))


def test_a_frame_shifted_by_whole_pixels_gives_the_shifted_trace():
    g, row, truth = _frame(2.2, noise=1.0)
    table, trace = _trace(g)
    # 13 columns right, 7 rows down, edges repeated into the gap; the same table line,
    # moved (the line's own fit samples other columns of a shifted frame)
    from foldvision.centerline import shifted_table

    shifted = np.pad(g, ((7, 0), (13, 0)), mode="edge")[:-7, :-13]
    tr2, msg = trace_loop(shifted, shifted_table(table, -13, -7))
    assert tr2 is not None, msg
    d, _ = cKDTree(tr2.xy - [13, 7]).query(trace.xy[20:-20])
    assert np.median(d) < 0.05


# --- the smoother --------------------------------------------------------------------------

def _noisy_arc(rng, radius=60.0, noise=0.2):
    s = np.arange(0, 1.5 * np.pi * radius, 1.0)
    th = s / radius
    xy = np.stack([radius * np.sin(th), radius * (1 - np.cos(th))], 1)
    return xy + rng.normal(0, noise, xy.shape), s[-1]


def test_whittaker_smoother_matches_the_cubic_smoothing_spline():
    rng = np.random.default_rng(2)
    x = np.arange(300.0)
    y = np.sin(x / 25.0) + rng.normal(0, 0.05, x.size)
    lam = 6.0**4
    z = whittaker_smooth(y, lam=lam)
    spline = make_smoothing_spline(x, y, lam=lam)(x)
    assert np.max(np.abs(z - spline)[10:-10]) < 0.01 * np.ptp(y)
    # and it smooths: far closer to the noiseless curve than the data
    clean = np.sin(x / 25.0)
    assert np.sqrt(np.mean((z - clean) ** 2)) < 0.4 * np.sqrt(np.mean((y - clean) ** 2))


def test_smoothed_arc_has_the_true_length_and_curvature():
    rng = np.random.default_rng(3)
    xy, length = _noisy_arc(rng)
    out, s, theta, kappa = smooth_curve(xy, lam=6.0**4)
    # arc length from the smooth curve, to the curve's end (not the last whole step)
    assert s[-1] == pytest.approx(length, abs=0.6)
    assert np.allclose(np.diff(s)[:-1], 1.0)
    r = np.hypot(out[:, 0], out[:, 1] - 60.0)
    assert np.sqrt(np.mean((r - 60.0) ** 2)) < 0.1
    assert np.median(kappa[20:-20]) * 60.0 == pytest.approx(1.0, abs=0.01)
    # the same curve through the scipy spline, which it replaces
    out2, s2, _, _ = smooth_centreline(xy, lam=6.0**4, smoother="spline")
    assert s2[-1] == pytest.approx(s[-1], abs=0.05)


def test_smoother_rejects_bad_input_by_name():
    with pytest.raises(ValueError, match="smooth_curve"):
        smooth_curve(np.zeros((3, 2)), lam=10.0)
    with pytest.raises(ValueError, match="smoother"):
        smooth_centreline(np.random.default_rng(0).normal(size=(50, 2)).cumsum(0), smoother="loess")


def test_kernel_options_reach_the_stages_and_bad_ones_are_named():
    from foldvision.measure import measure_fold_frame

    g, row, truth = _frame(2.2, noise=1.0)
    table, _ = find_table(g)
    bad = measure_fold_frame(g, want={"H", "b"}, table=table, smoother="loess")
    assert not bad.ok and "smoother" in bad.message
    r = measure_fold_frame(g, want={"H", "b"}, table=table, roi_factor=1, refine_iterations=0)
    assert r.ok, r.message


def test_bench_summary_takes_medians_and_p90_of_absolute_errors():
    import pandas as pd

    from foldvision.bench.vision import summarise

    df = pd.DataFrame({"options": ["a"] * 10, "status": ["ok"] * 9 + ["no_tip"],
                       "thickness_px": [1.0] * 5 + [9.0] * 5,
                       "trace_rms_px": np.linspace(0.1, 1.0, 10),
                       "centreline_rms_px": np.linspace(0.1, 1.0, 10),
                       "H_err_pct_l": [-1.0, 1.0] * 5, "b_err_pct_l": np.arange(-5.0, 5.0),
                       "delta_err_pct_l": np.zeros(10), "area_err_pct": np.zeros(10),
                       "kernel_cpu_ms": np.arange(10.0), "table_cpu_ms": np.full(10, 50.0)})
    s = summarise(df).iloc[0]
    assert s.frames == 10 and s.ok == 9
    assert s.H_med_pct == 1.0                       # |error|, not the signed mean
    assert s.b_med_pct == pytest.approx(np.median(np.abs(np.arange(-5.0, 5.0))))
    assert s.kernel_cpu_ms_p90 == pytest.approx(np.quantile(np.arange(10.0), 0.9))
    assert s.trace_rms_thin_p90_px == pytest.approx(np.quantile(np.linspace(0.1, 1.0, 10)[:5], 0.9))


def test_skeleton_is_one_pixel_wide_inside_the_mask_and_keeps_the_topology():
    import cv2

    from foldvision.skeleton import thin

    mask = np.zeros((200, 300), np.uint8)
    cv2.ellipse(mask, (150, 110), (90, 60), 15.0, 20, 300, 1, 9)    # an open arc, 9 px
    cv2.line(mask, (40, 30), (120, 40), 1, 3)                         # a separate stroke
    mask = mask.astype(bool)
    skel = thin(mask)
    assert skel.any() and not (skel & ~mask).any()
    blocks = skel[:-1, :-1] & skel[1:, :-1] & skel[:-1, 1:] & skel[1:, 1:]
    assert not blocks.any()                                   # never a 2x2 block
    n_mask, _ = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    n_skel, _ = cv2.connectedComponents(skel.astype(np.uint8), connectivity=8)
    assert n_skel == n_mask                                   # no stroke broken or lost
    assert skel.sum() < 0.25 * mask.sum()


def test_a_ring_opens_at_its_lowest_point_instead_of_failing():
    # if the tip's and the layer's masks merge, the thinned loop is a ring with no ends:
    # the path must still run foot to foot, the long way round, from its lowest pixels
    import cv2

    from foldvision.skeleton import skeleton_path, thin

    mask = np.zeros((160, 240), np.uint8)
    cv2.ellipse(mask, (120, 80), (90, 60), 0.0, 0, 360, 1, 5)
    skel = thin(mask.astype(bool))
    height = np.broadcast_to((160.0 - np.arange(160))[:, None], skel.shape)   # up is +
    path = skeleton_path(skel, height)
    assert path is not None
    ends_h = 160.0 - path[[0, -1], 1]
    hs = height[skel]
    assert np.all(ends_h < hs.min() + 0.15 * np.ptp(hs))     # skeleton_path's feet band
    # opened at the bottom, and run the long way round: 90% of Ramanujan's perimeter of
    # the ellipse
    assert np.hypot(*(path[0] - path[-1])) < 5.0
    length = np.sum(np.hypot(*np.diff(path, axis=0).T))
    assert length > 0.9 * np.pi * (3 * (90 + 60) - np.sqrt((3 * 90 + 60) * (90 + 3 * 60)))


def test_the_shrunk_frames_order_gives_the_same_curve():
    # coarse_order takes the points' order from the 4x skeleton; the normal refinement at
    # full resolution must then land on the same curve (away from the trimmed feet)
    g, row, truth = _frame(2.2, noise=1.0)
    table, full = _trace(g)
    co, msg = trace_loop(g, table, coarse_order=True)
    assert co is not None, msg
    seg = np.linspace(0, 1, 20)[:, None]
    dense = (full.xy[:-1, None] * (1 - seg) + full.xy[1:, None] * seg).reshape(-1, 2)
    d, _ = cKDTree(dense).query(co.xy[20:-20])
    assert np.max(d) < 0.05
    assert abs(len(co.xy) - len(full.xy)) <= 0.05 * len(full.xy)


def test_the_shrunk_frames_order_grows_a_thin_sheets_feet_back():
    # a 0.8 px sheet at 5% noise: the 4x skeleton stops short of the feet (the last 4x
    # pixels above the shrunk frame's cut); grown back at full resolution, both ends come
    # down to where the full-resolution skeleton's do (without it: 9 px higher here)
    g, row, truth = _frame(0.8, polarity="bright", tilt=4.0, noise=5.0, psf=1.2, fibres=2,
                           size=(1024, 1280), seed=7)
    # both orders on one table, its thickness the truth's: where the full-resolution
    # skeleton's foot stops hangs on the cut below it, which moves with the thickness
    # (find_table reads 0.86 px here: the full trace's foot then comes down to 5.3 px, the
    # coarse order's stays at 10.0; at 0.80 px both stop at 10.0)
    table = dataclasses.replace(find_table(g)[0], thickness_px=float(row["thickness_px"]))
    full, msg = trace_loop(g, table, coarse_order=False)
    assert full is not None, msg
    co, msg = trace_loop(g, table, coarse_order=True)
    assert co is not None, msg
    h_full = np.sort(table.height(full.xy[[0, -1]]))
    h_co = np.sort(table.height(co.xy[[0, -1]]))
    assert np.all(h_co < h_full + 2.5)
    assert np.all(h_co > co.cut_height)                  # never down into the lower layer
    d, frac = _distances(truth, co.xy)
    _, frac_full = _distances(truth, full.xy)
    assert np.ptp(frac) > np.ptp(frac_full) - 0.01
    assert np.sqrt(np.mean(d**2)) <= 0.4                 # 5% noise on a 0.8 px ridge
    # the path still runs one way along the sheet (the grown ends do not fold back)
    assert np.all(np.diff(frac) * np.sign(frac[-1] - frac[0]) > -2e-3)


def test_points_a_fibre_pulled_off_the_curve_are_dropped_and_bends_kept():
    from foldvision.ridge import drop_strays

    rng = np.random.default_rng(3)
    s = np.arange(0.0, 300.0)
    # a bend of radius 15 px (tighter than any loop of l_eg >= 80 px) and a straight run
    th = np.clip(s - 100, 0, 15 * np.pi) / 15.0
    xy = np.stack([np.cumsum(np.cos(th)), np.cumsum(np.sin(th))], 1) + rng.normal(0, 0.1, (300, 2))
    assert len(drop_strays(xy)) == len(xy)
    off = xy.copy()
    nrm = np.array([0.0, 1.0])
    off[240:247] += 4.0 * nrm                            # 7 points 4 px off, on the straight run
    kept = drop_strays(off)
    assert len(kept) == len(xy) - 7
    assert not np.any(np.all(np.isin(kept, off[240:247]), axis=1))


def test_weighted_whittaker_bridges_zero_weights_and_checks_them():
    from foldvision.smoothing import whittaker_smooth

    x = np.linspace(0.0, 50.0, 101)
    y = np.stack([2.0 * x + 1.0, -0.5 * x], 1)           # straight: no penalty at all
    bad = y.copy()
    w = np.ones(101)
    bad[40:50] += 7.0
    w[40:50] = 0.0
    z = whittaker_smooth(bad, lam=100.0, h=0.5, weights=w)
    assert np.max(np.abs(z - y)) < 1e-9                   # the gap is bridged by the line
    noisy = y + np.random.default_rng(0).normal(0, 0.3, y.shape)
    assert np.allclose(whittaker_smooth(noisy, lam=30.0, weights=np.ones(101)),
                       whittaker_smooth(noisy, lam=30.0))
    with pytest.raises(ValueError, match="weights"):
        whittaker_smooth(noisy, lam=30.0, weights=np.ones(100))
    with pytest.raises(ValueError, match="weights"):
        whittaker_smooth(noisy, lam=30.0, weights=-np.ones(101))


def test_the_feet_path_is_the_farthest_pair_of_low_ends():
    # a comb: a long run along the bottom with teeth of several lengths; the longest
    # geodesic path between the low ends, checked against all pairs
    import cv2
    from scipy.sparse.csgraph import shortest_path

    from foldvision.skeleton import skeleton_path

    img = np.zeros((120, 260), np.uint8)
    cv2.line(img, (10, 100), (250, 100), 1, 1)
    for x, top in ((30, 95), (70, 60), (120, 97), (180, 40), (230, 96)):
        cv2.line(img, (x, 99), (x, top), 1, 1)
    skel = img.astype(bool)
    height = np.broadcast_to((120.0 - np.arange(120))[:, None], skel.shape)
    path = skeleton_path(skel, height)
    length = np.sum(np.hypot(*np.diff(path, axis=0).T))
    # brute force: all-pairs geodesics between the skeleton's end points in the feet band
    ys, xs = np.nonzero(skel)
    idx = -np.ones(skel.shape, int)
    idx[ys, xs] = np.arange(ys.size)
    W = np.zeros((ys.size, ys.size))
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        for i, (y, x) in enumerate(zip(ys, xs)):
            if 0 <= y + dy < 120 and 0 <= x + dx < 260 and idx[y + dy, x + dx] >= 0:
                W[i, idx[y + dy, x + dx]] = W[idx[y + dy, x + dx], i] = np.hypot(dy, dx)
    D = shortest_path(W, directed=False)
    deg = (W > 0).sum(1)
    ends = np.flatnonzero(deg == 1)
    h = height[ys[ends], xs[ends]]
    low = ends[h <= h.min() + max(3.0, 0.15 * np.ptp(h))]
    assert length == pytest.approx(D[np.ix_(low, low)].max())
    assert {tuple(path[0]), tuple(path[-1])} == {(10.0, 100.0), (250.0, 100.0)}


def test_helpers_give_numpys_numbers():
    from foldvision.centerline import _quantile
    from foldvision.ridge import profile_normals
    from foldvision.skeleton import _WEIGHTS, _codes

    rng = np.random.default_rng(4)
    for n in (1, 2, 7, 1000):
        x = rng.normal(size=n)
        for q in (0.5, 0.9):
            assert _quantile(x, q) == pytest.approx(np.quantile(x, q), abs=1e-12)
    nb = (rng.random((500, 8)) < 0.5).astype(np.uint8)
    assert np.array_equal(_codes(nb), nb.astype(np.int32) @ _WEIGHTS)
    # normals of points on a circle are radial (a symmetric moving average stays on the radius)
    phi = np.linspace(0.0, 2.0, 200)
    xy = np.stack([50 * np.cos(phi), 50 * np.sin(phi)], 1)
    nrm = profile_normals(xy, 9)
    radial = xy / 50.0
    assert np.allclose(np.abs(np.einsum("ij,ij->i", nrm, radial))[5:-5], 1.0, atol=1e-9)
    assert np.allclose(np.hypot(*nrm.T), 1.0)


def test_a_faint_sheets_noise_floor_does_not_join_the_bare_frame_to_the_loop(monkeypatch):
    # a wide closing runs along the noise's maxima: the bare background's signal sits
    # ~2.7 sigmas up, and a 3-sigma floor keeps ~40% of it, which percolates through the
    # frame (study case 108: one 270k-pixel component, a 300 ms skeleton)
    import foldvision.centerline as C
    import foldvision.loop_component as LC
    from foldvision.kernels import Table

    rng = np.random.default_rng(3)
    h, w, cx, r = 300, 400, 200.0, 110.0
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    arch = 0.03 * np.exp(-0.5 * ((np.hypot(xx - cx, yy - 280.0) - r) / 1.4) ** 2) * (yy < 280)
    gray = (0.7 - arch + rng.normal(0, 0.01, (h, w))).astype(np.float32)
    tab = Table(row0=280.0, slope=0.0, thickness_px=0.8, blur_px=4.0, polarity=-1, rms_px=0.0,
                levels=(0.7, 0.4, 0.4), layer_columns=(0.0, 400.0))
    sig, noise = C.sheet_signal(gray, tab)
    height = C._height_grid(tab, sig.shape)
    assert np.median(sig) > 2 * noise                       # the floor's offset, as stated
    lab, k, (bx, by, bw, bh) = C._loop_component(sig, noise, height, tab)
    # the arch (columns 90-310, rows from 170) and some fuzz, clear of the frame's edges
    assert 40 < bx < cx - r and cx + r < bx + bw < w - 40 and 100 < by < 280 - r
    assert np.count_nonzero(lab > 0) <= C.WEAK_DENSITY_MAX * np.count_nonzero(height > 0) + 1
    monkeypatch.setattr(LC, "WEAK_DENSITY_MAX", 1.0)        # the floor as it was
    lab, k, (bx, by, bw, bh) = C._loop_component(sig, noise, height, tab)
    assert bx == 0 or bx + bw == w or by == 0                 # the bare frame joined it
