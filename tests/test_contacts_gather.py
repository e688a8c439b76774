"""The shifted templates' gather (contacts._shifted) must give the same numbers whichever
copy it takes (a strided view's for large scans, np.take's for small), and the profile at
every difference r_i - c_j."""
import numpy as np
import pytest

from foldvision.contacts import _VIEW_GATHER_MIN, _gather, _shifted


@pytest.mark.parametrize("ir, ic", [(1, 10), (5, 2), (5, -2), (-1, 10), (-5, -2)])
@pytest.mark.parametrize("lead", [(), (16,)])
def test_view_and_take_gathers_agree_bit_for_bit(ir, ic, lead, monkeypatch):
    nr, nc = 57, 40
    lo = min(0, -ic * (nc - 1)) + min(0, ir * (nr - 1))
    hi = max(0, -ic * (nc - 1)) + max(0, ir * (nr - 1))
    prof = np.random.default_rng(0).normal(size=lead + (hi - lo + 1,))
    want = prof[..., np.subtract.outer(-ic * np.arange(nc), -ir * np.arange(nr)) - lo]
    import foldvision.contacts as C
    for threshold in (0, 10**9):          # the view's copy, then np.take's
        monkeypatch.setattr(C, "_VIEW_GATHER_MIN", threshold)
        got = _gather(prof, ir, ic, nr, nc, lo)
        assert got.flags.c_contiguous and got.shape == lead + (nc, nr)
        assert np.array_equal(got, want)
    assert _VIEW_GATHER_MIN > 0


@pytest.mark.parametrize("dr, dc", [(0.5, 0.2), (0.1, 1.0), (0.1, -1.0), (0.5, 0.05)])
def test_shifted_is_the_profile_at_every_difference(dr, dc):
    r = -3.0 + dr * np.arange(60)
    c = 1.0 + dc * np.arange(45)
    got = _shifted(np.tanh, r, c)
    assert got.shape == (45, 60)
    assert np.allclose(got, np.tanh(r[None, :] - c[:, None]), rtol=0, atol=1e-12)
