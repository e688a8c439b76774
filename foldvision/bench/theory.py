"""Accuracy against run time for the fold thresholds: spectral Newton versus solve_bvp.

Rows: the spectral method (:mod:`foldvision.theory.thresholds`) at several Chebyshev
resolutions n, and the solve_bvp baseline (:mod:`foldvision.theory._bvp_reference`, natural-
parameter continuation in beta from a crude guess, exact Jacobians) at several tolerances.
For each: the relative error of every threshold against a high-accuracy reference (spectral
n = 128, cross-validated by solve_bvp at its tightest tolerance), their maximum, and the
wall time to compute all of them from scratch in a fresh state.

"Fresh" clears every lru_cache of the solves (thresholds, seed, anchors, branch) before each
repeat. The Chebyshev matrices (``cheb_grid``) and the constant Jacobian template are kept
warm: they depend on n only, like compiled code; the time to build them is reported in its
own column (``setup_s``). Times are the best of several ``time.perf_counter`` repeats on one
BLAS thread (threadpoolctl if installed, else the OpenBLAS library is told directly).
"""
from __future__ import annotations

import ctypes
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from foldvision.theory import _bvp_reference as bvp
from foldvision.theory import _collocation, branch, fold, thresholds
from foldvision.theory._chebyshev import cheb_grid

#: thresholds compared, in l_eg units (mu_flip dimensionless); the gap limit is included
#: although not a physical state, because all_thresholds computes it and it is the hardest
THRESHOLDS = ("delta_-", "b_-", "H_-", "delta_+", "b_+", "delta_*", "V_*", "mu_flip",
              "delta_slip(0.28)", "delta_limit")
SPECTRAL_N = (16, 24, 32, 40, 48, 64, 96)
BVP_TOLS = (1e-4, 1e-5, 1e-6, 3e-7, 1e-7, 1e-8, 1e-9, 1e-10)
REFERENCE_N = 128
TARGET_ERR, TARGET_TIME, TARGET_RATIO = 1e-8, 0.050, 5.0


