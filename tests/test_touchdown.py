"""A resting end's touch-down (past delta_+): the local heavy elastica seen from it
(foldvision.onset.fit_elastica_touchdown), held against the theory's exact shapes and
against rendered frames (foldvision.measure's flat-end block).

Past delta_+ the theory's loop is the delta_+ loop with a dead length; near its touch-down
it must be the family member whose parameters its own forces give: lambda = (B / R)^(1/2)
with R the touch-down's reaction, kappa = lambda^3 / l_eg^3, nu = N_x lambda^2 / B with the
force read in the reversed direction (N_x -> -N_x).
"""
import numpy as np
import pytest

from foldvision import measure, resting_end
from foldvision.contacts import fit_onset
from foldvision.io import to_gray_float
from foldvision.onset import fit_elastica_onset, fit_elastica_touchdown, onset_height
from foldvision.segment import find_table
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

L = 185.0          # l_eg in px


def _descent(sol, frac=0.5, n=20000):
    """The exact shape from the touch-down back up the loop to ``frac`` of its height, in px
    along the table from the touch-down (x towards the loop) and above the resting end."""
    sm = sol.sample(n)
    x, y = sm["x"], sm["y"]
    top = int(np.argmax(y))
    xd, yd = (x[top:] - x[-1])[::-1] * L, (y[top:] - y[-1])[::-1] * L
    keep = yd < frac * yd.max()
    return xd[keep], yd[keep]


def _touchdown_params(sol):
    """(lambda px, kappa, nu) of the family at the touch-down, from the solution's forces:
    the reaction there is the loop's n_y at its end (per B / l_eg^2)."""
    lam = 1.0 / np.sqrt(sol.n_y_end)
    return lam * L, lam**3, -sol.n_x * lam**2


@pytest.mark.parametrize("gap, end_height", [(2.6, 0.0), (2.6, 0.02), (2.75, 0.01)])
def test_resting_ends_are_the_family_seen_from_the_touch_down(gap, end_height):
    sol = fold_for_gap(gap, end_height)
    assert sol.regime == "flat_end" and sol.dead_length > 0.1
    x, y = _descent(sol)
    lam, kappa, nu = _touchdown_params(sol)
    # gravity's share is past the lift-off table's kappa <= 1: the touch-down carries less
    # than one l_eg of weight (R = 0.93-0.94 w g l_eg here)
    assert 1.05 < kappa < 1.2
    model = onset_height(x, lam, kappa, nu, "touchdown")
    # the same curve over ~310 px, to half the loop's height
    assert x.max() > 1.5 * L
    assert np.max(np.abs(model - y)) < 1e-3


def _columns(sol, u0, direction=1, step=1.0):
    x, y = _descent(sol)
    u = np.arange(-25.0, x.max(), step)
    v = np.interp(u, x, y, left=0.0)
    return direction * (u + u0), v


def test_fit_finds_the_touch_down_of_exact_shapes_where_the_lift_off_table_cannot():
    sol = fold_for_gap(2.6, 0.0)
    lam, kappa, _ = _touchdown_params(sol)
    u0_true = 5.3
    u, v = _columns(sol, u0_true)
    w = np.full(u.size, 1e3)
    for l_eg in (L, None):
        r = fit_elastica_touchdown(u, v, 1, u0_guess=u0_true + 10.0, lam_guess=L, l_eg_px=l_eg, weights=w)
        assert r.success and r.kind == "touchdown", r.message
        assert r.u0 == pytest.approx(u0_true, abs=0.01)
        assert r.lam == pytest.approx(lam, rel=1e-3)
        assert r.kappa == pytest.approx(kappa, rel=1e-3)
        # the fitted curve is the one it reports
        assert np.max(np.abs(r.height(u) - v)) < 1e-2
    # mirrored: the loop towards -u from the touch-down
    um, vm = _columns(sol, u0_true, direction=-1)
    r = fit_elastica_touchdown(um, vm, -1, u0_guess=-u0_true - 10.0, lam_guess=L, weights=w)
    assert r.success and r.u0 == pytest.approx(-u0_true, abs=0.01)
    # the lift-off's table ends at kappa = 1: its fit runs there and says so
    lo = fit_elastica_onset(u, v, 1, u0_guess=u0_true + 10.0, lam_guess=L, weights=w)
    assert not lo.success and lo.status == 3
    # and the flat-base quintic is pixels off on the same exact heights
    assert abs(fit_onset(u, v, 1).u0 - u0_true) > 2.0


