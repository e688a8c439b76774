"""foldvision report on tiny synthetic inputs: analyses are written by hand (with their
fingerprints, so the report reuses them), which keeps these tests fast and their truth exact."""
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from foldvision.fit.mu import threshold_gap
from foldvision.fit.speed import G
from foldvision.io import write_json_atomic
from foldvision.report import build_report, find_scenes, fingerprint, staleness
from foldvision.report.bench import read_bench
from foldvision.report.gather import FINGERPRINT, SceneRef
from foldvision.theory import solve_fold

MU = 0.30
SIM_C = 3.39


def _scene(folder: Path, kind: str, sheet: dict, meta: dict | None = None, extra="") -> Path:
    folder.mkdir(parents=True)
    lines = [f'kind = "{kind}"', 'frames = "*.png"', "[camera]", "mm_per_px = 0.1",
             "fps = 1000.0" if kind == "unfold" else "", extra, "[sheet]"]
    lines += [f"{k} = {v!r}" for k, v in sheet.items()]
    if meta:
        lines += ["[meta]"] + [f"{k} = {v!r}" for k, v in meta.items()]
    (folder / "scene.toml").write_text("\n".join(lines) + "\n")
    (folder / "frame_0000.png").write_bytes(b"not really a png")   # only fingerprinted
    return folder


def _analysis(out: Path, ref_folder: Path, summary: dict, table: pd.DataFrame | None = None):
    """What analyze would have left: summary.json (complete), measurements.csv, fingerprint."""
    out.mkdir(parents=True)
    if table is not None:
        table.to_csv(out / "measurements.csv", index=False)
    write_json_atomic(out / "summary.json", {"complete": True, "overlays": [], **summary})
    write_json_atomic(out / FINGERPRINT, fingerprint(ref_folder))


def _sweep(root, report, name, l_mm, h_m, err=0.002, centerlines=False):
    """A sweep's analysis, frames drawn from the theory. ``centerlines``: also write them
    (with 0.01 mm of noise) and an optical line width of 0.5 mm in thickness_mm, far above
    the stated thickness, so the report's shape check of l_eg has something to fit."""
    e = h_m * 1e3 / l_mm
    gap = float(threshold_gap(MU, e))
    folder = _scene(root / name, "fold", {"l_eg_mm": l_mm, "thickness_m": h_m},
                    {"sweep_mu": MU, "last_stable_delta_over_l": gap})
    rows, lines = [], []
    rng = np.random.default_rng(7)
    for i, d in enumerate((2.0, gap)):
        f = solve_fold(delta=d, end_height=e)
        rows.append({"frame": i, "file": f"f{i}.png", "status": "ok", "message": "ok",
                     "delta_mm": d * l_mm, "delta_err_mm": err * l_mm, "H_mm": f.H * l_mm,
                     "H_err_mm": 0.01 * l_mm, "b_mm": f.b * l_mm, "b_err_mm": 0.01 * l_mm,
                     "thickness_mm": 0.5})
        shape = f.sample(300)
        lines.append(pd.DataFrame({"frame": i, "s_mm": shape["s"] * l_mm,
                                   "x_mm": shape["x"] * l_mm + rng.normal(0, 0.01, 300),
                                   "y_mm": shape["y"] * l_mm + rng.normal(0, 0.01, 300)}))
    summary = {"scene": {"kind": "fold", "sheet": {"l_eg_mm": l_mm, "thickness_m": h_m,
                                                   "l_eg_source": "given"},
                         "meta": {"sweep_mu": MU, "last_stable_delta_over_l": gap}},
               "frames": {"total": 2, "ok": 2},
               "results": {"calibration": {"mm_per_px": 0.1},
                           "last_stable": {"status": "ok", "delta_mm": gap * l_mm,
                                           "delta_err_mm": err * l_mm, "n_frames_in_sweep": 2,
                                           "followed_by": None, "ended_by": None}}}
    out = report / "scenes" / name
    _analysis(out, folder, summary, pd.DataFrame(rows))
    if centerlines:
        pd.concat(lines).to_csv(out / "centerlines.csv", index=False)