def _single_thread() -> str:
    """Limit BLAS to one thread for the rest of the process; return what was done.

    threadpoolctl when installed; otherwise the OpenBLAS libraries already loaded (numpy's
    and scipy's wheels each bundle one) are told directly, which is what threadpoolctl does.
    Environment variables would be too late here: numpy is imported before main() runs.
    """
    try:
        from threadpoolctl import threadpool_limits
        threadpool_limits(1)
        return "threadpoolctl.threadpool_limits(1)"
    except ImportError:
        pass
    done = []
    try:
        with open("/proc/self/maps") as maps:
            libs = sorted({line.split()[-1] for line in maps if "openblas" in line.lower()
                           and line.split()[-1].endswith(".so")})
    except OSError:
        libs = []
    for path in libs:
        lib = ctypes.CDLL(path)
        for name in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                     "openblas_set_num_threads64_", "openblas_set_num_threads"):
            if hasattr(lib, name):
                getattr(lib, name)(1)
                done.append(f"{Path(path).name}:{name}(1)")
                break
    env = ", ".join(f"{v}={os.environ.get(v)}" for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"))
    return ("; ".join(done) or "no BLAS library found to limit") + f" [{env}]"


def _fresh_state() -> None:
    """Forget every solved fold, keep the matrices of the method."""
    for f in (thresholds.flip, thresholds.flat_end, thresholds.area_maximum,
              thresholds.gap_limit, thresholds.free_length_maximum, thresholds.family_anchors,
              fold._seed, branch.coarse_branch):
        f.cache_clear()


def spectral_values(n: int) -> tuple[dict, bool]:
    """All thresholds by the spectral method at resolution n, and whether all succeeded."""
    th = thresholds.all_thresholds(n)
    fl, plus, amax, glim, sl = (th[k] for k in ("flip", "flat_end", "area_maximum",
                                                "gap_limit", "slip_mu_0.28"))
    vals = {"delta_-": fl.delta, "b_-": fl.b, "H_-": fl.H, "delta_+": plus.delta,
            "b_+": plus.b, "delta_*": amax.delta, "V_*": amax.area,
            "mu_flip": thresholds.mu_flip_only(n), "delta_slip(0.28)": sl.delta,
            "delta_limit": glim.delta}
    return vals, all(t.success for t in th.values())


def bvp_values(tol: float) -> tuple[dict, bool, int]:
    """All thresholds by solve_bvp from scratch at ``tol``; success; largest mesh."""
    th = bvp.bvp_thresholds(tol, mus=(0.28,))
    fl, plus, amax = th["flip"], th["flat_end"], th["area_maximum"]
    vals = {"delta_-": fl["delta"], "b_-": fl["b"], "H_-": fl["H"], "delta_+": plus["delta"],
            "b_+": plus["b"], "delta_*": amax["delta"], "V_*": amax["area"],
            "mu_flip": fl["friction_ratio"], "delta_slip(0.28)": th["slip_mu_0.28"]["delta"],
            "delta_limit": th["gap_limit"]["delta"]}
    return vals, all(t["success"] for t in th.values()), max(t["n_nodes"] for t in th.values())


def _best_time(run, repeats: int, budget: float) -> tuple[float, int, object]:
    """Best wall time of ``run()`` over ``repeats`` (fewer once ``budget`` s are spent)."""
    best, spent, out, done = np.inf, 0.0, None, 0
    while done < repeats and (done == 0 or spent < budget):
        t0 = time.perf_counter()
        out = run()
        dt = time.perf_counter() - t0
        best, spent, done = min(best, dt), spent + dt, done + 1
    return best, done, out


def _setup_time(n: int, repeats: int) -> float:
    """Time to build the Chebyshev matrices and Jacobian template for n (left warm)."""
    best = np.inf
    for _ in range(repeats):
        cheb_grid.cache_clear()
        _collocation._jacobian_template.cache_clear()
        t0 = time.perf_counter()
        cheb_grid(n)
        _collocation._jacobian_template(n)
        best = min(best, time.perf_counter() - t0)
    return best


def run_theory_bench(spectral_n=SPECTRAL_N, bvp_tols=BVP_TOLS, *, repeats: int = 7,
                     bvp_repeats: int = 3, budget: float = 10.0,
                     reference_n: int = REFERENCE_N) -> pd.DataFrame:
    """One row per method and setting: per-threshold relative errors, max error, time.

    ``df.attrs`` holds the reference values, the reference's agreement with the tightest
    solve_bvp run, and the thread settings.
    """
    threads = _single_thread()
    _fresh_state()
    reference, ref_ok = spectral_values(reference_n)
    if not ref_ok:
        raise RuntimeError(f"the n = {reference_n} spectral reference did not converge")
    rows = []

    def row(method, setting, label, vals, ok, t_best, reps, setup, nodes):
        err = {f"err {k}": abs(vals[k] - reference[k]) / abs(reference[k]) for k in THRESHOLDS}
        rows.append({"method": method, "setting": setting, "label": label, "time_s": t_best,
                     "repeats": reps, "setup_s": setup, "max_rel_err": max(err.values()),
                     "all_success": ok, "size": nodes, **err})

    for n in spectral_n:
        setup = _setup_time(n, repeats)           # leaves cheb_grid(n) and the template warm

        def run(n=n):
            _fresh_state()
            return spectral_values(n)
        t_best, reps, (vals, ok) = _best_time(run, repeats, budget)
        row("spectral", n, f"n={n}", vals, ok, t_best, reps, setup, n + 1)
    for tol in bvp_tols:
        t_best, reps, (vals, ok, nodes) = _best_time(lambda tol=tol: bvp_values(tol),
                                                     bvp_repeats, budget)
        row("solve_bvp", tol, f"tol={tol:g}", vals, ok, t_best, reps, 0.0, nodes)
    df = pd.DataFrame(rows)
    tight = df[df.method == "solve_bvp"].sort_values("setting").iloc[0]
    df.attrs.update(reference=reference, reference_n=reference_n, threads=threads,
                    reference_agreement=float(tight["max_rel_err"]),
                    reference_check=str(tight["label"]))
    return df


def headline(df: pd.DataFrame, *, require_success: bool = False) -> dict:
    """Fastest setting of each method within TARGET_ERR on every threshold, and the ratio.

    ``require_success`` also asks that every threshold passed the solver's own checks (the
    spectral one rejects n <= 48 on its Chebyshev tail test even where the answer is good).
    """
    def fastest(method):
        ok = df[(df.method == method) & (df.max_rel_err <= TARGET_ERR)]
        if require_success:
            ok = ok[ok.all_success]
        return None if ok.empty else ok.loc[ok.time_s.idxmin()]
    spec, ref = fastest("spectral"), fastest("solve_bvp")
    out = {"spectral": None if spec is None else spec.label,
           "spectral_time_s": np.nan if spec is None else float(spec.time_s),
           "solve_bvp": None if ref is None else ref.label,
           "solve_bvp_time_s": np.nan if ref is None else float(ref.time_s)}
    out["ratio"] = out["solve_bvp_time_s"] / out["spectral_time_s"]
    out["meets_target"] = bool(out["spectral_time_s"] < TARGET_TIME
                               and out["ratio"] >= TARGET_RATIO)
    return out


def plot(df: pd.DataFrame, path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.8))
    for method, marker in (("spectral", "o"), ("solve_bvp", "s")):
        d = df[df.method == method].sort_values("time_s")
        err = np.maximum(d.max_rel_err.to_numpy(), 1e-16)   # an exact hit would be log(0)
        ax.loglog(d.time_s * 1e3, err, marker=marker, label=method)
        for t, e, lab in zip(d.time_s * 1e3, err, d.label):
            ax.annotate(lab, (t, e), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.axhline(TARGET_ERR, color="grey", lw=0.8, ls="--")
    ax.axvline(TARGET_TIME * 1e3, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("wall time for all thresholds from scratch [ms] (best of repeats, 1 thread)")
    ax.set_ylabel("max relative error over the thresholds")
    ax.set_title("Fold thresholds: error vs time "
                 f"(reference: spectral n = {df.attrs['reference_n']})")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(out_dir=".") -> pd.DataFrame:
    """Run the benchmark, print the table and headline, write bench_theory.csv / .png."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    df = run_theory_bench()
    cols = ["label", "time_s", "setup_s", "repeats", "max_rel_err", "all_success", "size"]
    with pd.option_context("display.width", 200, "display.max_columns", 40):
        print(df[cols].to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        print("\nper-threshold relative errors:")
        print(df[["label"] + [f"err {k}" for k in THRESHOLDS]].to_string(
            index=False, float_format=lambda v: f"{v:.1e}"))
    df.to_csv(out / "bench_theory.csv", index=False)
    plot(df, out / "bench_theory.png")
    print(f"\nthreads: {df.attrs['threads']}")
    print(f"reference: spectral n = {df.attrs['reference_n']}; agreement with solve_bvp "
          f"{df.attrs['reference_check']}: max relative difference "
          f"{df.attrs['reference_agreement']:.1e}")
    for strict, what in ((False, "within"), (True, "within, and passing its own checks,")):
        h = headline(df, require_success=strict)
        print(f"headline: fastest spectral setting {what} {TARGET_ERR:g} on every threshold: "
              f"{h['spectral']} in {h['spectral_time_s'] * 1e3:.1f} ms; fastest solve_bvp: "
              f"{h['solve_bvp']} in {h['solve_bvp_time_s'] * 1e3:.1f} ms; ratio {h['ratio']:.1f}x "
              f"(target < {TARGET_TIME * 1e3:.0f} ms and >= {TARGET_RATIO:g}x: "
              f"{'met' if h['meets_target'] else 'NOT met'})")
    return df


if __name__ == "__main__":  # pragma: no cover
    import sys
    main(sys.argv[1] if len(sys.argv) > 1 else ".")
