"""The convergence study behind :func:`foldvision.dynamics.predicted_prefactor`, and the
dependence of C on the initial gap and on friction.

Run ``python -m foldvision.dynamics.study`` (add ``--quick`` for a coarse pass); it prints
one line per run (JSON) and a summary. CPU times are ``time.process_time`` with one thread.
"""
from __future__ import annotations

import argparse
import json
import os


from ..theory import flip
from .unfold import simulate_unfolding

#: the reference problem: just past the flip, mu = 0.3 (the paper's 0.28 +- 0.04 rounded),
#: a lower layer of 2 l_eg behind the lift-off point
REFERENCE = {"gap_below_flip": 0.005, "mu": 0.3, "lower_length": 2.0}


def reference_delta() -> float:
    return flip().delta - REFERENCE["gap_below_flip"]


def run(**kw) -> dict:
    base = {"delta": reference_delta(), "mu": REFERENCE["mu"],
            "lower_length": REFERENCE["lower_length"], "t_max": 60.0}
    base.update(kw)
    r = simulate_unfolding(**base)
    row = {k: base[k] for k in ("delta", "mu", "lower_length")}
    row.update(n_segments=r.n_segments, dt=r.dt, status=r.status, C=r.peak_speed,
               peak_time=r.peak_time, impact_time=r.impact_time, impact_x=r.impact_x,
               cpu_s=r.cpu_time, max_constraint_error=r.max_constraint_error,
               energy_loss=float(r.energy[0] - r.energy[-1]) if r.energy.size else float("nan"))
    row["n_free"] = kw.get("n_free", 64)
    return row


def convergence(resolutions) -> list[dict]:
    return [run(n_free=n, dt=dt) for n, dt in resolutions]


def estimate(rows: list[dict]) -> tuple[float, float]:
    """C from the finest run, its error bar from the spread over the finest refinements.

    The error bar is the largest change of C between the finest run and its neighbours in
    either direction (one halving of h, one halving of dt): the convergence is not
    monotone (the peak sits on a small ripple of flexural waves), so no Richardson step.
    """
    finest = max(rows, key=lambda r: (r["n_free"], -r["dt"]))
    others = [r for r in rows if r is not finest and
              ((r["n_free"] == finest["n_free"]) or (r["dt"] == finest["dt"] and
                                                      r["n_free"] >= finest["n_free"] // 2))]
    err = max(abs(r["C"] - finest["C"]) for r in others)
    return finest["C"], err


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m foldvision.dynamics.study")
    ap.add_argument("--quick", action="store_true", help="coarse resolutions only")
    ap.add_argument("--part", choices=("convergence", "gap", "mu", "all"), default="all")
    a = ap.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    n_ref, dt_ref = (32, 4e-3) if a.quick else (128, 2e-3)
    if a.part in ("convergence", "all"):
        res = ([(16, 4e-3), (32, 4e-3), (32, 2e-3)] if a.quick else
               [(32, 2e-3), (64, 2e-3), (128, 2e-3), (256, 2e-3), (128, 4e-3), (128, 1e-3)])
        rows = convergence(res)
        for r in rows:
            print(json.dumps(r), flush=True)
        C, err = estimate(rows)
        print(f"C = {C:.4f} +- {err:.4f}", flush=True)
    if a.part in ("gap", "all"):
        for g in (0.001, 0.005, 0.02, 0.06, 0.11, 0.21):
            print(json.dumps({"part": "gap", "gap_below_flip": g,
                              **run(delta=flip().delta - g, n_free=n_ref // 2, dt=dt_ref)}), flush=True)
    if a.part in ("mu", "all"):
        for mu in (0.0, 0.1, 0.28, 0.5, 1.0):
            print(json.dumps({"part": "mu", **run(mu=mu, n_free=n_ref // 2, dt=dt_ref)}), flush=True)
        for L in (1.5, 3.0):
            print(json.dumps({"part": "lower_length", **run(lower_length=L, n_free=n_ref // 2,
                                                           dt=dt_ref)}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
