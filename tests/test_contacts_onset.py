"""contacts.fit_onset fits its trial contacts together (normal equations, and a golden
section walked as a tree): it must give what the one-lstsq-per-contact scan gave, kept here
as the reference, and find exact synthetic onsets."""
import numpy as np
import pytest

from foldvision.contacts import OnsetFit, _onset_rss, _singular_from, fit_onset, golden_section


def reference_rss_at(u, vv, direction, u0):
    """The rss and the rise's coefficients of one trial contact, by np.linalg.lstsq."""
    x = np.clip(direction * (u - u0), 0, None)
    scale = max(float(x.max()), 1.0)
    xs = x / scale
    X = np.stack([np.ones_like(xs), xs**3, xs**4, xs**5], 1)
    coef, *_ = np.linalg.lstsq(X, vv, rcond=None)
    res = vv - X @ coef
    return float(res @ res), coef[-3:] / np.array([scale**3, scale**4, scale**5])


def reference_fit_onset(u, v, direction, *, base=0.0):
    """fit_onset as it was (26ce36a): one np.linalg.lstsq per trial contact, 283 in all."""
    vv = v - base

    def rss_at(u0):
        return reference_rss_at(u, vv, direction, u0)

    grid = np.linspace(u.min(), u.max(), 200)
    vals = np.array([rss_at(g)[0] for g in grid])
    i = int(np.argmin(vals))
    lo, hi = grid[max(i - 2, 0)], grid[min(i + 2, len(grid) - 1)]
    for _ in range(40):
        a = hi - 0.618 * (hi - lo)
        b = lo + 0.618 * (hi - lo)
        if rss_at(a)[0] < rss_at(b)[0]:
            hi = b
        else:
            lo = a
    u0 = 0.5 * (lo + hi)
    rss, coef = rss_at(u0)
    sigma2 = rss / max(len(u) - 4, 1)
    h = 0.5
    curv = (rss_at(u0 + h)[0] - 2 * rss + rss_at(u0 - h)[0]) / (h * h)
    err = float(np.sqrt(2 * sigma2 / curv)) if curv > 0 else float("inf")
    return OnsetFit(u0=u0, u0_err=err, coef=coef, direction=direction, rss=rss, n=len(u))


def onset_heights(u, u0, direction, coef, base):
    x = np.clip(direction * (u - u0), 0, None)
    return base + coef[0] * x**3 + coef[1] * x**4 + coef[2] * x**5


# a rise of ~24 px over 53 px (A, B, C in px^-2, px^-3, px^-4)
COEF = (2e-4, -1e-6, 5e-9)


def same_minimum_px(n, u0_err):
    """How far two golden sections of the same rss may end apart: they visit the same points
    while rss(a) and rss(b) differ by more than its rounding (~n eps rss), and about the
    minimum rss - rss_min ~ rss (u - u0)^2 / (n u0_err^2); so to ~n sqrt(eps) u0_err (plus
    the search's own 1e-8 px when the heights are exact and the rss ~0)."""
    return n * np.sqrt(np.finfo(float).eps) * u0_err + 1e-8


@pytest.mark.parametrize("direction, u0_true, noise, base", [
    (1, 130.3, 0.0, 0.0), (-1, 151.7, 0.0, 1.2), (1, 127.45, 0.15, 0.4), (-1, 148.9, 0.2, 2.0)])
def test_fit_onset_matches_reference_and_truth(direction, u0_true, noise, base):
    rng = np.random.default_rng(int(10 * u0_true))
    u = np.arange(100.0, 181.0, 1.0) + 0.37
    rng.shuffle(u)                                  # the fit must not rely on ordered columns
    v = onset_heights(u, u0_true, direction, COEF, base) + noise * rng.standard_normal(u.size)
    new, ref = fit_onset(u, v, direction, base=base), reference_fit_onset(u, v, direction, base=base)
    assert abs(new.u0 - ref.u0) <= same_minimum_px(u.size, ref.u0_err)
    assert new.rss == pytest.approx(ref.rss, rel=1e-9, abs=1e-20)
    assert new.u0_err == pytest.approx(ref.u0_err, rel=1e-6)
    # the two searches may end a rounding-sized step apart on a flat minimum (above), and
    # the coefficients follow the contact; at the contact fit_onset chose they must be
    # lstsq's to the solve's rounding
    np.testing.assert_allclose(new.coef, reference_rss_at(u, v - base, direction, new.u0)[1],
                               rtol=1e-6, atol=1e-16)
    assert (new.direction, new.n) == (ref.direction, ref.n)
    # and the truth: exact heights give the contact to a thousandth of a pixel
    if noise == 0:
        assert abs(new.u0 - u0_true) < 1e-3
        np.testing.assert_allclose(new.coef, COEF, rtol=1e-3)
    else:
        assert abs(new.u0 - u0_true) < 3 * new.u0_err


