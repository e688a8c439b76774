"""Fits against exact synthetic truth: mu through the slip threshold, C and the exponent, l_eg."""
import math

import numpy as np
import pytest

from foldvision.fit import (FitResult, SpeedObservation, SweepEnd, fit_mu, fit_speed_exponent,
                            fit_speed_prefactor, l_eg_from_summary)
from foldvision.fit.mu import mu_at_gap, threshold_gap
from foldvision.fit.speed import G
from foldvision.theory import flip, slip

MU_FLIP = flip().friction_ratio


# --- mu ---------------------------------------------------------------------------------

@pytest.mark.parametrize("end_height", [0.0, 0.0012])
def test_mu_recovered_from_exact_slip_gaps(end_height):
    gaps = [slip(0.28, end_height=end_height).delta] * 3
    r = fit_mu([SweepEnd(g, 0.005, end_height) for g in gaps])
    assert r.success and r.status == "ok" and r.ci_method == "profile likelihood"
    assert r.estimate == pytest.approx(0.28, abs=2e-4)   # interpolated T(mu): PCHIP error
    assert r.ci[0] < 0.28 < r.ci[1]
    # three sweeps at sigma = 0.005 l: the interval is about 1.96 sigma / sqrt(3) / |dT/dmu|
    slope = (slip(0.27).delta - slip(0.29).delta) / 0.02
    assert r.err == pytest.approx(1.96 * 0.005 / math.sqrt(3) / slope, rel=0.1)


def test_end_height_matters_and_is_used():
    """Reading a raised end's gap with the thin theory gives a different mu."""
    g = slip(0.28, end_height=0.002).delta
    thick = fit_mu([SweepEnd(g, 0.002, 0.002)])
    thin = fit_mu([SweepEnd(g, 0.002, 0.0)])
    assert thick.estimate == pytest.approx(0.28, abs=3e-4)
    # the raised end slips at a larger gap; read as thin, that gap means a smaller mu
    assert thin.estimate == pytest.approx(mu_at_gap(g, 0.0), abs=3e-4)
    assert thin.estimate < 0.28 - 1.5e-3


def test_gap_at_or_below_flip_is_censored_not_a_number():
    r = fit_mu([SweepEnd(flip().delta - 0.05, 0.01)])
    assert r.status == "lower_bound" and not r.success and r.estimate is None
    assert math.isinf(r.ci[1]) and r.ci[0] < MU_FLIP
    assert r.ci[0] > 0.3                  # 5 sigma below the flip: the bound is near mu_flip
    assert r.details["kinds"] == ["lower"]


def test_sweep_stopped_early_does_not_pull_but_a_flip_does():
    g = slip(0.25).delta
    alone = fit_mu([SweepEnd(g, 0.01)])
    # stopped at 1.9 l, still stable: T(0.25) = 1.71 <= 1.9, consistent, no pull
    early = fit_mu([SweepEnd(g, 0.01), SweepEnd(1.9, 0.01, ended="not_slipped")])
    assert early.estimate == pytest.approx(alone.estimate, abs=1e-5)
    # a sheet that survived below delta_- needs mu >= mu_flip: it pulls the estimate up
    flipped = fit_mu([SweepEnd(g, 0.01), SweepEnd(flip().delta - 0.1, 0.01)])
    assert flipped.estimate > alone.estimate + 0.02


def test_sweep_that_never_slipped_gives_a_lower_bound_at_its_gap():
    x = 1.7
    r = fit_mu([SweepEnd(x, 0.002, ended="not_slipped")])
    assert r.status == "lower_bound" and r.estimate is None
    assert r.ci[0] == pytest.approx(mu_at_gap(x), abs=0.01)
    assert r.ci[0] < mu_at_gap(x)         # the bound sits a little below the gap's own mu


def test_interval_censored_sweep_brackets_the_threshold():
    lo_gap, hi_gap = slip(0.30).delta, slip(0.26).delta
    r = fit_mu([SweepEnd(hi_gap, 0.001, next_delta_over_l=lo_gap)])
    assert r.status == "ok" and r.details["kinds"] == ["interval"]
    assert 0.255 < r.ci[0] < 0.265 and 0.295 < r.ci[1] < 0.305


def test_scatter_beyond_the_errors_widens_the_interval():
    tight = [SweepEnd(slip(0.28).delta + d, 0.001) for d in (-0.0005, 0.0005, 0.0)]
    loose = [SweepEnd(slip(0.28).delta + d, 0.001) for d in (-0.02, 0.02, 0.0)]
    a, b = fit_mu(tight), fit_mu(loose)
    assert a.details["errors_scaled_by"] == 1.0
    assert b.details["errors_scaled_by"] > 10
    assert b.err > 10 * a.err and b.ci[0] < 0.28 < b.ci[1]


def test_threshold_curve_matches_the_theory_and_is_monotone():
    mus = np.array([0.0, 0.1, 0.2, 0.33])
    np.testing.assert_allclose(threshold_gap(mus), [slip(m).delta for m in mus], atol=2e-4)
    assert threshold_gap(0.6) == pytest.approx(threshold_gap(MU_FLIP))   # flat past the flip
    assert mu_at_gap(slip(0.2).delta) == pytest.approx(0.2, abs=2e-4)
    assert math.isnan(mu_at_gap(3.0))