def _clip(root, report, name, l_mm, C=2.92, rel=5e-4, motion="prescribed"):
    v = C * math.sqrt(G * l_mm * 1e-3)
    meta = {"C": C, "peak_speed_m_s": v, "motion": motion}
    folder = _scene(root / name, "unfold", {"l_eg_mm": l_mm}, meta)
    summary = {"scene": {"kind": "unfold", "sheet": {"l_eg_mm": l_mm, "l_eg_source": "given"},
                         "meta": meta},
               "frames": {"total": 3, "ok": 3},
               "results": {"peak_speed": {"status": "ok", "success": True, "v_star_m_s": v,
                                          "v_star_err_m_s": rel * v}}}
    _analysis(report / "scenes" / name, folder, summary)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """One report over two sweeps, three clips, a stack scene and a broken scene.toml."""
    tmp = tmp_path_factory.mktemp("report")
    root, report = tmp / "scenes_in", tmp / "report"
    _sweep(root, report, "sweep_a", 30.0, 40e-6, centerlines=True)
    _sweep(root, report, "sweep_b", 60.0, 120e-6)
    for name, l in (("clip_a", 8.0), ("clip_b", 22.0), ("clip_c", 34.0)):
        _clip(root, report, name, l)
    # a second family: clips of a simulated motion, with a C of their own (never pooled)
    for name, l in (("sim_a", 8.0), ("sim_b", 22.0)):
        _clip(root, report, name, l, C=SIM_C, motion="simulated")
    _scene(root / "stack_x", "stack", {"l_eg_mm": 27.0, "length_m": 0.6}, {"fold_count": 2},
           extra='[stack]\nview = "side"')
    (root / "broken").mkdir()
    (root / "broken" / "scene.toml").write_text('kind = "fold"\n')     # no [camera]
    # a stack scene as the fold-count kernel will report it (its contract, by hand)
    folder = _scene(root / "stack_y", "stack", {"l_eg_mm": 27.0, "length_m": 0.6},
                    {"fold_count": 3}, extra='[stack]\nview = "side"')
    _analysis(report / "scenes" / "stack_y", folder, {
        "scene": {"kind": "stack", "stack_view": "side",
                  "sheet": {"l_eg_mm": 27.0, "length_m": 0.6, "l_eg_source": "given"},
                  "meta": {"fold_count": 3}},
        "results": {"fold_count": {"status": "ok", "success": True, "message": "", "n_folds": 3,
                                   "view": "side", "method": "test", "L_over_l": 600 / 27,
                                   "R_over_l": None, "sector_angle_deg": None}}})
    return root, report, build_report([root], report, bench=False)


def test_report_recovers_the_truth_and_keeps_failed_scenes(built):
    root, report, r = built
    fits = json.loads((report / "fits.json").read_text())
    assert fits["mu"]["status"] == "ok"
    assert fits["mu"]["ci"][0] < MU < fits["mu"]["ci"][1]
    assert fits["mu"]["estimate"] == pytest.approx(MU, abs=1e-3)
    # each family of clips gets its own C; a pooled fit would sit between the two
    for key, C in (("C[prescribed]", 2.92), ("C[simulated]", SIM_C)):
        assert fits[key]["ci"][0] < C < fits[key]["ci"][1]
        assert fits[key]["estimate"] == pytest.approx(C, rel=1e-3)
    assert fits["C[prescribed]"]["n"] == 3 and fits["C[simulated]"]["n"] == 2
    assert "C" not in fits
    for key in ("exponent[prescribed]", "exponent[simulated]"):
        assert fits[key]["ci"][0] < 0.5 < fits[key]["ci"][1]
    failed = {s.name: s.reason for s in r.failed}
    # stack scenes are analyzed now: stack_x (an unreadable frame) runs, and counts nothing
    assert set(failed) == {"broken"}
    assert "camera" in failed["broken"]
    html = r.html.read_text()
    for name, why in failed.items():
        assert name in html and why.split(":")[0][:30] in html
    # the stack scene that could not be counted is still placed by its L / l_eg
    stacks = pd.read_csv(report / "figures" / "fig3cd_fold_counts.csv")
    assert stacks.loc[stacks.scene == "stack_x", "L_over_l"].item() == pytest.approx(600 / 27)
    assert stacks.loc[stacks.scene == "stack_x", "status"].item() == "no_ok_frames"
    assert np.isnan(stacks.loc[stacks.scene == "stack_x", "n_folds"].item())
    assert stacks.loc[stacks.scene == "stack_y", "n_folds"].item() == 3
    # fig 4b: a fit line per family, none pooled
    curves = pd.read_csv(report / "figures" / "fig4b_peak_speed_theory.csv")
    fits_drawn = sorted(c for c in curves if c.startswith("v_fit_"))
    assert fits_drawn == ["v_fit_prescribed_m_s", "v_fit_simulated_m_s"]
    scenes_csv = pd.read_csv(report / "scenes.csv")
    assert len(scenes_csv) == 10 and (scenes_csv.status == "failed").sum() == 1
    comp = pd.read_csv(report / "comparisons.csv")
    mu_row = comp[(comp.quantity == "mu") & (comp.reference_is == "truth [meta]")]
    assert bool(mu_row.within.item()) and abs(mu_row.z.item()) < 1.96
    # L / l_eg = 22.2 admits 3 to 5 folds (strip bounds); the counted 3 lies within them
    bounds = comp[(comp.scene == "stack_y") & comp.reference_is.str.startswith("theory")]
    assert bounds.reference_is.item().startswith("theory: 3 to 5 folds")
    assert bool(bounds.within.item())
    # frames drawn on the theory: H and b sit on it (z ~ 0 up to the solver's tolerance)
    assert np.abs(r.data.folds[["H_z", "b_z"]].to_numpy()).max() < 1e-6


