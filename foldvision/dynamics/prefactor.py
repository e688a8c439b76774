"""The predicted speed prefactor C = v* / sqrt(g l_eg), recorded from the convergence study.

Recorded, not recomputed, so that a report can print it in no time. Where it comes from:
``python -m foldvision.dynamics.study --part convergence`` (CPU ~37 s; rerun after the
stepper's contact impulses were eliminated from its banded system: every row below
reproduced to the digits shown, the first version took ~100 s). The reference
problem: the fold 0.005 l_eg below the flip gap (closer changes C by < 1e-4: the motion
follows the flip's unstable manifold), Coulomb friction mu = 0.3 on the table and the lower
layer, 2 l_eg of lower layer behind the lift-off point, no air drag.

The study's rows (n_free segments on the free part, dt, C):

    n_free  dt      C
    32      2e-3    3.41018
    64      2e-3    3.38630
    128     2e-3    3.38993
    256     2e-3    3.38788   <- C
    128     4e-3    3.38993
    128     1e-3    3.38866

C_err is the change of C from halving h at the finest level (0.0021) plus the change from
halving dt at 128 (0.0013). The convergence is not monotone (the peak sits on a small ripple
of flexural waves), so no Richardson extrapolation.

``tests/test_dynamics_prefactor.py`` reruns the coarse row below and checks it reproduces,
and that it lies within COARSE_TOL of C.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Prefactor:
    C: float             # v* / sqrt(g l_eg), the peak tip speed
    C_err: float         # numerical error bar from the convergence study
    n_segments: int      # segments on the free part at the finest level
    dt: float            # time step there, in sqrt(l_eg / g)
    method: str
    source: str
    gap_below_flip: float
    mu: float
    lower_length: float

    def as_dict(self) -> dict:
        return asdict(self)


_PREFACTOR = Prefactor(
    C=3.38788, C_err=0.0034, n_segments=256, dt=2e-3,
    method="constrained midpoint-rule variational integrator (SHAKE), exact inextensibility, "
           "position-level inelastic contact, regularised Coulomb friction",
    source="python -m foldvision.dynamics.study --part convergence",
    gap_below_flip=0.005, mu=0.3, lower_length=2.0)

#: the coarse check: (n_free, dt) -> C as recorded, and how far a coarse run may sit from C
COARSE_CHECK = {"n_free": 16, "dt": 1e-2, "C": 3.396438155901467}
COARSE_TOL = 0.03


def predicted_prefactor() -> Prefactor:
    """C = v* / sqrt(g l_eg) predicted by the simulation, with its numerical error bar."""
    return _PREFACTOR
