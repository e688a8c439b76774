"""The random study of ``foldvision bench vision --study``: its draws cover the issue's
range, its summary counts what it says, and every drawn frame gets a row."""
import numpy as np
import pandas as pd
import pytest

from foldvision.bench import vision_study as VS


def test_draws_cover_the_issue_range_and_repeat_with_the_seed():
    rng = np.random.default_rng(3)
    cases = pd.DataFrame([VS.draw_case(rng) for _ in range(400)])
    assert cases.thickness_px.between(0.5, 40).all() and cases.thickness_px.min() < 0.6
    assert cases.thickness_px.max() > 30
    assert cases.l_eg_px.between(80, 250).all()
    assert cases.tilt_deg.abs().max() <= 5 and cases.tilt_deg.abs().max() > 4.5
    assert cases.noise_pct.between(0, 5).all() and cases.psf_px.between(0.5, 1.5).all()
    assert set(cases.polarity) == {"dark", "bright"}
    # gaps from just above delta_- (1.21) to past delta_+ (2.48): ends resting flat included
    assert cases.gap.min() < 1.3 and cases.gap.max() > 2.6
    again = pd.DataFrame([VS.draw_case(np.random.default_rng(3)) for _ in range(1)])
    assert again.iloc[0].equals(cases.iloc[0])


def test_summary_counts_targets_and_two_sigma_coverage():
    df = pd.DataFrame({
        "status": ["ok", "ok", "ok", "ok", "no_liftoff"],
        "b_err_pct_l": [0.5, -1.5, 0.9, 3.0, np.nan], "b_sigma_pct_l": [0.3, 0.5, 0.4, 2.0, np.nan],
        "delta_err_pct_l": [0.1, 0.2, -0.3, 0.4, np.nan], "delta_sigma_pct_l": [0.1, 0.1, 0.1, 0.1, np.nan],
        "H_err_pct_l": [0.01, 0.5, 0.0, -0.2, np.nan], "H_sigma_pct_l": [0.1, 0.1, 0.1, 0.1, np.nan],
        "area_err_pct": [0.1, 0.1, 0.1, 0.1, np.nan], "area_sigma_pct": [1, 1, 1, 1, np.nan],
    })
    s = VS.summarise_study(df).set_index("quantity")
    assert s.loc["b", "ok_frames"] == 4                        # the failed frame is not an error of 0
    assert s.loc["b", "within_target"] == 2                    # 0.5 and 0.9 are within 1%
    assert s.loc["b", "median"] == pytest.approx(np.median([0.5, 1.5, 0.9, 3.0]))
    assert s.loc["b", "max"] == 3.0
    # |err| < 2 sigma: 0.5 < 0.6 yes, 1.5 < 1.0 no, 0.9 < 0.8 no, 3.0 < 4.0 yes
    assert s.loc["b", "within_2_sigma"] == pytest.approx(0.5)
    assert s.loc["delta", "within_2_sigma"] == pytest.approx(0.25)   # only 0.1 < 0.2
    assert s.loc["H", "within_target"] == 3


def test_a_small_study_gives_every_frame_a_row(tmp_path, capsys):
    df = VS.run_study(tmp_path, 1, seed=11)
    assert len(df) == 1 and df.status.notna().all()
    assert (tmp_path / "study.csv").exists() and (tmp_path / "study_frames.csv").exists()
    out = capsys.readouterr().out
    assert "within_2_sigma" in out and "statuses:" in out
    ok = df[df.status == "ok"]
    # an ok frame carries its errors and its stated uncertainties, both finite
    assert np.isfinite(ok[["b_err_pct_l", "b_sigma_pct_l", "delta_sigma_pct_l"]].to_numpy()).all()


def test_the_true_table_is_the_renderers_layer_line(tmp_path, monkeypatch):
    """--true-table: the line the contacts are measured on is the renderer's lower-layer
    centreline, so the true lift-off point lies on it (height 0) and its thickness, blur and
    polarity are the drawn ones; a study on it gives every frame a row, as without it."""
    case = VS.draw_case(np.random.default_rng(5))
    f = VS.render_case(case)
    assert f is not None
    tt, truth = f["true_table"], f["truth"]
    lift = np.array([truth.liftoff_x_px, truth.liftoff_y_px])
    assert abs(float(tt.height(lift))) < 1e-6
    assert tt.thickness_px == pytest.approx(case["thickness_px"]) and tt.blur_px == case["psf_px"]
    assert tt.polarity == (-1 if case["polarity"] == "dark" else 1)
    # on the true table the table is not fitted at all (it used to be checked by its CPU time)
    def no_fit(*_a, **_k):
        raise AssertionError("find_table ran on a --true-table study")
    monkeypatch.setattr(VS, "find_table", no_fit)
    df = VS.run_study(tmp_path, 1, seed=11, true_table=True)
    assert len(df) == 1 and df.status.notna().all()


def test_true_table_is_an_option_of_the_study_only(tmp_path, capsys):
    from foldvision.cli import main
    assert main(["bench", "vision", "--true-table", "--out", str(tmp_path)]) != 0
    assert "--true-table is an option of 'bench vision --study N' only" in capsys.readouterr().err
