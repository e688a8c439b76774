"""A thin sheet's lift-off in a small frame (l_eg ~ 120 px): heights on a fibre lying
across the rise must not pull the contact (foldvision.liftoff._clip_strays).

The rise is the theory's exact shape; the fibre is a run of heights replaced by a near
level stretch above the sheet, as a column's strongest band reads it where a bright fibre
crosses a faint sheet (the stress bench's size_640 frame that put this lift-off 15 px off).
"""
import numpy as np
import pytest

from foldvision.liftoff import COLUMN_SIGMA_PX, _clip_strays
from foldvision.onset import fit_elastica_onset, nu_fold_mean
from foldvision.theory import solve_fold

L = 118.0          # l_eg in px, as the stress bench's 640 x 512 frames have it
TOL = 1.0 + 0.25 + 1.4      # liftoff_elastica's: a pixel, half a 0.5 px sheet, one blur


def _rise(gap, rng, u0=300.0, theta_max=1.15):
    sm = solve_fold(delta=gap).sample(20000)
    stop = int(np.argmax(sm["theta"] > theta_max))
    x, y = sm["x"][:stop] * L, sm["y"][:stop] * L
    u = np.arange(0.0, x.max(), 1.0)
    v = np.interp(u, x, y)
    keep = v >= 4.0               # the columns' floor on a blurred thin sheet, and above
    u, v = u[keep] + u0, v[keep] + 0.1 * rng.standard_normal(int(keep.sum()))
    return u, v


def _fit(u, v, b):
    w = np.full(u.size, 1.0 / COLUMN_SIGMA_PX)
    opts = dict(u0_guess=float(u[0]) - 50.0, lam_guess=L / 1.9, l_eg_px=None, weights=w,
                free_length=b, solver="lm", nu_mean=nu_fold_mean(0.25, b))
    return fit_elastica_onset(u, v, 1, **opts), opts


@pytest.mark.parametrize("gap", (1.3, 2.0))
def test_a_fibre_across_the_rise_does_not_move_the_lift_off(gap):
    rng = np.random.default_rng(1)
    sol = solve_fold(delta=gap)
    u, v = _rise(gap, rng)
    clean, opts = _fit(u, v, sol.b * L)
    assert clean.success and clean.u0 == pytest.approx(300.0, abs=3 * clean.u0_err + 0.3)
    # a fibre 12-14 px up over 12 columns, where the sheet is 5-12 px up
    on_fibre = (v > 5.0) & (v < 12.0)
    on_fibre &= np.cumsum(on_fibre) <= 12
    vf = np.where(on_fibre, 12.0 + 2.0 * rng.random(v.size), v)
    pulled, _ = _fit(u, vf, sol.b * L)
    on, uu, vv, ww, _ = _clip_strays(pulled, u, vf, opts["weights"], 1, opts, TOL)
    assert on.success
    # the fibre moved the plain fit; without the heights off the rise the contact is back
    # within its own stated sigma of the truth, and the heights kept are the sheet's
    assert abs(on.u0 - 300.0) < max(3 * on.u0_err, 1.0)
    assert abs(on.u0 - 300.0) < abs(pulled.u0 - 300.0)
    assert uu.size == ww.size == vv.size
    assert np.all(np.abs(vv - np.interp(uu, u, v)) < TOL)


def test_no_strays_leaves_the_fit_as_it_was():
    rng = np.random.default_rng(2)
    u, v = _rise(1.6, rng)
    on, opts = _fit(u, v, solve_fold(delta=1.6).b * L)
    again, uu, vv, ww, opts2 = _clip_strays(on, u, v, opts["weights"], 1, opts, TOL)
    assert again is on and uu is u and opts2 is opts
