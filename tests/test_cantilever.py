"""The Peirce cantilever against limits, classical results and an independent integrator.

Tolerances are tiered by the claim: identities of the exact elastica (round trips, the
first integral, an independent integrator) to 1e-8 or better; asymptotic limits to the size
of the next term; empirical rules (Peirce) to the precision they were published with.
"""
import math

import numpy as np
import pytest
from numpy.polynomial import Polynomial
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.special import jv

from foldvision.theory._chebyshev import cheb_grid, interpolate
from foldvision.theory import (cantilever_l_eg_from, fit_cantilever, greenhill_beta,
                               greenhill_length, peirce_bending_length, peirce_rigidity,
                               solve_cantilever)
from foldvision.theory.material import elastogravity_length_from_rigidity


def _greenhill_exact() -> float:
    """(9/4) j^2, j the first positive zero of J_{-1/3} (Greenhill 1881)."""
    j = brentq(lambda x: jv(-1.0 / 3.0, x), 1.0, 2.5, xtol=1e-15)
    return 2.25 * j * j


def _assert_checked(sol):
    assert sol.success, sol.message
    assert sol.residual < 1e-8 and sol.first_integral_error < 1e-8
    assert sol.moment_balance_error < 1e-8 and sol.resolution < 1e-10


# --- small deflection ---------------------------------------------------------------------------

def _c3_perturbation() -> float:
    """Coefficient of beta^3 in tip_drop / L = beta / 8 + c3 beta^3 + ..., by exact polynomial
    perturbation theory: theta = beta t1 + beta^3 t3, t1'' = 1 - s, t3'' = -(1 - s) t1^2 / 2,
    t(0) = t'(1) = 0; y(1) = integral sin(theta) = beta int t1 + beta^3 int (t3 - t1^3 / 6)."""
    s, one = Polynomial([0.0, 1.0]), Polynomial([1.0])
    t1 = ((one - s) ** 3 - 1.0) / 6.0
    G = (-(one - s) * t1**2 / 2.0).integ()
    t3 = (G - G(1.0)).integ()
    Y = (t3 - t1**3 / 6.0).integ()
    return -(Y(1.0) - Y(0.0))


def test_small_deflection_limit_q_L4_over_8B():
    sol = solve_cantilever(0.01)
    _assert_checked(sol)
    # beta = 1e-6: the next term is 8 c3 beta^2 ~ 1e-14 relative, below the round-off
    assert sol.tip_drop_over_L == pytest.approx(1e-6 / 8.0, rel=1e-10)
    # and the approach: tip_drop / (beta L / 8) = 1 + 8 c3 beta^2 = 1 - beta^2 / 80 (c3 below),
    # the next term (~3e-4 beta^4) far below the 1 % asked of the first
    for lam in (0.2, 0.5):
        beta = lam**3
        shortfall = 1.0 - solve_cantilever(lam).tip_drop_over_L / (beta / 8)
        assert shortfall == pytest.approx(beta**2 / 80, rel=0.01)


def test_next_order_correction_sign_and_size():
    c3 = _c3_perturbation()
    assert c3 == pytest.approx(-1.0 / 640.0, rel=1e-12)   # the drop is less than linear theory's
    q = {b: (solve_cantilever(np.cbrt(b)).tip_drop_over_L - b / 8) / b**3 for b in (0.01, 0.02)}
    assert q[0.01] < 0 and q[0.02] < 0
    # q = c3 + c5 beta^2: Richardson removes c5; what is left is round-off (~1e-16 / 1e-6)
    assert (4 * q[0.01] - q[0.02]) / 3 == pytest.approx(c3, rel=1e-6)


# --- Peirce ------------------------------------------------------------------------------------

def test_peirce_angle_at_twice_the_bending_length():
    sol = solve_cantilever(2.0)
    _assert_checked(sol)
    chord = math.degrees(sol.chord_angle)
    # measured: 41.4873 deg. Peirce (1930) printed 41.5 to 0.1 deg, so agreement to half
    # that digit is all the printed number can claim.
    assert abs(chord - 41.5) < 0.05
    assert chord == pytest.approx(41.48730, abs=1e-4)   # our number, pinned against drift


