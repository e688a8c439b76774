"""Reference tables of the theory: ``theory/fold_branch.csv`` and ``theory/thresholds.json``.

The branch table samples the fold family at fixed end angles (every degree from the pulling
side to the free-length turning point) with the thresholds inserted in order, so that a
regenerated table can be compared row by row with the committed one (a test does). The end
angle is monotone along the family, so this ordering is the branch's own order.
"""
from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from .. import __version__
from .fold import DEFAULT_N, FoldSolution
from .speed import scaling_prefactor
from .thresholds import (_FamilyWalker, _seed, all_thresholds, flat_end, fold_length_range,
                         free_length_maximum, gap_limit, mu_flip_only, slip)

BRANCH_FIELDS = ("label", "end_angle_deg", "b", "delta", "H", "area", "n_x", "n_y_end",
                 "friction_ratio", "regime")

#: values printed in the paper, keyed like thresholds.json (lengths in l_eg)
PAPER = {
    "delta_minus": 1.21, "b_minus": 3.57, "H_minus": 0.93, "delta_plus": 2.48,
    "b_plus": 4.68, "delta_star": 2.02, "V_star": 1.51, "mu_flip": 0.39,
    "delta_slip_mu_0.28": 1.61, "fold_length_min": 4.8, "fold_length_max": 7.2,
    "speed_prefactor": 2.14,
}


def threshold_values(n: int = DEFAULT_N) -> dict[str, float]:
    """The thresholds as a flat dict keyed like :data:`PAPER` (plus a few more)."""
    t = all_thresholds(n)
    lo, hi = fold_length_range(n)
    return {
        "delta_minus": t["flip"].delta, "b_minus": t["flip"].b, "H_minus": t["flip"].H,
        "area_minus": t["flip"].area, "end_angle_minus_deg": float(np.degrees(t["flip"].end_angle)),
        "delta_plus": t["flat_end"].delta, "b_plus": t["flat_end"].b, "H_plus": t["flat_end"].H,
        "delta_star": t["area_maximum"].delta, "b_star": t["area_maximum"].b,
        "V_star": t["area_maximum"].area,
        "mu_flip": mu_flip_only(n), "delta_slip_mu_0.28": t["slip_mu_0.28"].delta,
        "b_slip_mu_0.28": t["slip_mu_0.28"].b,
        "fold_length_min": lo, "fold_length_max": hi,
        "delta_limit_point": gap_limit(n).delta, "b_limit_point": gap_limit(n).b,
        "b_max_family": free_length_maximum(n).b,
        "speed_prefactor": scaling_prefactor(n),
    }


def _row(label: str, sol: FoldSolution) -> dict:
    return {"label": label, "end_angle_deg": float(np.degrees(sol.end_angle)), "b": sol.b,
            "delta": sol.delta - sol.dead_length, "H": sol.H, "area": sol.area,
            "n_x": sol.n_x, "n_y_end": sol.n_y_end, "friction_ratio": sol.friction_ratio,
            "regime": sol.regime}


def branch_rows(n: int = DEFAULT_N, step_deg: float = 1.0) -> list[dict]:
    """The family every ``step_deg`` of end angle, thresholds inserted, in branch order."""
    top = free_length_maximum(n)
    angles = np.arange(261.0, np.degrees(top.end_angle), -step_deg)
    rows = []
    walk = _FamilyWalker(n, np.array(_seed(n)))
    up = [a for a in angles if np.radians(a) > walk.u[n]][::-1]
    down = [a for a in angles if np.radians(a) <= walk.u[n]]
    for path, store in ((up, []), (down, [])):
        walk = _FamilyWalker(n, np.array(_seed(n)))
        for a in path:
            if not walk.move_to(np.radians(a)):
                raise RuntimeError(f"branch table: {walk.message}")
            store.append(_row("", walk.solution()))
        rows.extend(store[::-1] if path is up else store)
    named = dict(all_thresholds(n))
    named["free_length_maximum"] = top
    for name, th in named.items():
        rows.append(_row(name, th.solution))
    rows.sort(key=lambda r: -r["end_angle_deg"])
    return rows


def _fmt(v) -> str:
    return f"{v:.12g}" if isinstance(v, float) else str(v)


def render_branch_csv(n: int = DEFAULT_N) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=BRANCH_FIELDS, lineterminator="\n")
    w.writeheader()
    for r in branch_rows(n):
        w.writerow({k: _fmt(v) for k, v in r.items()})
    return buf.getvalue()


def render_thresholds_json(n: int = DEFAULT_N) -> str:
    values = threshold_values(n)
    doc = {
        "units": "lengths in l_eg, area in l_eg^2 (V = area * w), angles in degrees",
        "method": f"Chebyshev collocation, {n} intervals, Newton with analytic Jacobian",
        "foldvision_version": __version__,
        "values": {k: float(f"{v:.12g}") for k, v in values.items()},
        "paper": PAPER,
    }
    return json.dumps(doc, indent=2) + "\n"


def atomic_write_text(path: Path, text: str) -> None:
    """Write, then rename: a reader never sees half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_theory_tables(out_dir, n: int = DEFAULT_N) -> list[Path]:
    out = Path(out_dir)
    paths = [out / "fold_branch.csv", out / "thresholds.json"]
    atomic_write_text(paths[0], render_branch_csv(n))
    atomic_write_text(paths[1], render_thresholds_json(n))
    return paths
