"""The recorded prefactor against a fresh coarse run, and against the paper's numbers."""
import pytest

from foldvision.dynamics import predicted_prefactor
from foldvision.dynamics.prefactor import COARSE_CHECK, COARSE_TOL
from foldvision.dynamics.study import run
from foldvision.theory import scaling_prefactor


def test_prefactor_is_a_frozen_record_with_its_provenance():
    p = predicted_prefactor()
    assert 0 < p.C_err < 0.01 * p.C
    assert p.n_segments >= 128 and p.dt > 0 and "study" in p.source
    with pytest.raises(AttributeError):
        p.C = 2.92
    assert set(p.as_dict()) >= {"C", "C_err", "n_segments", "dt", "method", "source"}


def test_a_fresh_coarse_run_reproduces_the_record_and_agrees_with_C():
    p = predicted_prefactor()
    fresh = run(n_free=COARSE_CHECK["n_free"], dt=COARSE_CHECK["dt"])
    assert fresh["status"] == 0
    assert fresh["C"] == pytest.approx(COARSE_CHECK["C"], rel=1e-8)
    assert abs(fresh["C"] - p.C) < COARSE_TOL


def test_mechanics_beats_the_energy_scaling_and_is_not_the_experiments():
    # the simulated C is a prediction, not a fit: it sits above the scaling's 2.14 and above
    # the experiments' 2.92 (which air drag and dissipation in real sheets would lower)
    p = predicted_prefactor()
    assert p.C - p.C_err > scaling_prefactor()
    assert abs(p.C - 2.92) > 10 * p.C_err