def test_peirce_bending_length_on_the_exact_elastica():
    # Peirce's formula is exact as L/l -> 0 (tan theta -> beta/8) and an empirical fit beyond.
    # Measured c/l_eg - 1: 4e-7 (L/l 0.3), 5e-4 (1), 0.5% (1.5), 1.9% (2), 3.8% (2.5),
    # 6.2% (3), 12% (4): within a few percent up to chords of ~57 degrees.
    errs = {}
    for lam in (0.3, 1.0, 1.5, 2.0, 2.5, 4.0):
        sol = solve_cantilever(lam)
        errs[lam] = peirce_bending_length(lam, sol.chord_angle) - 1.0   # L in units of l_eg
    assert abs(errs[0.3]) < 1e-5 and abs(errs[1.0]) < 1e-3
    assert 0 < errs[1.5] < 0.01 and 0.015 < errs[2.0] < 0.025 and errs[2.5] < 0.045
    assert errs[4.0] > 0.1             # and it really does fail for long overhangs
    assert all(np.diff([errs[k] for k in sorted(errs)]) > 0)


def test_peirce_rigidity_is_areal_weight_times_c_cubed():
    W, L, th = 13.6, 0.05, math.radians(41.5)
    c = peirce_bending_length(L, th)
    G = peirce_rigidity(W, L, th)
    assert G == pytest.approx(W * c**3, rel=1e-14)
    assert elastogravity_length_from_rigidity(G, W) == pytest.approx(c, rel=1e-14)
    for bad in (0.0, math.pi / 2, -0.1, float("nan")):
        with pytest.raises(ValueError, match="chord_angle"):
            peirce_bending_length(L, bad)
    with pytest.raises(ValueError, match="L"):
        peirce_bending_length(-1.0, th)
    with pytest.raises(ValueError, match="areal_weight"):
        peirce_rigidity(0.0, L, th)


# --- Greenhill and buckling ------------------------------------------------------------------------

def test_greenhill_load_from_the_collocation_operator():
    ref = _greenhill_exact()
    assert ref == pytest.approx(7.8373, abs=5e-5)
    for n in (24, 48):
        assert greenhill_beta(n) == pytest.approx(ref, rel=1e-10)
    assert greenhill_length() == pytest.approx(ref ** (1 / 3), rel=1e-10)


def test_tilted_column_deflects_little_below_greenhill_and_buckles_above():
    bG, eps = _greenhill_exact(), 0.01
    tip = {f: solve_cantilever((f * bG) ** (1 / 3), clamp_angle=np.pi / 2 - eps) for f in (0.5, 0.8, 1.3)}
    assert all(s.success and s.stable for s in tip.values())
    # below: the tilt is amplified as 1 / (1 - beta / beta_G) (Southwell), tip still near vertical
    for f in (0.5, 0.8):
        assert tip[f].tip_x_over_L == pytest.approx(eps / (1 - f), rel=0.03)
    # above: it falls over
    assert tip[1.3].tip_x_over_L > 0.7 and math.degrees(tip[1.3].end_angle) < 10


def test_upright_column_buckles_supercritically_above_greenhill():
    bG = _greenhill_exact()
    below = solve_cantilever(0.99 * bG ** (1 / 3), clamp_angle=np.pi / 2)
    assert below.success and below.stable and abs(below.tip_x) < 1e-12
    amp = {}
    for d in (0.0025, 0.01):
        sol = solve_cantilever(((1 + d) * bG) ** (1 / 3), clamp_angle=np.pi / 2)
        assert sol.success and sol.stable and sol.tip_x > 0, sol.message
        amp[d] = np.pi / 2 - sol.end_angle
    # pitchfork: amplitude ~ sqrt(beta / beta_G - 1); measured ratio 1.995
    assert amp[0.01] / amp[0.0025] == pytest.approx(2.0, rel=0.01)


# --- extremes, checks and an independent integrator ---------------------------------------------

def test_extremes_converge_with_checks():
    short = solve_cantilever(0.01)
    _assert_checked(short)
    long = solve_cantilever(30.0)           # beta = 27000
    _assert_checked(long)
    assert long.end_angle == pytest.approx(-np.pi / 2, abs=1e-9)
    assert long.tip_drop_over_L > 0.995 and math.degrees(long.chord_angle) > 89.0