def test_html_is_self_contained(built):
    html = built[2].html.read_text()
    refs = re.findall(r"""(?:src|href)\s*=\s*["']([^"']*)""", html, flags=re.I)
    assert refs and all(u.startswith(("data:", "#")) for u in refs), \
        [u for u in refs if not u.startswith(("data:", "#"))]
    assert "<link" not in html and "@import" not in html and "url(" not in html
    assert html.count("data:image/png;base64,") >= 4          # the four paper figures


def test_rerun_writes_the_same_numbers_and_reuses_analyses(built):
    root, report, _ = built
    first = {n: (report / n).read_bytes() for n in ("fits.json", "comparisons.csv")}
    figs = sorted(p.name for p in (report / "figures").iterdir())
    r = build_report([root], report, bench=False)
    assert {n: (report / n).read_bytes() for n in first} == first
    assert sorted(p.name for p in (report / "figures").iterdir()) == figs
    assert not any(s.reanalyzed for s in r.data.scenes)
    assert not list(report.glob(".staging-*")) and not list(report.glob(".old-*"))


def test_interrupted_report_leaves_the_old_one_and_no_partial(built, monkeypatch):
    root, report, _ = built
    before = {n: (report / n).read_bytes() for n in ("report.html", "fits.json")}
    from foldvision.report import figures

    def boom(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(figures, "thresholds", boom)      # dies while drawing, mid-staging
    with pytest.raises(KeyboardInterrupt):
        build_report([root], report, bench=False)
    assert {n: (report / n).read_bytes() for n in before} == before
    assert not list(report.glob(".staging-*"))


def test_sweeps_read_as_stopped_give_only_a_bound(built):
    from foldvision.report.collect import collect

    data = collect(built[2].data.scenes, sweep_end="stable")
    mu = data.fits["mu"]
    assert mu.status == "lower_bound" and mu.estimate is None and mu.ci[0] < MU
    assert set(data.sweeps.ended) == {"not_slipped"}
    with pytest.raises(ValueError, match="sweep_end"):
        collect(built[2].data.scenes, sweep_end="maybe")


def test_staleness_follows_frames_toml_and_version(tmp_path):
    folder = _scene(tmp_path / "s", "fold", {"l_eg_mm": 20.0})
    ref, out = SceneRef("s", folder), tmp_path / "out"
    assert staleness(ref, out) == "no complete summary.json"
    _analysis(out, folder, {"scene": {"kind": "fold"}})
    assert staleness(ref, out) is None
    (folder / "frame_0000.png").write_bytes(b"another frame")
    assert staleness(ref, out) == "scene.toml or frames changed"
    write_json_atomic(out / FINGERPRINT, {**fingerprint(folder), "foldvision": "0.0.1"})
    assert "version changed" in staleness(ref, out)
    write_json_atomic(out / "summary.json", {"complete": False})
    assert staleness(ref, out) == "no complete summary.json"


def test_find_scenes_recursive_names_and_errors(tmp_path):
    _scene(tmp_path / "a" / "one", "fold", {"l_eg_mm": 20.0})
    _scene(tmp_path / "b" / "one", "fold", {"l_eg_mm": 20.0})
    refs = find_scenes([tmp_path])
    assert [r.name for r in refs] == ["a__one", "b__one"]
    assert find_scenes([tmp_path / "a" / "one"])[0].name == "one"
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no scene.toml"):
        find_scenes([tmp_path / "empty"])


def test_bench_tables_are_checked(tmp_path):
    good = tmp_path / "b.csv"
    pd.DataFrame({"method": ["spectral"], "label": ["n=32"], "time_s": [0.01],
                  "max_rel_err": [1e-9]}).to_csv(good, index=False)
    got = read_bench([good])
    assert got.source.tolist() == ["b.csv"] and got.error.tolist() == [1e-9]
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"method": ["x"]}).to_csv(bad, index=False)
    with pytest.raises(ValueError, match="bad.csv.*time_s"):
        read_bench([bad])
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(ValueError, match="empty_dir: no benchmark table"):
        read_bench([tmp_path / "empty_dir"])


