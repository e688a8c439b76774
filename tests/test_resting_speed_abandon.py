"""The touch-down fit stops at the first iterate whose contact lies beyond 3 sigma past the tip
(resting_end's test of the converged contact, made at every iterate): the same answers as the
fit run to convergence, on an end that comes down at its tip at an angle (a rendered 6 px
sheet at gap 2.3 l_eg, below delta_+ = 2.48) and on an end resting flat (the theory's
touch-down family, exact heights), where the test never holds."""
import numpy as np
import pytest

from foldvision import measure, onset, resting_end as resting_mod
from foldvision.io import to_gray_float
from foldvision.segment import find_table
from foldvision.synth.fold_scenes import fold_for_gap, render_fold_frame
from foldvision.synth.imaging import Imaging

MPP, L_EG = 0.2, 37.1            # mm/px and mm (as the flat-ends bench): l_eg = 185.5 px


def _to_convergence(monkeypatch):
    """resting_end with its touch-down fits run to convergence (no abandon test), and the
    statuses of the fits made."""
    statuses = []
    orig = resting_mod.fit_elastica_touchdown

    def fit(*a, abandon=None, **kw):
        r = orig(*a, **kw)
        statuses.append(r.status)
        return r
    monkeypatch.setattr(resting_mod, "fit_elastica_touchdown", fit)
    return statuses


def _fields(rest):
    return rest.touch_u, rest.touch_err, rest.dead_length, rest.method


@pytest.fixture(scope="module")
def landing_at_an_angle():
    """resting_end's arguments for a 6 px sheet whose end comes down at its tip (gap 2.3)."""
    t_px = 6.0
    im = Imaging(size=(640, 1000), mm_per_px=MPP, thickness_px=t_px, polarity="bright", tilt_deg=-2.0,
                 noise_pct=3.0, psf_sigma_px=1.0, background=0.55, contrast=0.4, dust=2)
    img, row, _ = render_fold_frame(fold_for_gap(2.3, t_px * MPP / L_EG), L_EG, im,
                                    thickness_mm=t_px * MPP, rng=11)
    assert row["dead_length_mm"] == pytest.approx(0.0, abs=1e-9)
    g = to_gray_float(img)
    calls = []
    orig = measure.resting_end

    def spy(*a, **kw):
        calls.append((a, kw))
        return orig(*a, **kw)
    mp = pytest.MonkeyPatch()
    mp.setattr(measure, "resting_end", spy)
    try:
        measure.measure_fold_frame(g, table=find_table(g)[0])
    finally:
        mp.undo()
    assert len(calls) == 1
    return calls[0]


def test_abandoned_touchdown_gives_the_converged_answer(landing_at_an_angle, monkeypatch):
    a, kw = landing_at_an_angle
    statuses = []
    orig = resting_mod.fit_elastica_touchdown

    def fit(*a_, **kw_):
        r = orig(*a_, **kw_)
        statuses.append(r.status)
        return r
    monkeypatch.setattr(resting_mod, "fit_elastica_touchdown", fit)
    fast = resting_mod.resting_end(*a, **kw)
    assert statuses == [onset.ABANDONED]
    monkeypatch.undo()
    conv_statuses = _to_convergence(monkeypatch)
    full = resting_mod.resting_end(*a, **kw)
    assert conv_statuses == [0]
    # the end comes down at its tip either way: nothing rests, the contact is the tip
    assert full.dead_length == 0.0 and full.method == ""
    assert full.touch_u == kw["u_tip"]
    assert _fields(fast) == _fields(full)


def test_resting_end_never_abandoned(monkeypatch):
    """An end resting 30 px before its tip: the fit's iterates never pass the tip, and the
    answer is the converged fit's, to the bit."""
    from test_resting_speed_descent import _end
    fast = _end(with_fibre=False, descent_known=True)
    statuses = _to_convergence(monkeypatch)
    full = _end(with_fibre=False, descent_known=True)
    assert statuses and statuses[0] == 0
    assert fast.dead_length > 0
    assert _fields(fast) == _fields(full) and fast.message == full.message


def test_abandon_stops_at_the_first_iterate_meeting_the_test():
    """fit_elastica_touchdown's hook: the iterate returned meets the test, with the u0_err
    the fit would state there; a test never met leaves the fit as without it."""
    lam, kappa, u_td = 60.0, 1.1, 300.0
    u = np.arange(310.0, 420.0)
    rng = np.random.default_rng(3)
    v = onset.onset_height(u - u_td, lam, kappa, 0.0, kind="touchdown") + 0.05 * rng.standard_normal(u.size)
    w = np.full(u.size, 20.0)
    opts = dict(u0_guess=320.0, lam_guess=50.0, free_offset=True, weights=w)
    plain = onset.fit_elastica_touchdown(u, v, 1, **opts)
    never = onset.fit_elastica_touchdown(u, v, 1, abandon=lambda u0, err: False, **opts)
    assert plain.status == 0 and abs(plain.u0 - u_td) < 3 * plain.u0_err
    assert (never.u0, never.u0_err, never.lam, never.kappa, never.offset) == \
        (plain.u0, plain.u0_err, plain.lam, plain.kappa, plain.offset)
    seen = []

    def after_two(u0, err):
        if err == 0.0:                 # asked first at sigma 0 (the test could hold there)
            return True
        seen.append((u0, err))
        return len(seen) == 2
    stopped = onset.fit_elastica_touchdown(u, v, 1, abandon=after_two, **opts)
    assert stopped.status == onset.ABANDONED and not stopped.success
    assert (stopped.u0, stopped.u0_err) == seen[1]
    assert np.isfinite(stopped.u0_err) and stopped.u0_err > 0