def test_too_few_nodes_is_a_clear_failure_not_a_wrong_answer():
    sol = solve_cantilever(30.0, n=32)
    assert not sol.success and sol.status in (1, 2)
    assert ("raise n" in sol.message) if sol.status == 2 else sol.message


def test_first_integral_and_moment_balance_from_public_outputs():
    for lam, a in ((1.7, 0.0), (3.0, 0.6), (2.5, -0.8)):
        sol = solve_cantilever(lam, clamp_angle=a)
        _assert_checked(sol)
        k0 = sol.kappa[0] * lam                                  # theta'(0) in units of 1/L
        assert sol.tip_drop_over_L == pytest.approx(k0**2 / (2 * lam**3) - math.sin(a), abs=1e-11)
        mean_x = cheb_grid(sol.n_nodes - 1).w @ sol.x            # centre of mass, in l_eg
        assert sol.clamp_moment == pytest.approx(lam * mean_x, rel=1e-10)
        sh = sol.shape("L")
        assert sh["x"][-1] == pytest.approx(sol.tip_x_over_L) and sh["s"][-1] == pytest.approx(1.0)


@pytest.mark.parametrize("lam, a", [(1.5, 0.0), (2.2, 0.4)])
def test_against_shooting_with_solve_ivp(lam, a):
    beta = lam**3

    def rhs(s, u):
        th, dth = u[0], u[1]
        return [dth, beta * (1 - s) * np.cos(th), np.cos(th), np.sin(th)]

    def shoot(k0):
        return solve_ivp(rhs, (0, 1), [a, k0, 0, 0], method="DOP853", rtol=1e-13, atol=1e-14)

    k0 = brentq(lambda k: shoot(k).y[1, -1], -3 * beta, 0.0, xtol=1e-15)
    th1, _, x1, y1 = shoot(k0).y[:, -1]
    sol = solve_cantilever(lam, clamp_angle=a)
    assert sol.end_angle == pytest.approx(th1, abs=1e-8)
    assert sol.tip_x_over_L == pytest.approx(x1, abs=1e-8)
    assert -sol.tip_drop_over_L == pytest.approx(y1, abs=1e-8)
    assert sol.kappa[0] * lam == pytest.approx(k0, abs=1e-8 * beta)


def test_bad_input_raises_naming_the_argument():
    for bad in (0.0, -1.0, float("nan"), float("inf"), "x"):
        with pytest.raises(ValueError, match="L_over_l"):
            solve_cantilever(bad)
    for bad in (-np.pi / 2, 2.0, float("nan")):
        with pytest.raises(ValueError, match="clamp_angle"):
            solve_cantilever(1.0, clamp_angle=bad)
    with pytest.raises(ValueError, match="n must"):
        solve_cantilever(1.0, n=3)


# --- inverse problems ---------------------------------------------------------------------------------

@pytest.mark.parametrize("a", [0.0, 0.3])
def test_inverse_round_trips(a):
    L = 0.2   # metres, say
    for lam in (0.3, 1.5, 4.0):
        sol = solve_cantilever(lam, clamp_angle=a)
        for key, value in (("tip_drop", sol.tip_drop_over_L * L), ("end_angle", sol.end_angle),
                           ("chord_angle", sol.chord_angle)):
            inv = cantilever_l_eg_from(L=L, clamp_angle=a, **{key: value})
            assert inv.success, inv.message
            assert inv.L_over_l == pytest.approx(lam, rel=1e-8)
            assert inv.l_eg == pytest.approx(L / lam, rel=1e-8)