def test_bad_sweep_input_names_the_field():
    with pytest.raises(ValueError, match="err_over_l"):
        SweepEnd(1.6, 0.0, label="s1")
    with pytest.raises(ValueError, match="ended"):
        SweepEnd(1.6, 0.01, ended="maybe")
    assert fit_mu([]).status == "no_data"


# --- speed ------------------------------------------------------------------------------

def _clips(C=2.92, ls=(0.008, 0.022, 0.034), rel=1e-3, seed=1):
    rng = np.random.default_rng(seed)
    out = []
    for l in ls:
        v = C * math.sqrt(G * l)
        out.append(SpeedObservation(v * (1 + rel * rng.standard_normal()), v * rel, l, 0.0))
    return out


def test_prefactor_recovered_and_deterministic():
    obs = _clips()
    r = fit_speed_prefactor(obs)
    assert r.success and r.ci_method == "bootstrap"
    assert r.ci[0] < 2.92 < r.ci[1] and r.err < 0.01
    again = fit_speed_prefactor(obs)
    assert again.estimate == r.estimate and again.ci == r.ci      # same seed, same numbers
    assert not r.contains(2.138)             # the scaling's 2.14 is far outside


def test_prefactor_interval_carries_the_l_eg_uncertainty():
    exact = _clips(rel=1e-4)
    with_l = [SpeedObservation(o.v_m_s, o.v_err_m_s, o.l_eg_m, 0.02 * o.l_eg_m) for o in exact]
    a, b = fit_speed_prefactor(exact), fit_speed_prefactor(with_l)
    # 2% on l_eg is 1% on C; a 95% interval of three clips is about 2 x 1.96 x 1% / sqrt(3)
    assert b.ci[1] - b.ci[0] == pytest.approx(2 * 1.96 * 0.01 * 2.92 / math.sqrt(3), rel=0.15)
    assert b.ci[1] - b.ci[0] > 20 * (a.ci[1] - a.ci[0])


def test_exponent_recovered_against_one_half_and_other_powers():
    r = fit_speed_exponent(_clips())
    assert r.ci[0] < 0.5 < r.ci[1] and r.err < 0.01
    ls = (0.01, 0.02, 0.04)
    obs = [SpeedObservation(3.0 * l ** 0.7, 3.0 * l ** 0.7 * 1e-3, l) for l in ls]
    assert fit_speed_exponent(obs).estimate == pytest.approx(0.7, abs=1e-6)


def test_speed_fits_refuse_what_they_cannot_fit():
    same_l = [SpeedObservation(1.0, 0.01, 0.02), SpeedObservation(1.1, 0.01, 0.02)]
    assert fit_speed_exponent(same_l).status == "no_data"
    assert fit_speed_prefactor([]).status == "no_data"
    assert fit_speed_prefactor([SpeedObservation(1.0, 0.0, 0.02)]).status == "failed"
    with pytest.raises(ValueError, match="l_eg_m"):
        SpeedObservation(1.0, 0.01, -0.02)


# --- l_eg ---------------------------------------------------------------------------------

def test_l_eg_sources_in_order():
    given = {"scene": {"sheet": {"l_eg_mm": 21.6, "l_eg_source": "material"}}}
    assert l_eg_from_summary(given).source == "material"
    cant = {"scene": {"sheet": {"l_eg_mm": None, "l_eg_source": "unknown"}},
            "results": {"estimates": {"l_eg_mm": {"value": 25.0, "err": 0.1, "n": 3}}}}
    e = l_eg_from_summary(cant)
    assert e.source == "cantilever elastica" and e.ci_mm == pytest.approx((24.804, 25.196))
    fold_na = {"scene": {"sheet": {"l_eg_source": "unknown"}},
               "results": {"l_eg_fit": {"status": "not_available", "message": "not yet"}}}
    e = l_eg_from_summary(fold_na)
    assert e.l_eg_mm is None and not e.success and e.message == "not yet"
    fold_ok = {"scene": {"sheet": {"l_eg_source": "unknown"}},
               "results": {"l_eg_fit": {"status": "ok", "success": True, "message": "",
                                        "l_eg_mm": 30.0, "l_eg_ci_mm": [29.0, 31.0],
                                        "method": "whole shape", "residual_px": 0.3,
                                        "n_frames": 5}}}
    e = l_eg_from_summary(fold_ok)
    assert e.source == "fold shape" and e.err_mm == pytest.approx(1.0 / 1.96)
    assert l_eg_from_summary({}).status == "not_available"


def test_fit_result_describes_each_status():
    ok = FitResult("C", 2.9, (2.8, 3.0), 0.95, "bootstrap", "ok", "", 3)
    assert "C = 2.9 [2.8, 3]" in ok.describe() and ok.contains(2.92) and ok.success
    lb = FitResult("mu", None, (0.39, math.inf), 0.95, "profile likelihood", "lower_bound", "x", 1)
    assert lb.describe().startswith("mu > 0.39") and lb.err is None and not lb.success
