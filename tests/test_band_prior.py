"""The band lift-off's priors against the theory: the axial force the end's height leaves
(foldvision.band_prior), the fit it centres, and the free length band_liftoff reads."""
import numpy as np
import pytest

from foldvision import band_onset, measure
from foldvision.band_onset import fit_band_onset
from foldvision.band_prior import nu_end_height
from foldvision.theory import solve_fold

GAPS, HEIGHTS = (1.3, 1.8, 2.4), (0.2, 0.35)


@pytest.fixture(scope="module")
def folds():
    return {(d, e): solve_fold(delta=d, end_height=e) for d in GAPS for e in (0.0,) + HEIGHTS}


def _lam(sol):
    return (-sol.n_y[0]) ** -0.5          # lambda = (-N_0 / B)^(-1/2), in l_eg


def test_first_integral_holds_on_the_theory(folds):
    # the derivation's identity: N_x (1 - cos theta_1) = R sin theta_1 - w g e (units B / l_eg^2)
    for (d, e), s in folds.items():
        th = s.end_angle
        assert s.n_x * (1 - np.cos(th)) == pytest.approx(s.n_y_end * np.sin(th) - e, abs=1e-6)


def test_end_height_term_matches_the_solved_force(folds):
    # the end-height part of nu = N_x lambda^2 / B (the solved end angle, not pi) against
    # nu_end_height's: they differ by theta_1 != pi (3.14-3.74 rad) and the end's share f
    # of the weight (0.006-0.19 against 0.12): 8% at most over the family
    for d in GAPS:
        for e in HEIGHTS:
            s = folds[(d, e)]
            part = -e / (1 - np.cos(s.end_angle)) * _lam(s) ** 2
            assert nu_end_height(e / 2, s.b) == pytest.approx(part, rel=0.1)
            # and it is most of the solved nu's change with the end's height
            shift = s.n_x * _lam(s) ** 2 - folds[(d, 0.0)].n_x * _lam(folds[(d, 0.0)]) ** 2
            assert shift < 0 and abs(nu_end_height(e / 2, s.b) - shift) < 0.35 * abs(shift)


@pytest.mark.parametrize("h, b", [(np.nan, 100.0), (5.0, 0.0), (5.0, np.inf), (-1.0, 100.0)])
def test_no_end_height_no_shift(h, b):
    assert nu_end_height(h, b) == 0.0


def _theory_edge(sol, l_px, h):
    """The exact upper edge (centreline + h along the normal) of a fold, on integer columns,
    up to the fit window's angle; the flat layer's edge at height h to the left."""
    smp = sol.sample(40000)
    X, Y, th = smp["x"] * l_px, smp["y"] * l_px, smp["theta"]
    ue, ve = X - h * np.sin(th), Y + h * np.cos(th)
    k = int(np.argmax(th > 1.15))
    u = np.arange(-60, ue[k - 1] - 1, 1.0) + 0.37
    return u, np.where(u > 0, np.interp(u, np.maximum.accumulate(ue[:k]), ve[:k]), h)


@pytest.mark.parametrize("l_px", [100.0, 250.0])
def test_centred_prior_removes_the_thick_band_bias(folds, l_px):
    """Exact theory edges of a band 0.35 l_eg thick (gap 1.8): the contact (truth at 0)
    to 0.06 px with the prior centred on the end-height term, and under edge noise of
    0.2 px its mean no longer leans early; centred on 0 it did (-0.14 / -0.02 px exact,
    -0.2 / -0.5 px under noise)."""
    sol = folds[(1.8, 0.35)]
    h, b = 0.35 * l_px / 2, sol.b * l_px
    u, v = _theory_edge(sol, l_px, h)
    kw = dict(half_thickness=h, u0_guess=2.0, lam_guess=l_px / 1.9, free_length=b)
    on = fit_band_onset(u, v, 1, edge_sigma=0.05, nu_mean=nu_end_height(h, b), **kw)
    assert on.success and abs(on.u0) < 0.06
    assert on.nu == pytest.approx(sol.n_x * _lam(sol) ** 2, abs=0.02)
    rng = np.random.default_rng(0)
    noise = 0.2 * rng.standard_normal((40, u.size))
    new = np.array([fit_band_onset(u, v + n, 1, edge_sigma=0.2, nu_mean=nu_end_height(h, b), **kw).u0
                    for n in noise])
    old = np.array([fit_band_onset(u, v + n, 1, edge_sigma=0.2, **kw).u0 for n in noise])
    se = new.std() / np.sqrt(len(new))
    assert abs(new.mean()) < 2.5 * se + 0.05
    assert old.mean() < new.mean() - 0.05          # the same draws: the old prior's pull


def test_free_length_stops_at_the_resting_end(monkeypatch):
    """band_liftoff's free length for the kappa prior against the rendered fold's free arc:
    within 4% on a 20 px band at l_eg = 100 px (it read 7.8% long counting the end's
    resting height as free sheet)."""
    from foldvision.bench import vision_study as vs
    seen = {}
    real = band_onset.fit_band_onset

    def spy(*a, **k):
        seen.update(k)
        return real(*a, **k)

    monkeypatch.setattr(band_onset, "fit_band_onset", spy)
    case = dict(thickness_px=20.0, l_eg_px=100.0, gap=1.8, polarity="dark", tilt_deg=-2.3, noise_pct=0.0,
                psf_px=1.0, fibres=0, dust=0, contrast=0.4, seed=3)
    f = vs.render_case(case)
    r = measure.measure_fold_frame(f["gray"], want=vs.WANT, table=f["true_table"])
    assert r.ok and "free_length" in seen
    arc = float(np.sum(np.hypot(*np.diff(f["centreline"], axis=0).T)))
    assert seen["free_length"] == pytest.approx(arc, rel=0.04)
