"""A band lift-off's stated sigma where its flat run is short: the level c and the tilt rest
on a few flat columns at gains of px of contact per px of height, so their own scatter must
reach the contact's sigma even when the hundred-odd rising columns are clean."""
import numpy as np

from foldvision.band_model import _edge_curve
from foldvision.band_onset import fit_band_onset

LAM, KAPPA, NU, H, U0, C = 95.0, 0.14, 0.01, 10.0, 300.0, 20.0


def _edge(n_flat):
    """An exact upper edge of the family: n_flat columns of flat layer, then the rise."""
    ue, ve, slope = _edge_curve(LAM, KAPPA, NU, H)
    keep = np.arctan(slope) < 1.1
    u = np.concatenate([U0 - np.arange(float(n_flat), 0.0, -1.0), U0 + ue[keep][::2]])
    v = np.concatenate([np.full(n_flat, C), C + ve[keep][::2]])
    return u, v


def _fit(u, v):
    return fit_band_onset(u, v, +1, half_thickness=H, u0_guess=U0 + 3.0, lam_guess=80.0,
                          l_eg_px=LAM / np.cbrt(KAPPA), edge_sigma=0.05)


def _draws(flat_sd, rise_sd, n_flat=8, n=60, seed=3):
    u, v = _edge(n_flat)
    rng = np.random.default_rng(seed)
    err, sig = [], []
    for _ in range(n):
        noise = rng.normal(0.0, rise_sd, v.size)
        noise[:n_flat] = rng.normal(0.0, flat_sd, n_flat)
        on = _fit(u, v + noise)
        assert on.success, on.message
        err.append(on.u0 - U0)
        sig.append(on.u0_err)
    return np.array(err), np.array(sig)


def test_a_short_flat_run_scattered_more_than_the_rise_keeps_its_contact_within_two_sigma():
    # the flat layer's crossings 6x noisier than the rise's (its light or pixel phase
    # differs from the rise's): the contact scatters with them, and the stated sigma too
    err, sig = _draws(flat_sd=0.25, rise_sd=0.05)
    assert np.mean(np.abs(err) <= 2.0 * sig) >= 0.9
    # and the stated sigma is the scatter's, not a blanket inflation
    assert np.median(sig) < 2.0 * np.std(err)


def test_evenly_scattered_edge_states_its_own_scatter():
    # every column alike: the covariance is right, and the sandwich estimate must not
    # push the stated sigma far past the contact's actual scatter
    err, sig = _draws(flat_sd=0.05, rise_sd=0.05)
    assert np.mean(np.abs(err) <= 2.0 * sig) >= 0.9
    assert np.median(sig) < 1.5 * np.std(err)


def test_one_flat_column_off_moves_the_contact_within_its_stated_sigma():
    u, v = _edge(6)
    rng = np.random.default_rng(1)
    v = v + rng.normal(0.0, 0.03, v.size)
    v[0] += 0.45                 # one column of the short flat run a few tenths off
    on = _fit(u, v)
    assert on.success, on.message
    assert abs(on.u0 - U0) <= 2.0 * on.u0_err, (on.u0 - U0, on.u0_err)