def test_onset_rss_equals_lstsq_for_every_trial_contact():
    """Including those with fewer than three positions past them (singular normal
    equations, where lstsq gives the minimum-norm fit) and repeated positions."""
    rng = np.random.default_rng(3)
    u = np.concatenate([np.arange(0.0, 40.0), [39.0, 38.0, 12.0]])     # repeats at the far end
    for direction in (1, -1):
        v = onset_heights(u, 17.2 if direction > 0 else 23.1, direction, (1e-3, -1e-5, 1e-7), 0.3)
        v = v + 0.1 * rng.standard_normal(u.size)
        du = direction * u
        cands = np.linspace(u.min() - 2, u.max() + 2, 173)
        rss, _, _ = _onset_rss(du, v, direction * cands, _singular_from(du))
        for c, r in zip(cands, rss):
            x = np.clip(direction * (u - c), 0, None)
            xs = x / max(float(x.max()), 1.0)
            X = np.stack([np.ones_like(xs), xs**3, xs**4, xs**5], 1)
            res = v - X @ np.linalg.lstsq(X, v, rcond=None)[0]
            assert r == pytest.approx(float(res @ res), rel=1e-11)


def test_onset_fit_with_the_contact_past_the_columns_is_the_flat_base():
    """A stretch with no rise: the fit is the base's scatter, wherever its contact lands."""
    rng = np.random.default_rng(5)
    u = np.arange(0.0, 30.0)
    v = 0.2 * rng.standard_normal(u.size)
    new, ref = fit_onset(u, v, 1), reference_fit_onset(u, v, 1)
    assert abs(new.u0 - ref.u0) <= same_minimum_px(u.size, ref.u0_err)
    assert new.rss == pytest.approx(ref.rss, rel=1e-9)
    assert new.rss <= float(np.sum((v - v.mean()) ** 2)) * (1 + 1e-12)


def test_non_finite_heights_are_a_clear_error():
    u = np.arange(20.0)
    v = np.where(u > 10, (u - 10) ** 3 * 1e-2, 0.0)
    v[5] = np.nan
    with pytest.raises(ValueError, match="finite"):
        fit_onset(u, v, 1)
    with pytest.raises(ValueError, match="one length"):
        fit_onset(u, v[:-1], 1)


def _sequential_golden(f, lo, hi, iterations=40):
    for _ in range(iterations):
        a = hi - 0.618 * (hi - lo)
        b = lo + 0.618 * (hi - lo)
        if f(a) < f(b):
            hi = b
        else:
            lo = a
    return lo, hi


@pytest.mark.parametrize("f", [
    lambda x: (x - 0.3137) ** 2,
    lambda x: np.abs(np.sin(7 * x)) + 0.1 * x,                 # several minima in the bracket
    lambda x: np.floor(4 * x) ** 2 - 2 * np.floor(4 * x),      # flat steps: ties everywhere
    lambda x: np.nan if x > 0.5 else x,                        # NaN compares false
])
@pytest.mark.parametrize("depth, iterations", [(3, 40), (1, 5), (4, 7), (5, 40)])
def test_golden_section_tree_walk_is_the_sequential_search(f, depth, iterations):
    many = lambda pts: np.array([f(p) for p in pts], float)
    got = golden_section(many, -1.0, 2.0, iterations=iterations, depth=depth)
    assert got == _sequential_golden(f, -1.0, 2.0, iterations)


def test_nearly_coincident_positions_past_a_contact_do_not_raise():
    """Three positions past a trial contact a rounding-sized step apart are distinct (the
    exact-fit branch does not take them) but make the batched normal equations singular in
    floating point: the fit falls back to lstsq's per-contact minimum-norm solution instead
    of raising (one frame in 300 of a thin-lift-off study went kernel_error on it)."""
    rng = np.random.default_rng(0)
    du = np.sort(rng.uniform(0, 100, 34))
    du[-4:] = du[-4] + np.array([0.0, 1e-12, 2e-9, 3e-9])
    vv = rng.normal(size=du.size)
    cs = _singular_from(du)
    c = np.linspace(du.min() - 5, min(cs, du.max()) - 1e-9, 50)
    rss, coef, _scale = _onset_rss(du, vv, c, cs)
    ref = np.array([reference_rss_at(du, vv, 1, float(cj))[0] for cj in c])
    np.testing.assert_allclose(rss, ref, rtol=1e-6, atol=1e-9)
    fit = fit_onset(du, vv, 1)
    assert np.isfinite(fit.u0) and np.isfinite(fit.rss)
