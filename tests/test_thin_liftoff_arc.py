"""b as the kernel reads it (foldvision.measure.joined_arc_length on the smoothed joined
path), held against the theory's exact fold shapes: no length from the smoother's end
residuals, and of the trace's noise only the inflation the smoother's response predicts.
"""
import numpy as np
import pytest

from foldvision.centerline import smooth_centreline
from foldvision.measure import SMOOTH_PX, joined_arc_length
from foldvision.theory import solve_fold

L = 150.0            # l_eg in px


def _b(path):
    xy, s, theta, _ = smooth_centreline(path, lam=SMOOTH_PX**4)
    return joined_arc_length(path, xy, s, theta)


def _shape(gap):
    """The exact centreline sampled every ~1 px (as the trace is), its normals, and b (px)."""
    sol = solve_fold(delta=gap)
    n = int(sol.b * L)
    sm = sol.sample(n)
    xy = np.stack([sm["x"], sm["y"]], 1) * L
    normal = np.stack([-np.sin(sm["theta"]), np.cos(sm["theta"])], 1)
    return xy, normal, sol.b * L


def test_a_straight_path_is_its_own_length():
    x = np.linspace(0.0, 100.0, 101)
    path = np.stack([x, 0.3 * x], 1)
    assert _b(path) == pytest.approx(100.0 * np.hypot(1.0, 0.3), abs=1e-6)


@pytest.mark.parametrize("gap", (1.3, 2.4))
def test_exact_shapes_give_their_length(gap):
    # the smoother's bandwidth (SMOOTH_PX) cuts the loop's curvature by a few hundredths of
    # a pixel in all
    xy, _, b = _shape(gap)
    assert _b(xy) == pytest.approx(b, abs=0.02)


@pytest.mark.parametrize("gap", (1.3, 2.4))
def test_trace_noise_inflates_b_only_as_the_smoother_passes_it(gap):
    # white noise sigma across the curve, every h = 1 px, the ends exact (the path's ends
    # are the contacts' model points): the smoothed curve keeps noise of slope variance
    # sigma^2 h / pi * integral w^2 |H(w)|^2 dw = sigma^2 h * (pi / (8 sqrt 2)) / (pi a^3)
    # for H = 1 / (1 + (a w)^4), a = SMOOTH_PX, and each unit of length gains half of it.
    # The smoother's residual at the ends adds nothing (counted as |offset| it added
    # ~0.05 px here at sigma 0.15, ~0.1 at 0.3)
    xy, normal, b = _shape(gap)
    rng = np.random.default_rng(11)
    for sigma in (0.15, 0.3):
        inflation = 0.5 * b * sigma**2 * 1.0 * (np.pi / (8 * np.sqrt(2))) / (np.pi * SMOOTH_PX**3)
        errs = []
        for _ in range(40):
            noise = sigma * rng.standard_normal(len(xy))
            noise[0] = noise[-1] = 0.0
            errs.append(_b(xy + noise[:, None] * normal) - b)
        errs = np.array(errs)
        se = errs.std() / np.sqrt(errs.size)
        assert abs(errs.mean() - inflation) < 3 * se + 0.02