def test_the_benches_own_tables_are_read(tmp_path):
    """bench vision / dynamics / track write tables of their own; a folder holds them."""
    d = tmp_path / "bench"
    d.mkdir()
    pd.DataFrame({"options": ["default", "roi 8"], "kernel_cpu_ms_med": [45.0, 44.0],
                  "b_p90_pct": [2.0, 2.1], "delta_p90_pct": [1.2, 1.3]}).to_csv(
        d / "bench_vision.csv", index=False)
    pd.DataFrame({"solver": ["foldvision", "foldvision", "foldvision"], "n_free": [16, 32, 64],
                  "dt": [1e-2, 8e-3, 2e-3], "status": [0, 0, 1], "C": [3.3, 3.33, math.nan],
                  "error": [0.05, 0.02, math.nan], "cpu_s": [0.5, 1.5, 9.0]}).to_csv(
        d / "dynamics_bench.csv", index=False)
    pd.DataFrame({"clip_set": ["shipped"], "clip": ["unfold_l08mm"], "peak_err_pct": [-0.11],
                  "track_ms_per_frame": [40.0]}).to_csv(d / "bench_track_accuracy.csv",
                                                        index=False)
    got = read_bench([d])
    assert set(got.panel) == {"fold kernel (bench vision)", "unfolding simulation (bench dynamics)",
                              "tip tracker (bench track)"}
    vision = got[got.panel.str.startswith("fold kernel")]
    # b and delta of each option set, at its CPU time per frame
    assert sorted(vision.error) == [1.2, 1.3, 2.0, 2.1] and set(vision.time_s) == {0.045, 0.044}
    dyn = got[got.panel.str.startswith("unfolding")]
    assert dyn.label.tolist() == ["n=16, dt=0.01", "n=32, dt=0.008"]   # a failed run has no C
    track = got[got.panel.str.startswith("tip tracker")]
    assert track.error.item() == pytest.approx(0.11) and track.time_is.item() == "wall time"
    import matplotlib
    matplotlib.use("Agg")
    from foldvision.report import figures

    axes = figures.bench(got)
    assert [a.get_title() for a in axes] == list(dict.fromkeys(got.panel))
    assert axes[2].get_xlabel() == "wall time [ms] per frame"
    figures.save(axes)


def test_a_scene_whose_analysis_crashes_is_failed_not_fatal(tmp_path, monkeypatch):
    from foldvision import pipeline
    from foldvision.report.gather import analyze_scene

    folder = _scene(tmp_path / "s", "fold", {"l_eg_mm": 20.0})

    def crash(*a, **k):
        raise KeyError("centreline")
    monkeypatch.setattr(pipeline, "run_scene", crash)
    got = analyze_scene(SceneRef("s", folder), tmp_path / "out")
    assert got.status == "failed" and got.reason == "KeyError: 'centreline'"
    assert got.kind == "fold" and got.summary["complete"] is False
    assert not (tmp_path / "out" / "s" / FINGERPRINT).exists()