def test_touch_down_uncertainty_matches_the_scatter_under_noise():
    sol = fold_for_gap(2.6, 0.0)
    u, v = _columns(sol, 0.0)
    rng = np.random.default_rng(4)
    w = np.full(u.size, 1 / 0.15)
    fits = [fit_elastica_touchdown(u, v + 0.15 * rng.standard_normal(v.size), 1, u0_guess=8.0,
                                   lam_guess=L, weights=w, free_offset=True) for _ in range(24)]
    assert all(f.success for f in fits)
    u0 = np.array([f.u0 for f in fits])
    claimed = np.median([f.u0_err for f in fits])
    assert abs(u0.mean()) < 3 * u0.std() / np.sqrt(u0.size) + 0.05     # unbiased
    assert 0.5 < claimed / u0.std() < 2.0                                # honest error bar


def test_too_few_points_is_a_status():
    r = fit_elastica_touchdown(np.arange(5.0), np.zeros(5), 1, u0_guess=0.0, lam_guess=50.0)
    assert not r.success and r.status == 2 and np.isnan(r.u0) and r.kind == "touchdown"
    assert "too few" in r.message


MPP, L_MM = 0.2, 37.1            # l_eg = 185.5 px, as in foldvision.bench.flat_ends


def _frame(t_px, gap, seed=11):
    im = Imaging(size=(640, 1000), mm_per_px=MPP, thickness_px=t_px, polarity="bright", tilt_deg=-2.0,
                 noise_pct=3.0, psf_sigma_px=1.0, background=0.55, contrast=0.4, dust=2)
    img, row, _ = render_fold_frame(fold_for_gap(gap, t_px * MPP / L_MM), L_MM, im,
                                    thickness_mm=t_px * MPP, rng=seed)
    g = to_gray_float(img)
    return g, find_table(g)[0], row


def test_rendered_resting_end_b_and_dead_length_within_the_issues_one_percent():
    g, table, row = _frame(3.0, 2.6)
    true_dead = row["dead_length_mm"] / MPP
    assert true_dead > 20
    r = measure.measure_fold_frame(g, want={"b", "delta"}, table=table)
    assert r.ok, r.message
    assert abs(r.dead_length_px - true_dead) * MPP / L_MM < 0.01
    assert abs(r.b_px * MPP - row["b_mm"]) / L_MM < 0.01
    # its stated error covers the touch-down's (within 3 sigma), and is not inflated to
    # the quintic's half dead length
    assert abs(r.dead_length_px - true_dead) < 3 * np.hypot(r.touchdown_err, measure.TIP_SYSTEMATIC_PX)
    assert r.touchdown_err < 0.1 * true_dead
    # the former method on the same frame: b long by the missed part of the dead length
    resting_end.TOUCHDOWN_FIT = "quintic"
    try:
        q = measure.measure_fold_frame(g, want={"b", "delta"}, table=table)
    finally:
        resting_end.TOUCHDOWN_FIT = "elastica"
    assert abs(q.b_px * MPP - row["b_mm"]) / L_MM > 0.03


def test_an_end_that_meets_the_layer_has_no_dead_length():
    g, table, row = _frame(3.0, 2.0)
    assert row["dead_length_mm"] == 0
    r = measure.measure_fold_frame(g, want={"b", "delta"}, table=table)
    assert r.ok, r.message
    assert r.dead_length_px == 0.0


def test_band_edge_fit_on_the_touch_down_table():
    # a thick band's resting end: its upper edge (the centreline moved h along the normal)
    # near the touch-down of the exact shape; the band fit on the lift-off table runs to
    # kappa = 1, on the touch-down's it finds the contact and the theory's kappa
    from foldvision.band_onset import fit_band_onset
    sol = fold_for_gap(2.6, 0.0)
    x, y = _descent(sol)
    a = np.arctan(np.gradient(y, x))
    h, u0_true = 6.0, 5.3
    ex = np.concatenate([np.arange(-30.0, 0.0), x - h * np.sin(a)])
    ey = np.concatenate([np.full(30, h), y + h * np.cos(a)])
    u = np.arange(-30.0, ex.max(), 1.0)
    v = np.interp(u, ex, ey)
    _, kappa, _ = _touchdown_params(sol)
    r = fit_band_onset(u + u0_true, v, 1, half_thickness=h, u0_guess=12.0, lam_guess=L,
                       edge_sigma=0.01, kind="touchdown")
    assert r.success and r.kind == "touchdown", r.message
    assert r.u0 == pytest.approx(u0_true, abs=0.05)
    assert r.kappa == pytest.approx(kappa, rel=0.01)
    lo = fit_band_onset(u + u0_true, v, 1, half_thickness=h, u0_guess=12.0, lam_guess=L, edge_sigma=0.01)
    assert not lo.success and lo.status == 3


