"""The touch-down fit's base prior (resting_end.BASE_PRIOR_PX, onset's ``offset_prior``).

A resting end's touch-down is fitted to heights from a couple of pixels above the resting
stretch, where the base trades with the contact along the rise's shape; the stretch's own
level fixes the base to a fraction of a pixel. Held here against the theory's exact
delta_+ loop past its touch-down: the prior's limits are the pinned and the free fits, and
with the base known it states and finds the contact closer than the free base does.
"""
import numpy as np
import pytest

from foldvision import resting_end
from foldvision.onset import fit_elastica_touchdown
from foldvision.synth.fold_scenes import fold_for_gap

L = 185.0          # l_eg in px
CLEAR = 3.0        # heights used from this far above the resting stretch (2 blurs and a pixel)


def _rise(gap, u0, noise, seed):
    """Heights (px) of the exact loop at unit columns from its touch-down at ``u0`` (the sheet
    rising towards +u) up to half the loop's height, only where it stands CLEAR of the layer,
    with Gaussian noise of ``noise`` px."""
    sol = fold_for_gap(gap, 0.0)
    assert sol.regime == "flat_end" and sol.dead_length > 0.1
    sm = sol.sample(20000)
    x, y = sm["x"], sm["y"]
    top = int(np.argmax(y))
    xd, yd = (x[top:] - x[-1])[::-1] * L, (y[top:] - y[-1])[::-1] * L
    keep = yd < 0.5 * yd.max()
    xd, yd = xd[keep], yd[keep]
    u = np.arange(1.0, xd.max(), 1.0)
    v = np.interp(u, xd, yd)
    sel = v > CLEAR
    rng = np.random.default_rng(seed)
    return u[sel] + u0, v[sel] + noise * rng.standard_normal(int(sel.sum()))


def _fit(u, v, u0, **kw):
    return fit_elastica_touchdown(u, v, 1, u0_guess=u0 + 5.0, lam_guess=1.1 * 0.5 * L,
                                  free_offset=True, **kw)


def test_the_prior_spans_the_pinned_and_the_free_fits():
    u0 = 100.0
    u, v = _rise(2.6, u0, 0.2, 3)
    free = _fit(u, v, u0)
    loose = _fit(u, v, u0, offset_prior=(0.0, 1e4))
    pinned = fit_elastica_touchdown(u, v, 1, u0_guess=u0 + 5.0, lam_guess=1.1 * 0.5 * L,
                                    free_offset=False)
    tight = _fit(u, v, u0, offset_prior=(0.0, 1e-4))
    assert free.success and loose.success and pinned.success and tight.success
    # a prior far wider than the data's own reach leaves the free fit, one far narrower is
    # the base pinned at the level
    assert abs(loose.u0 - free.u0) < 0.01 * free.u0_err
    assert abs(tight.u0 - pinned.u0) < 0.01 * pinned.u0_err
    assert abs(tight.offset) < 1e-3
    # the prior adds what is known of the base: the contact's sigma lies between the two
    mid = _fit(u, v, u0, offset_prior=(0.0, resting_end.BASE_PRIOR_PX))
    assert pinned.u0_err < mid.u0_err < free.u0_err


@pytest.mark.parametrize("level_high", [0.0, 0.1])
def test_a_known_base_finds_the_touch_down_within_its_stated_error(level_high):
    # noisy heights of the delta_+ loop (every gap past delta_+ has the same free shape) over
    # noise draws. With the level exact, the prior's contact scatters less than the free
    # base's and lies within two of the fit's sigmas; read a tenth of a pixel high (as the
    # columns' floor at t + 0.05 reads a resting stretch: resting_end.BASE_PRIOR_PX), within
    # two of the sigmas resting_end states (the fit's beside its measured systematic)
    u0, sb = 100.0, resting_end.BASE_PRIOR_PX
    err_free, err_prior, cover = [], [], []
    for seed in range(24):
        u, v = _rise(2.6, u0, 0.2, seed)
        v = v - level_high
        free = _fit(u, v, u0)
        prior = _fit(u, v, u0, offset_prior=(0.0, sb))
        assert free.success and prior.success
        err_free.append(free.u0 - u0)
        err_prior.append(prior.u0 - u0)
        stated = prior.u0_err if level_high == 0 else np.hypot(prior.u0_err, resting_end.TOUCHDOWN_ELASTICA_SYSTEMATIC_PX)
        cover.append(abs(prior.u0 - u0) < 2 * stated)
    rms = lambda e: float(np.sqrt(np.mean(np.square(e))))
    assert rms(err_prior) < rms(err_free)
    assert np.mean(cover) >= 0.9