def test_real_analysis_is_fingerprinted_then_reused(tmp_path):
    from foldvision.fit import l_eg_from_summary
    from foldvision.report.gather import analyze_scene

    ref = find_scenes([Path(__file__).parents[1] / "sample_frames" / "cantilever_synthetic"])[0]
    first = analyze_scene(ref, tmp_path, overlays=0)
    assert first.ok and first.reanalyzed and (first.out / FINGERPRINT).is_file()
    again = analyze_scene(ref, tmp_path, overlays=0)
    assert again.ok and not again.reanalyzed and again.summary == first.summary
    l = l_eg_from_summary(again.summary, ref.name)
    truth = again.summary["scene"]["meta"]["l_eg_mm"]
    assert l.source == "cantilever elastica" and l.ci_mm[0] <= truth <= l.ci_mm[1]


def test_simulated_prefactor_is_shown_when_the_dynamics_module_has_it(built, monkeypatch):
    import sys
    import types

    from foldvision.report.collect import _dynamics, collect
    from foldvision.report.compare import comparisons

    monkeypatch.setitem(sys.modules, "foldvision.dynamics", types.ModuleType("foldvision.dynamics"))
    assert _dynamics() is None                       # module without predicted_prefactor
    fake = types.ModuleType("foldvision.dynamics")
    fake.predicted_prefactor = lambda: {"C": 2.7, "C_err": 0.05}
    monkeypatch.setitem(sys.modules, "foldvision.dynamics", fake)
    data = collect(built[2].data.scenes)
    assert data.dynamics == {"C": 2.7, "C_err": 0.05}
    rows = comparisons(data).query("reference_is == 'simulated dynamics (predicted_prefactor)'")
    assert set(rows.reference) == {2.7} and len(rows) == 2       # beside each family's C
    assert not rows.within.any()
    from foldvision.report.sections import recovered

    assert recovered(data).count("Simulated dynamics (predicted_prefactor) C = 2.7000") == 2


def test_shape_check_of_a_given_l_eg_uses_the_stated_thickness(built):
    """sweep_a's centrelines are theory folds of l_eg = 30 mm with the stated 40 um end
    height; its thickness_mm column (0.5 mm, an optical width) must not raise the end."""
    root, report, r = built
    m = r.data.measured_l_eg["sweep_a"]
    assert m.source == "fold shape" and m.success
    assert m.ci_mm[0] <= 30.0 <= m.ci_mm[1] and m.l_eg_mm == pytest.approx(30.0, rel=2e-3)
    assert r.data.l_eg["sweep_a"].l_eg_mm == 30.0          # still scaled by the given value
    assert "sweep_b" not in r.data.measured_l_eg           # no centrelines: no check
    comp = pd.read_csv(report / "comparisons.csv")
    row = comp[(comp.scene == "sweep_a") & (comp.quantity == "l_eg [mm] from shapes")]
    assert bool(row.within.item())
    # the check is kept beside the analysis, keyed by its tables: a re-run reuses it
    from foldvision.report.shape_check import CACHE, shape_check

    cached = json.loads((report / "scenes" / "sweep_a" / CACHE).read_text())
    assert cached["l_eg_fit"]["l_eg_mm"] == m.l_eg_mm
    s = next(s for s in r.data.scenes if s.name == "sweep_a")
    assert shape_check(s) == m


def test_z_of_solver_noise_is_written_as_zero(built):
    """Frames drawn from the theory agree with it to the solver's tolerance; their z is that
    noise (~1e-10) and is written rounded, so that a re-run writes the same bytes."""
    comp = pd.read_csv(built[1] / "comparisons.csv")
    hb = comp[comp.quantity.str.startswith(("H / l_eg", "b / l_eg"))]
    assert len(hb) == 4 and (hb.z == 0.0).all()
    from foldvision.report.compare import _z

    assert _z(1.0 + 3e-12, 1.0, 1e-2) == 0.0 and _z(1.0, 1.02, 1e-2) == -2.0
