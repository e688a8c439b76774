"""The ``foldvision`` command: the only place that parses arguments and sets up logging."""
from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

# The kernels' linear algebra is on matrices of a few dozen rows: BLAS threads only spin on
# them and, under --jobs N, contend with the other workers (`foldvision analyze
# sample_frames/sweep_pet_040um`: 3.6 s user CPU with OpenBLAS's default threads, 3.2 s with
# one, same output). OpenBLAS reads the variable when numpy first loads it, which in the command
# is below this line (this module imports no numerical library at its top); worker processes
# inherit it. A user's own setting wins. Set here, not in the package, so that a library user's
# process is left as they configured it.
for _blas_threads in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_blas_threads, "1")

log = logging.getLogger("foldvision")


def _cmd_theory(args: argparse.Namespace) -> int:
    from .theory.tables import PAPER, threshold_values, write_theory_tables

    values = threshold_values(args.n)
    labels = {
        "delta_minus": "delta_- / l   (flip: end force vanishes)",
        "b_minus": "b_- / l",
        "H_minus": "H_- / l",
        "delta_plus": "delta_+ / l   (end arrives flat)",
        "b_plus": "b_+ / l",
        "delta_star": "delta_* / l   (largest enclosed volume)",
        "V_star": "V_* / (l^2 w)",
        "mu_flip": "mu above which only the flip occurs",
        "delta_slip_mu_0.28": "delta_slip(mu = 0.28) / l",
        "fold_length_min": "sheet per fold, shortest / l",
        "fold_length_max": "sheet per fold, longest / l",
        "speed_prefactor": "unfolding speed scaling v / sqrt(g l)",
        "delta_limit_point": "largest gap on the family / l (not physical)",
        "b_max_family": "largest free length on the family / l",
    }
    print(f"{'quantity':48s} {'foldvision':>16s} {'paper':>7s}")
    for key, label in labels.items():
        paper = PAPER.get(key)
        print(f"{label:48s} {values[key]:16.10f} {'' if paper is None else f'{paper:7.2f}'}")
    if args.write:
        for p in write_theory_tables(args.write, n=args.n):
            print(f"wrote {p}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if args.what == "theory":
        from .bench.theory import main as bench_main
    elif args.what == "vision":
        from .bench.vision import main as bench_main
    elif args.what == "track":
        from .bench.track import main as bench_main
    elif args.what == "dynamics":
        from .bench.dynamics import main as bench_main
    else:  # pragma: no cover - argparse restricts the choices
        raise SystemExit(f"unknown benchmark {args.what!r}")
    if args.true_table and args.study is None:
        raise ValueError("--true-table is an option of 'bench vision --study N' only")
    if args.study is not None:
        if args.what != "vision":
            raise ValueError("--study is an option of 'bench vision' only")
        from .bench.vision_study import run_study
        run_study(out, args.study, seed=args.seed, true_table=args.true_table)
    elif args.scenes:
        if args.what != "vision":
            raise ValueError("--scenes is an option of 'bench vision' only")
        bench_main(out, scenes=args.scenes)
    else:
        bench_main(out)
    return 0


class _Bar:
    """A one-line progress bar on stderr (only on a terminal; otherwise log lines do)."""

    def __init__(self, stream=sys.stderr, width: int = 30):
        self.stream, self.width, self.shown = stream, width, -1

    def __call__(self, done: int, total: int) -> None:
        filled = self.width * done // max(total, 1)
        if filled == self.shown and done != total:
            return                       # redraw only when the bar grows
        self.shown = filled
        self.stream.write(f"\ranalyze [{'#' * filled}{'.' * (self.width - filled)}] "
                          f"{done}/{total} frames")
        if done == total:
            self.stream.write("\n")
        self.stream.flush()


def _cmd_analyze(args: argparse.Namespace) -> int:
    from .pipeline import plan_scene, read_frames, run_scene
    from .scene import load_scene

    scene = load_scene(args.scene)
    if args.plan:
        frames = read_frames(scene)
        timed = bool(scene.camera.fps or scene.camera.timestamps or frames.is_video)
        print(plan_scene(scene, overlays=args.overlays, n_frames=len(frames), timed=timed)
              .describe())
        return 0
    if args.out is None:
        raise ValueError("analyze needs --out DIR (the folder for the results), or --plan")
    bar = _Bar() if sys.stderr.isatty() else None
    plog = logging.getLogger("foldvision.pipeline")
    level = plog.level
    if bar is None and plog.getEffectiveLevel() > logging.INFO:
        plog.setLevel(logging.INFO)  # no terminal for a bar: the progress log lines report it
    try:
        result = run_scene(scene, args.out, jobs=args.jobs, overlays=args.overlays,
                           progress=bar, command=" ".join(["foldvision", *args.argv]))
    except OSError as exc:
        if isinstance(exc, FileNotFoundError):
            raise
        print(f"foldvision: error: could not write the results: {exc}", file=sys.stderr)
        return 1
    finally:
        plog.setLevel(level)
    frames = result.summary["frames"]
    counts = ", ".join(f"{n} {s}" for s, n in frames["by_status"].items())
    print(f"analyzed {frames['total']} frames ({counts}) -> {args.out}")
    return 0


class _ReportBar:
    """One line on stderr: scenes done, and the frames of the scene being analysed."""

    def __init__(self, stream=sys.stderr, width: int = 30):
        self.stream, self.width, self.text = stream, width, ""

    def _draw(self, text: str) -> None:
        self.stream.write("\r" + text.ljust(max(len(self.text), len(text))))
        self.text = text
        self.stream.flush()

    def scene(self, done: int, total: int, name: str) -> None:
        filled = self.width * done // max(total, 1)
        self.head = f"report [{'#' * filled}{'.' * (self.width - filled)}] {done}/{total} scenes"
        self._draw(f"{self.head}  {name if done < total else ''}")
        self.name = name

    def frames(self, done: int, total: int) -> None:
        self._draw(f"{self.head}  {self.name}: {done}/{total} frames")

    def close(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import build_report

    bar = _ReportBar() if sys.stderr.isatty() else None
    if bar is None:
        rlog = logging.getLogger("foldvision.report")
        if rlog.getEffectiveLevel() > logging.INFO:
            rlog.setLevel(logging.INFO)   # no terminal for a bar: one log line per scene
    bench = False if args.no_bench else (args.bench or None)
    result = build_report(args.scenes, args.out, force=args.force, jobs=args.jobs,
                          overlays=args.overlays, sweep_end=args.sweep_end, bench=bench,
                          command=" ".join(["foldvision", *args.argv]),
                          progress=bar and bar.scene, frame_progress=bar and bar.frames)
    if bar is not None:
        bar.close()
    for fit in result.data.fits.values():
        print(fit.describe(".4f"))
    for name, l in sorted(result.data.measured_l_eg.items()):
        if l.success:
            ci = f" [{l.ci_mm[0]:.4f}, {l.ci_mm[1]:.4f}]" if l.ci_mm else ""
            print(f"l_eg({name}) = {l.l_eg_mm:.4f} mm{ci} ({l.source})")
    for s in result.failed:
        print(f"failed: {s.name}: {s.reason}")
    print(f"report: {result.html}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    p = argparse.ArgumentParser(prog="foldvision", description=(
        "Measure soft folds of thin elastic sheets from side-view frames and hold them "
        "against the heavy-elastica theory."))
    p.add_argument("--version", action="version", version=f"foldvision {__version__}")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = p.add_subparsers(dest="command", required=True)

    t = sub.add_parser("theory", help="print the theory's thresholds beside the paper's values")
    t.add_argument("--write", metavar="DIR", type=Path,
                   help="also write fold_branch.csv and thresholds.json to DIR (e.g. theory/)")
    t.add_argument("--n", type=int, default=64, help="Chebyshev intervals (default 64)")
    t.set_defaults(func=_cmd_theory)

    from .synth.cli import add_parser as add_synth

    add_synth(sub)

    a = sub.add_parser("analyze", help="measure every frame of a scene", description=(
        "Measure every frame of a scene into DIR: measurements.csv (one row per frame, with "
        "its status), centerlines.csv, overlays/ and summary.json (written last: a folder "
        "without it holds no complete result)."))
    a.add_argument("scene", type=Path, help="scene folder (or its scene.toml)")
    a.add_argument("--out", type=Path, metavar="DIR", help="folder for the results")
    a.add_argument("--plan", action="store_true",
                   help="print the stages this scene needs, and why, then exit")
    a.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="worker processes (default 1; 0: every CPU)")
    a.add_argument("--overlays", type=int, default=4, metavar="K",
                   help="QA overlays to draw (default 4; 0: none)")
    a.set_defaults(func=_cmd_analyze)

    r = sub.add_parser("report", help="analyze many scenes, fit mu and C, write report.html",
                       description=(
        "Gather every scene (folders with a scene.toml, found recursively), run analyze where "
        "results are missing or stale, fit mu, the speed prefactor and l_eg, and write DIR/"
        "report.html (self-contained) with figures as PNG + CSV."))
    r.add_argument("scenes", nargs="+", type=Path, help="scene folders or folders of scenes")
    r.add_argument("--out", type=Path, required=True, metavar="DIR", help="report folder")
    r.add_argument("--force", action="store_true", help="analyze every scene again")
    r.add_argument("--jobs", type=int, default=1, metavar="N", help="worker processes per scene")
    r.add_argument("--overlays", type=int, default=4, metavar="K", help="QA overlays per scene")
    r.add_argument("--sweep-end", choices=["slip", "stable"], default="slip",
                   help="a sweep whose last frame is stable, with nothing after it: 'slip' "
                        "(default; filming stopped because the next step slipped, so its gap "
                        "measures the threshold) or 'stable' (it just stopped: a lower bound "
                        "on mu only)")
    r.add_argument("--bench", nargs="+", type=Path, metavar="CSV_OR_DIR",
                   help="benchmark tables, or the folders the benches wrote them to (`bench "
                        "vision/track/dynamics/theory --out DIR`), for the error-vs-time "
                        "figure, one panel per bench; the fold thresholds are benchmarked "
                        "inline unless a bench_theory.csv is given")
    r.add_argument("--no-bench", action="store_true", help="no error-vs-time plot")
    r.set_defaults(func=_cmd_report)

    b = sub.add_parser("bench", help="error against run time benchmarks")
    b.add_argument("what", choices=["theory", "vision", "track", "dynamics"], help="which benchmark")
    b.add_argument("--out", default="bench_out", help="folder for the table and plot")
    b.add_argument("--scenes", nargs="+", type=Path, metavar="SCENE",
                   help="vision: fold scenes with truth.csv to use instead of the rendered "
                        "range cases (e.g. sample_frames/sweep_pet_*)")
    b.add_argument("--study", type=int, metavar="N",
                   help="vision: a seeded random study of N frames drawn across the issue's range "
                        "instead (thickness, polarity, tilt, noise, blur, fibres, gap, l_eg)")
    b.add_argument("--seed", type=int, default=0, help="vision --study: the study's seed")
    b.add_argument("--true-table", action="store_true",
                   help="vision --study: measure on the renderer's table line, not find_table's "
                        "(what is left is the contacts' error)")
    b.set_defaults(func=_cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    raw = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(raw)
    args.argv = raw
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command == "synth":
            return int(args.func(args, args.argv) or 0)
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f"foldvision: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
