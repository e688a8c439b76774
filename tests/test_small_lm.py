"""foldvision.fit.small_lm against scipy's least_squares on problems with known answers."""
import numpy as np
import pytest
from scipy.optimize import least_squares

from foldvision.fit.small_lm import small_lm

T = np.linspace(0, 4, 60)


def _decay(noise_seed=None):
    y = 2.5 * np.exp(-1.3 * T) + 0.4
    if noise_seed is not None:
        y = y + np.random.default_rng(noise_seed).normal(0, 0.01, T.size)
    f = lambda p: p[0] * np.exp(-p[1] * T) + p[2] - y
    j = lambda p: np.stack([np.exp(-p[1] * T), -p[0] * T * np.exp(-p[1] * T), np.ones_like(T)], 1)
    return f, j


def test_exact_data_recover_the_parameters():
    f, j = _decay()
    res = small_lm(f, j, [1.0, 0.5, 0.0])
    assert res.success and res.status > 0
    assert res.x == pytest.approx([2.5, 1.3, 0.4], abs=1e-7)
    assert res.nfev < 30


def _tight(f, j, bounds):
    return least_squares(f, [1.0, 0.5, 0.0], jac=j, bounds=bounds, ftol=1e-15, xtol=1e-15, gtol=1e-15)


def _sigma(res, free=slice(None)):
    """Standard errors of the (free) parameters at a minimum."""
    J = res.jac[:, free]
    return np.sqrt(np.diag(np.linalg.inv(J.T @ J)) * 2 * res.cost / (J.shape[0] - J.shape[1]))


def test_noisy_data_give_scipys_minimum():
    f, j = _decay(noise_seed=3)
    b = ([0, 0, -1], [10, 10, 1])
    ref = _tight(f, j, b)
    res = small_lm(f, j, [1.0, 0.5, 0.0], bounds=b)
    assert res.success
    # the same minimum, to a thousandth of each parameter's standard error
    assert np.all(np.abs(res.x - ref.x) < 1e-3 * _sigma(ref))
    assert res.cost == pytest.approx(ref.cost, rel=1e-8)


def test_a_minimum_outside_the_box_ends_on_the_bound():
    f, j = _decay()
    # the offset is 0.4; capped at 0.2 the best fit holds it there and refits the rest
    b = ([0, 0, -1], [10, 10, 0.2])
    ref = _tight(f, j, b)
    res = small_lm(f, j, [1.0, 0.5, 0.0], bounds=b)
    assert res.success and res.x[2] == 0.2
    assert res.cost == pytest.approx(ref.cost, rel=1e-8)
    assert np.all(np.abs(res.x[:2] - ref.x[:2]) < 1e-3 * _sigma(ref, slice(0, 2)))


def test_running_out_of_evaluations_is_not_success():
    f, j = _decay()
    res = small_lm(f, j, [1.0, 0.5, 0.0], max_nfev=2)
    assert not res.success and res.status == 0 and "maximum" in res.message


def test_non_finite_start_is_a_clear_error():
    with pytest.raises(ValueError, match="not finite"):
        small_lm(lambda p: np.array([np.nan]), lambda p: np.ones((1, 1)), [0.0])


def test_a_parameter_at_its_bound_is_held_when_the_damped_step_points_out():
    """At x2 = hi with the gradient pushing x2 inwards, the correlated damped step still
    moves x2 outwards: the step must hold x2 at its bound and solve for x1 alone (a
    clipped step lost its prediction and was damped again and again: the touch-down band
    fits took 10-58 evaluations that way)."""
    from foldvision.fit.small_lm import _free_step
    A = np.array([[1.0, 0.99], [0.99, 1.0]])
    x, lo, hi = np.array([3.0, 1.0]), np.array([-np.inf, -np.inf]), np.array([np.inf, 1.0])
    g = A @ (x - np.array([0.0, 2.0]))          # the minimum (0, 2) lies past x2's bound
    assert g[1] > 0                              # so x2 is free by its gradient ...
    d, mu = np.diag(A).copy(), 1e-3
    free = np.array([True, True])
    assert np.linalg.solve(A + mu * np.diag(d), -g)[1] > 0     # ... but its step points out
    step = _free_step(A, g, d, mu, free, True, x, lo, hi)
    assert step[1] == 0.0
    assert step[0] == pytest.approx(-g[0] / (A[0, 0] + mu * d[0]), rel=1e-12)
    # nothing at a bound: the plain damped step
    inner = np.array([3.0, 0.5])
    assert np.array_equal(_free_step(A, g, d, mu, free, True, inner, lo, hi),
                          -np.linalg.solve(A + mu * np.diag(d), g))