def _resting_arrays(dead=40.0, t=3.0, u_td=100.0):
    """Column heights and a trace (tip towards -u) of the exact delta_+ loop resting on the
    layer over ``dead`` px before its tip: the touch-down at ``u_td``."""
    sol = fold_for_gap(2.6, 0.0)
    sm = sol.sample(20000)
    x, y = sm["x"], sm["y"]
    top = int(np.argmax(y))
    xd, yd = (x[top:] - x[-1]) * L, (y[top:] - y[-1]) * L          # top down to the touch-down
    trace = yd > 6.0
    u, v = u_td + xd[trace], t + yd[trace]
    ut = np.arange(u_td - dead + 0.5, u[-1] + 5.0, 1.0)
    vt = t + np.interp(ut - u_td, xd[::-1], yd[::-1], left=0.0)
    return ut, vt, u, v, u_td - dead, float(v.max())


def test_resting_end_on_exact_heights():
    ut, vt, u, v, u_tip, H = _resting_arrays()
    kw = dict(tip_dir=-1, t=3.0, u_tip=u_tip, tip_err=0.5, H_trace=H, blur=1.0)
    r = resting_end.resting_end(ut, vt, u, v, **kw)
    assert r.method == "elastica", r.message
    assert r.touch_u == pytest.approx(100.0, abs=0.1)
    assert r.dead_length == pytest.approx(40.0, abs=0.1)
    assert r.touch_err >= resting_end.TOUCHDOWN_ELASTICA_SYSTEMATIC_PX
    resting_end.TOUCHDOWN_FIT = "quintic"
    try:
        q = resting_end.resting_end(ut, vt, u, v, **kw)
    finally:
        resting_end.TOUCHDOWN_FIT = "elastica"
    # the quintic's half-dead-length systematic rides on its own error
    assert q.method == "quintic" and q.touch_err >= 0.5 * abs(q.touch_u - u_tip) * 0.99


def test_a_short_dead_length_is_measured_not_moved_to_the_tip():
    # a stretch seen resting whose elastica touch-down lies within 3 sigma of the tip: the
    # estimate stands (moving the touch-down to the tip made b a whole dead length long)
    ut, vt, u, v, u_tip, H = _resting_arrays(dead=1.2)
    r = resting_end.resting_end(ut, vt, u, v, tip_dir=-1, t=3.0, u_tip=u_tip, tip_err=0.5, H_trace=H, blur=1.0)
    assert r.method == "elastica", r.message
    assert r.touch_u == pytest.approx(100.0, abs=0.1) and r.dead_length == pytest.approx(1.2, abs=0.1)
    # a touch-down fitted past the tip is the tip (nothing rests), its error no smaller than
    # the fit's
    r = resting_end.resting_end(ut, vt, u, v, tip_dir=-1, t=3.0, u_tip=102.0, tip_err=0.5, H_trace=H, blur=1.0)
    assert r.method == "" and "at the tip" in r.message
    assert r.touch_u == 102.0 and r.dead_length == 0.0 and r.touch_err > 0.5


def test_an_end_descending_to_its_tip_does_not_rest():
    ut, vt, u, v, _, H = _resting_arrays()
    # the tip placed where the sheet still descends: no resting stretch before it
    r = resting_end.resting_end(ut, vt, u, v, tip_dir=-1, t=3.0, u_tip=130.0, tip_err=0.5, H_trace=H, blur=1.0)
    assert r.dead_length == 0.0 and r.touch_u == 130.0 and r.method == ""


def test_flat_ends_bench_summary_keeps_misplaced_tips_apart():
    import pandas as pd
    from foldvision.bench.flat_ends import summary
    rows = [dict(method="elastica", status="ok", delta_err_pct_l=d, b_err_pct_l=b, dead_err_pct_l=b,
                 touchdown_err_px=e, touchdown_sigma_px=0.6, cpu_ms=70.0)
            for d, b, e in ((0.1, 0.2, 0.3), (0.2, -0.4, -1.5), (30.0, -30.0, 50.0))]
    rows.append(dict(method="elastica", status="no_tip"))
    s = summary(pd.DataFrame(rows)).iloc[0]
    assert s.ok == "3/4" and s.tip_found == 2
    assert s.b_max == pytest.approx(0.4) and s.b_max_all == pytest.approx(30.0)
    assert s.b_within_1pct == 2 and s.td_within_2sigma == pytest.approx(0.5)
