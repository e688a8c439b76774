"""The table fit alone against the truth, on the vision study's draws
(``python -m foldvision.bench.table_study --n 200 --seed 0 --out DIR``).

The study (:mod:`foldvision.bench.vision_study`) measures H, b and delta; where they fail it
cannot say whether the lower layer's line was wrong or the contacts were. Here only
:func:`foldvision.segment.find_table` runs, on the same frames (same N and seed, same
draws), and each frame's line is compared with the renderer's: the offset of the line
(px, positive = below the truth) at the middle of the columns the fit used, the thickness
read against the true one, and a cause for each miss:

- ``beside_fold``: the fit's columns lie past the lift-off, on the bare table beside the
  fold, and the line is about a thickness off (the table's edge fitted as the layer);
- ``thickness_collapsed`` / ``thickness_over``: the layer read under a fifth of its
  thickness, or over 1.5 times it plus 0.3 px (the sub-blur trade of thickness for grey);
- ``line_off``: the line more than 0.3 px off for another reason;
- ``no_table``: no line (the status says why).

CPU time per frame (``time.process_time``, one thread) beside it, and the error of the
coarse edge vote's angle that seeds the fit (``coarse_angle_err_deg``). The report gives the
thickness read against the true one by true thickness (:func:`thickness_by_bin`).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..io.atomic import write_csv_atomic
from ..segment import _coarse_line, find_table
from .vision_study import draw_case, render_case

#: a line further than this from the truth is a miss (px)
LINE_TOL_PX = 0.3


def classify(row: dict) -> str:
    """The cause of a table fit's miss, or ``ok`` (see the module docstring)."""
    if not str(row.get("status", "")).startswith("ok"):
        return "no_table"
    t, t_read, off = row["thickness_px"], row["thickness_read_px"], row["line_off_px"]
    first, last, lift = row["first_column"], row["last_column"], row["liftoff_x_px"]
    tip = row["tip_x_px"]
    # the layer runs from a frame edge to the lift-off on the tip's side; columns used
    # mostly on the other side of the lift-off are the bare table
    if tip < lift:
        beyond = max(0.0, last - max(first, lift)) / max(last - first, 1.0)
    else:
        beyond = max(0.0, min(last, lift) - first) / max(last - first, 1.0)
    if beyond > 0.5 and abs(off) > min(LINE_TOL_PX, 0.5 * t):
        return "beside_fold"
    if t_read < 0.2 * t:
        return "thickness_collapsed"
    if t_read > 1.5 * t + 0.3:
        return "thickness_over"
    if abs(off) > LINE_TOL_PX:
        return "line_off"
    return "ok"


def table_frame(case: dict, frame: dict) -> dict:
    """find_table on one rendered frame, against its truth."""
    truth = frame["truth"]
    t0 = time.process_time()
    table, msg = find_table(frame["gray"])
    cpu_ms = 1e3 * (time.process_time() - t0)
    coarse_deg = _coarse_line(frame["gray"], 8.0)[0]       # find_table's default max tilt
    row = {**case, "status": msg, "table_cpu_ms": cpu_ms,
           "coarse_angle_err_deg": coarse_deg - np.degrees(np.arctan(truth.table_slope)),
           "liftoff_x_px": float(truth.liftoff_x_px), "tip_x_px": float(truth.tip_x_px)}
    if table is not None:
        x = 0.5 * (table.layer_columns[0] + table.layer_columns[1])
        true_row = truth.table_row_at_col0_px + truth.table_slope * x
        row.update(line_off_px=table.row0 + table.slope * x - true_row,
                   slope_err=table.slope - truth.table_slope,
                   thickness_read_px=table.thickness_px,
                   first_column=table.layer_columns[0], last_column=table.layer_columns[1])
    row["cause"] = classify(row)
    return row


#: true-thickness bins of the report (px): under the blur (the study's blur is 0.5-1.5 px),
#: about the blur, a few blurs, resolved
THICKNESS_BINS_PX = (0.0, 1.0, 2.0, 5.0, np.inf)


def thickness_by_bin(ok: pd.DataFrame) -> list[str]:
    """Lines of the report: per true-thickness bin, the read thickness over the true one
    (median, p10-p90) and |line offset| p90; below about two blurs the band's thickness
    trades against its grey and the ratio spreads, while the line should not."""
    out = []
    if not len(ok):
        return out
    ratio = ok.thickness_read_px / ok.thickness_px
    for lo, hi in zip(THICKNESS_BINS_PX[:-1], THICKNESS_BINS_PX[1:]):
        m = (ok.thickness_px >= lo) & (ok.thickness_px < hi)
        if not m.any():
            continue
        r = ratio[m]
        out.append(f"  true t {lo:g}-{hi:g} px: {int(m.sum())} frames, t read / true median "
                   f"{r.median():.2f} (p10 {r.quantile(0.1):.2f}, p90 {r.quantile(0.9):.2f}), "
                   f"|t read - t| p90 {(ok.thickness_read_px - ok.thickness_px)[m].abs().quantile(0.9):.2f} px, "
                   f"|line offset| p90 {ok.line_off_px[m].abs().quantile(0.9):.3f} px")
    return out


def run_table_study(out_dir, n: int, *, seed: int = 0) -> pd.DataFrame:
    """The study's first ``n`` frames for ``seed``, table fit only; writes table_frames.csv."""
    cv2.setNumThreads(1)
    rng = np.random.default_rng(seed)
    rows = []
    while len(rows) < n:
        case = draw_case(rng)          # the same draws, in the same order, as the study
        frame = render_case(case)
        if frame is None:
            continue
        rows.append({"case": len(rows), **table_frame(case, frame)})
    df = pd.DataFrame(rows)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_csv_atomic(out / "table_frames.csv", df, index=False)
    ok = df[df.status == "ok"]
    print(f"table fit on the study's {n} frames (seed {seed}): causes "
          + ", ".join(f"{k} {v}" for k, v in df.cause.value_counts().items()))
    if len(ok):
        off = ok.line_off_px.abs()
        print(f"|line offset| px over {len(ok)} fitted frames: median {off.median():.3f}, "
              f"p90 {off.quantile(0.9):.3f}; within {LINE_TOL_PX} px: {int((off <= LINE_TOL_PX).sum())}; "
              f"CPU ms median {df.table_cpu_ms.median():.0f}")
    for line in thickness_by_bin(ok):
        print(line)
    ang = df.coarse_angle_err_deg.abs()
    print(f"|coarse angle error| deg: median {ang.median():.2f}, p90 {ang.quantile(0.9):.2f}, "
          f"max {ang.max():.2f}")
    print(f"Wrote {out / 'table_frames.csv'}")
    return df


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    run_table_study(a.out, a.n, seed=a.seed)


if __name__ == "__main__":
    main()