def test_inverse_out_of_range_is_a_clear_failure():
    cases = [dict(tip_drop=1.2), dict(tip_drop=-0.1), dict(chord_angle=np.pi / 2),
             dict(end_angle=0.2), dict(end_angle=-2.0)]
    for kw in cases:
        inv = cantilever_l_eg_from(L=1.0, **kw)
        assert not inv.success and inv.status == 3 and "outside" in inv.message
        assert math.isnan(inv.l_eg)
    # achievable in principle, but needs L/l_eg beyond the searched range
    inv = cantilever_l_eg_from(L=1.0, tip_drop=0.9999)
    assert inv.status == 3 and "searched range" in inv.message
    # the end angle of a long strip is -90 deg to round-off: it cannot give l_eg
    inv = cantilever_l_eg_from(L=1.0, end_angle=solve_cantilever(20.0).end_angle)
    assert not inv.success and inv.status == 3
    with pytest.raises(ValueError, match="exactly one"):
        cantilever_l_eg_from(L=1.0, tip_drop=0.1, chord_angle=0.3)
    with pytest.raises(ValueError, match="L"):
        cantilever_l_eg_from(L=0.0, tip_drop=0.1)


# --- fitting a measured centreline ------------------------------------------------------------------

def _synthetic(lam, l_eg, rng, *, a=0.0, clamp=(0.0, 0.0), n=40, noise=0.0):
    sol = solve_cantilever(lam, clamp_angle=a)
    s = np.sort(rng.uniform(0.02, 1.0, n))
    s[-1] = 1.0
    x, y = interpolate(cheb_grid(sol.n_nodes - 1), np.vstack([sol.x, sol.y]) * l_eg, s)
    return clamp[0] + x + rng.normal(0, noise, n), clamp[1] + y + rng.normal(0, noise, n)


def test_fit_recovers_l_eg_with_a_calibrated_standard_error():
    rng = np.random.default_rng(2024)
    L, l_true, sigma = 100.0, 50.0, 0.1          # mm; noise 0.1 % of L
    fits = [fit_cantilever(*_synthetic(2.0, l_true, rng, noise=sigma), length=L) for _ in range(20)]
    assert all(f.success for f in fits)
    l = np.array([f.l_eg for f in fits])
    se = np.array([f.l_eg_stderr for f in fits])
    assert np.all(np.abs(l - l_true) < 4 * se)
    assert np.mean(se) < 1e-3 * l_true
    # the standard error is the scatter's: measured ratio ~1.0 (sampling spread ~ +-16 %)
    assert 0.6 < np.std(l, ddof=1) / np.mean(se) < 1.6
    assert np.mean([f.rms_residual for f in fits]) == pytest.approx(sigma, rel=0.2)


def test_fit_with_free_length_tilted_clamp_and_offset():
    rng = np.random.default_rng(5)
    x, y = _synthetic(3.0, 20.0, rng, a=0.25, clamp=(12.0, -3.0), n=60, noise=0.06)
    fit = fit_cantilever(x, y, clamp_angle=0.25, clamp_xy=(12.0, -3.0))
    assert fit.success and fit.length_fitted, fit.message
    assert abs(fit.l_eg - 20.0) < 4 * fit.l_eg_stderr and fit.l_eg_stderr < 0.01 * 20.0
    assert abs(fit.length - 60.0) < 4 * fit.length_stderr
    mx, my = fit.model_curve(50)
    assert (mx[0], my[0]) == pytest.approx((12.0, -3.0))
    # exact points are fitted exactly
    x0, y0 = _synthetic(3.0, 20.0, rng, a=0.25, clamp=(12.0, -3.0))
    exact = fit_cantilever(x0, y0, clamp_angle=0.25, clamp_xy=(12.0, -3.0), length=60.0)
    assert exact.l_eg == pytest.approx(20.0, rel=1e-7) and exact.rms_residual < 1e-6


def test_fit_bad_input_raises():
    x, y = np.linspace(1, 10, 5), -np.linspace(0.1, 2, 5)
    with pytest.raises(ValueError, match="same length"):
        fit_cantilever(x, y[:-1])
    with pytest.raises(ValueError, match="finite"):
        fit_cantilever(np.r_[x[:-1], np.nan], y)
    with pytest.raises(ValueError, match="at least"):
        fit_cantilever(x[:2], y[:2], length=10.0)
    with pytest.raises(ValueError, match="length"):
        fit_cantilever(x, y, length=-1.0)
    with pytest.raises(ValueError, match="clamp_angle"):
        fit_cantilever(x, y, clamp_angle=3.0)
    with pytest.raises(ValueError, match="clamp_xy"):
        fit_cantilever(x, y, clamp_xy=(0.0,))
