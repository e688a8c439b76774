"""Error of the peak tip speed against run time: foldvision.dynamics versus PyElastica
(``foldvision bench dynamics``).

The problem: the reference fold of :mod:`foldvision.dynamics.study` (0.005 l_eg below the
flip gap, lower layer 2 l_eg) released on a frictionless table (mu = 0: PyElastica's plane
friction is an anisotropic snake-locomotion law, not Coulomb's, so only the frictionless
problem is the same problem in both codes), run until the tip strikes the table.
C = v* / sqrt(g l_eg).

Reference C: foldvision at 128 segments on the free part and dt = 1e-3 (its convergence
at mu = 0: 3.2749, 3.3320, 3.3595, 3.3553 at 16, 32, 64, 128 segments; the PyElastica rows
converge towards the same number, which is the cross-check). Error = |C - C_ref|. Times are CPU seconds
(``time.process_time``, one thread) of the time stepping alone for both codes: the initial
sheet (the theory's fold, one BVP solve, the same for both) is built outside the timing,
and PyElastica's numba compilation is excluded (warmed up first).

Ratio at equal accuracy, for each PyElastica row (error e): foldvision's time at error e
read off its error-time curve, that is the lower envelope (Pareto front) of its rows,
interpolated linearly in log(error)-log(time) between the two front rows that bracket e
(``ratio``); and, more conservative, the time of the cheapest foldvision row at least as
accurate (``ratio_cheapest``). An e above foldvision's cheapest row takes that row's time
(a lower bound on the ratio); an e below its most accurate row gives no ratio.

PyElastica is an optional extra (``pip install 'foldvision[bench]'``); without it the
benchmark prints so and reports foldvision's rows only.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from ..dynamics import simulate_unfolding
from ..dynamics.rod import fold_for_gap, sheet_from_fold
from ..dynamics.study import reference_delta
from ..io.atomic import atomic_open, write_csv_atomic, write_json_atomic
from . import _pyelastica

PROBLEM = {"delta": reference_delta(), "mu": 0.0, "lower_length": 2.0, "t_max": 40.0}
OURS = ((16, 1e-2), (32, 1.6e-2), (32, 8e-3), (48, 1.2e-2), (48, 8e-3), (64, 1.6e-2),
        (64, 1.2e-2), (64, 8e-3), (96, 8e-3), (96, 4e-3), (64, 2e-3))
REFERENCE = (128, 1e-3)
#: (segments on the free part, rod radius); dt = 0.2 r^2 (see _pyelastica)
PYELASTICA = ((16, 0.02), (32, 0.02), (32, 0.01), (64, 0.01))
TARGET_RATIO = 20.0


def ours(n_free: int, dt: float) -> dict:
    rod = sheet_from_fold(fold_for_gap(PROBLEM["delta"]), n_free=n_free,
                          lower_length=PROBLEM["lower_length"])
    r = simulate_unfolding(n_free=n_free, dt=dt, rod=rod, **PROBLEM)
    return {"solver": "foldvision", "n_free": n_free, "n_segments": r.n_segments, "dt": dt,
            "radius": 0.0, "status": r.status, "C": r.peak_speed, "peak_time": r.peak_time,
            "impact_time": r.impact_time, "cpu_s": r.cpu_time}


def pyelastica(n_free: int, radius: float) -> dict:
    rod = sheet_from_fold(fold_for_gap(PROBLEM["delta"]), n_free=n_free,
                          lower_length=PROBLEM["lower_length"])
    r = _pyelastica.simulate(rod.x0, radius=radius, t_max=PROBLEM["t_max"])
    return {"solver": "pyelastica", "n_free": n_free, "n_segments": rod.n_segments,
            "dt": r["dt"], "radius": radius, "status": r["status"], "C": r["C"],
            "peak_time": r.get("peak_time", np.nan), "impact_time": r.get("impact_time", np.nan),
            "cpu_s": r["cpu_s"]}


def pareto_front(cpu_s, error) -> tuple[np.ndarray, np.ndarray]:
    """The runs no other run beats in both time and error, by increasing time."""
    order = np.lexsort((np.asarray(error, float), np.asarray(cpu_s, float)))
    t, e = np.asarray(cpu_s, float)[order], np.asarray(error, float)[order]
    keep = e < np.minimum.accumulate(np.concatenate([[np.inf], e[:-1]]))
    return t[keep], e[keep]


def time_at_error(front_t: np.ndarray, front_e: np.ndarray, error: float) -> float:
    """Time to reach ``error`` on the front, log-log interpolated (see the module)."""
    if not front_t.size or error < front_e[-1]:
        return float("nan")                     # more accurate than any run: no claim
    if error >= front_e[0]:
        return float(front_t[0])                # the cheapest run is already that accurate
    k = int(np.flatnonzero(front_e > error)[-1])    # front_e[k] > error >= front_e[k + 1]
    le, lt = np.log(front_e[k: k + 2]), np.log(front_t[k: k + 2])
    return float(np.exp(lt[0] + (np.log(error) - le[0]) * (lt[1] - lt[0]) / (le[1] - le[0])))


def ratios(table: pd.DataFrame) -> pd.DataFrame:
    ok = table[table.status == 0]              # a run that never struck the table has no v*
    mine = ok[ok.solver == "foldvision"]
    front = pareto_front(mine.cpu_s, mine.error)
    rows = []
    for _, p in ok[ok.solver == "pyelastica"].iterrows():
        good = mine[mine.error <= p.error]
        best = good.loc[good.cpu_s.idxmin()] if len(good) else None
        t_at = time_at_error(*front, p.error)
        rows.append({"pyelastica_n_free": p.n_free, "radius": p.radius, "error": p.error,
                     "pyelastica_cpu_s": p.cpu_s, "foldvision_cpu_s_at_error": t_at,
                     "ratio": p.cpu_s / t_at,
                     "foldvision_n_free": None if best is None else best["n_free"],
                     "foldvision_dt": None if best is None else best["dt"],
                     "foldvision_cpu_s": None if best is None else best["cpu_s"],
                     "ratio_cheapest": np.nan if best is None else p.cpu_s / best["cpu_s"]})
    return pd.DataFrame(rows)


def main(out_dir) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ref = ours(*REFERENCE)
    rows = [ours(n, dt) for n, dt in OURS]
    have = _pyelastica.available()
    if have:
        _pyelastica.warm_up()
        rows += [pyelastica(n, r) for n, r in PYELASTICA]
    else:
        print("PyElastica is not installed (pip install 'foldvision[bench]'): "
              "foldvision's rows only, no comparison")
    table = pd.DataFrame(rows)
    table["error"] = (table.C - ref["C"]).abs()
    write_csv_atomic(out / "dynamics_bench.csv", table, index=False)
    summary = {"problem": PROBLEM, "reference": ref, "pyelastica": have}
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(f"reference C = {ref['C']:.5f} (foldvision, n_free = {REFERENCE[0]}, "
              f"dt = {REFERENCE[1]}, {ref['cpu_s']:.1f} s CPU)")
        print(table[["solver", "n_free", "n_segments", "dt", "radius", "status", "C", "error",
                     "cpu_s"]].to_string(index=False))
        if have:
            rt = ratios(table)
            print(rt.to_string(index=False))
            summary["ratios"] = rt.to_dict(orient="records")
            best = rt.loc[rt.error.idxmin()]
            print(f"at PyElastica's best accuracy (|dC| = {best.error:.2e}): foldvision "
                  f"{best.ratio:.1f}x faster on its error-time curve, {best.ratio_cheapest:.1f}x "
                  f"against its cheapest run as accurate (target >= {TARGET_RATIO:.0f}x)")
    write_json_atomic(out / "dynamics_bench.json", summary)
    _plot(table, out / "dynamics_bench.png")
    return 0


def _plot(table: pd.DataFrame, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for solver, g in table.groupby("solver"):
        ax.loglog(g.cpu_s, g.error.clip(lower=1e-6), "o-", label=solver)
    ax.set_xlabel("CPU time (s)")
    ax.set_ylabel("|C - C_ref|")
    ax.legend()
    fig.tight_layout()
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)
