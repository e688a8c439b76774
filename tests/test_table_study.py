"""The table-only study: each miss gets its cause, and a frame's line is compared with the
renderer's truth."""
import numpy as np
import pytest

from foldvision.bench.table_study import classify, run_table_study
from foldvision.bench.vision_study import draw_case, render_case
from foldvision.segment import find_table

BASE = {"status": "ok", "thickness_px": 3.0, "thickness_read_px": 3.1, "line_off_px": 0.05,
        "first_column": 4.0, "last_column": 700.0, "liftoff_x_px": 720.0, "tip_x_px": 450.0}


def test_a_line_on_the_layer_is_ok():
    assert classify(BASE) == "ok"


def test_columns_past_the_liftoff_a_thickness_off_are_the_bare_table():
    # the layer runs from the left edge to the lift-off (the tip is left of it)
    row = {**BASE, "first_column": 760.0, "last_column": 1280.0, "line_off_px": 3.0}
    assert classify(row) == "beside_fold"
    # mirrored: tip right of the lift-off, columns on the left of it
    mirrored = {**row, "first_column": 0.0, "last_column": 520.0, "liftoff_x_px": 560.0,
                "tip_x_px": 830.0}
    assert classify(mirrored) == "beside_fold"
    # the same columns with the line where the layer is: not a miss
    assert classify({**row, "line_off_px": 0.02}) == "ok"


def test_thickness_misreads_and_failures():
    assert classify({**BASE, "thickness_read_px": 0.05}) == "thickness_collapsed"
    assert classify({**BASE, "thickness_read_px": 5.0}) == "thickness_over"
    assert classify({**BASE, "line_off_px": -0.4}) == "line_off"
    assert classify({"status": "no_table: no long near-horizontal edge in the frame"}) == "no_table"


def test_the_study_frame_is_measured_against_its_truth(tmp_path):
    df = run_table_study(tmp_path, 1, seed=0)
    assert (tmp_path / "table_frames.csv").exists()
    row = df.iloc[0]
    assert row.status == "ok" and row.cause == "ok"
    # seed 0's first draw: a 1.63 px bright sheet at 4.6% noise; the line within 0.3 px
    assert abs(row.line_off_px) < 0.3
    # the row is find_table's own reading of that frame, against the renderer's truth
    frame = render_case(draw_case(np.random.default_rng(0)))
    table, _ = find_table(frame["gray"])
    x = 0.5 * (table.layer_columns[0] + table.layer_columns[1])
    truth = frame["truth"]
    assert row.line_off_px == pytest.approx(
        table.row0 + table.slope * x - (truth.table_row_at_col0_px + truth.table_slope * x), abs=1e-9)
    assert row.thickness_read_px == pytest.approx(table.thickness_px, abs=1e-12)
    assert row.thickness_px == pytest.approx(truth.thickness_px, rel=1e-9)
    assert np.isfinite(row.table_cpu_ms)
