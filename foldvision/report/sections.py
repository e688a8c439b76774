"""The report page's sections, from the collected data, the comparison table and the PNGs."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from .collect import ReportData
from .figures import PAPER_C, PAPER_MU, theory_points
from .html import esc, fmt, img, page, table, verdict

THUMB_WIDTH = 600


def thumbnail(path: Path, width: int = THUMB_WIDTH) -> bytes | None:
    """A JPEG no wider than ``width`` (overlays are megapixel PNGs; the page stays small)."""
    import cv2

    im = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if im is None:
        return None
    if im.dtype != np.uint8:
        im = cv2.convertScaleAbs(im, alpha=255.0 / max(float(im.max()), 1.0))
    if im.shape[1] > width:
        h = max(1, round(im.shape[0] * width / im.shape[1]))
        im = cv2.resize(im, (width, h), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", im, [cv2.IMWRITE_JPEG_QUALITY, 85])
    return buf.tobytes() if ok else None


def scene_table(data: ReportData) -> pd.DataFrame:
    rows = []
    for s in data.scenes:
        frames = s.summary.get("frames") or {}
        l = data.l_eg.get(s.name)
        rows.append({"scene": s.name, "kind": s.kind or "?", "status": s.status,
                     "frames ok": f"{frames.get('ok', '–')}/{frames.get('total', '–')}"
                     if frames else "–",
                     "l_eg [mm]": l.l_eg_mm if l else math.nan,
                     "l_eg from": l.source if l else "–",
                     "analysis": ("re-run" if s.reanalyzed else "reused") if s.ok else "–",
                     "why not": s.reason, "folder": str(s.folder)})
    return pd.DataFrame(rows)


def _truths(data: ReportData, column: str) -> float | None:
    for df in (data.sweeps, data.clips):
        if column in df and len(df):
            v = {round(float(x), 12) for x in df[column] if math.isfinite(x)}
            if len(v) == 1:
                return v.pop()
    return None


def recovered(data: ReportData) -> str:
    """The headline: each fitted value, its interval, and whether the truth lies in it."""
    lines = []
    mu = data.fits["mu"]
    t_mu = _truths(data, "truth_mu")
    ref_mu, what_mu = (t_mu, "The value the sample sweeps were made with") if t_mu is not None \
        else (PAPER_MU, "The paper's")
    lines.append(f"<li><b>{esc(mu.describe('.4f'))}</b>. {esc(what_mu)}: mu = {ref_mu:g}; "
                 f"within the interval: {verdict(mu.contains(ref_mu))}</li>")
    for motion, C, p in data.speed_groups():
        lines.append(_speed_line(data, motion, C, p))
    lines += _l_eg_lines(data)
    failed = [s for s in data.scenes if not s.ok]
    if failed:
        lines.append(f"<li class=\"no\">{len(failed)} of {len(data.scenes)} scene(s) failed: "
                     + ", ".join(esc(s.name) for s in failed) + " (see Scenes)</li>")
    return "<ul>" + "\n".join(lines) + "</ul>"


def _group_truth(data: ReportData, motion, column: str) -> float | None:
    cl = data.clips
    if motion is None or not len(cl) or column not in cl:
        return None
    v = {round(float(x), 12) for x in cl.loc[cl.motion == motion, column] if math.isfinite(x)}
    return v.pop() if len(v) == 1 else None


def _speed_line(data: ReportData, motion, C, p) -> str:
    """One motion's C and exponent: against its truth, the paper, the scaling, the simulation."""
    tp = theory_points()
    truth = _group_truth(data, motion, "truth_C")
    if truth is not None:
        ref, what = truth, f"The value these clips were made with ([meta] C, motion = {motion})"
    else:
        ref, what = PAPER_C, "The paper's experiments"
    line = (f"<li><b>{esc(C.describe('.4f'))}</b>. {esc(what)}: C = {ref:.4g}; within the "
            f"interval: {verdict(C.contains(ref))}")
    smooth = _group_truth(data, motion, "truth_C_smooth")
    if smooth is not None:
        line += (f". The simulated speed's smooth peak ([meta] C_smooth; its largest sample, C, "
                 f"rides a ~0.2% ripple of undamped flexural waves) = {smooth:.4f}: within: "
                 f"{verdict(C.contains(smooth))}")
    if truth is not None and abs(truth - PAPER_C) > 1e-9:
        line += f". Paper's measured C = {PAPER_C}: within: {verdict(C.contains(PAPER_C))}"
    line += (f". Scaling theory C = {tp['C_scaling']:.3f}: within: "
             f"{verdict(C.contains(tp['C_scaling']))}")
    dyn = data.dynamics
    if dyn and dyn.get("C"):
        line += (f". Simulated dynamics (predicted_prefactor) C = {float(dyn['C']):.4f} ± "
                 f"{float(dyn.get('C_err') or 0):.4f}: within: "
                 f"{verdict(C.contains(float(dyn['C'])))}")
    stat = C.details.get("statistical_errors_only")
    if stat and stat.get("ci"):
        lo, hi = stat["ci"]
        line += (f". With the tracker's statistical errors alone (its bias estimate left out): "
                 f"C = {stat['estimate']:.4f} [{lo:.4f}, {hi:.4f}], {ref:.4g} within: "
                 f"{verdict(lo <= ref <= hi)}")
    line += "</li>"
    line += (f"<li><b>{esc(p.describe('.4f'))}</b>. Scaling: 1/2; within the interval: "
             f"{verdict(p.contains(0.5))}</li>")
    return line


def _l_eg_lines(data: ReportData) -> list[str]:
    """Each measured l_eg against its truth or the scene.toml; the merely given ones in one line."""
    lines, given = [], []
    for name, l in sorted(data.l_eg.items()):
        s = next(s for s in data.scenes if s.name == name)
        truth = ((s.summary.get("scene") or {}).get("meta") or {}).get("l_eg_mm")
        m = data.measured_l_eg.get(name)
        if m is not None and m.success:
            # six digits: the shape fits' intervals are 0.05% wide, and a truth just outside
            # one must not print as if it were on its edge
            txt = f"l_eg({esc(name)}) = {m.l_eg_mm:.6g} mm"
            if m.ci_mm:
                txt += f" [{m.ci_mm[0]:.6g}, {m.ci_mm[1]:.6g}] (95%, {esc(m.source)})"
            else:
                txt += f" ({esc(m.source)}, no interval)"
            if isinstance(truth, (int, float)):
                inside = m.ci_mm is not None and m.ci_mm[0] <= truth <= m.ci_mm[1]
                txt += (f"; truth {truth:.6g} mm ({100 * (m.l_eg_mm / truth - 1):+.2f}%), "
                        f"within: {verdict(inside)}")
            elif l.source in ("given", "material"):
                inside = m.ci_mm is not None and m.ci_mm[0] <= l.l_eg_mm <= m.ci_mm[1]
                txt += (f"; scene.toml ({esc(l.source)}) says {l.l_eg_mm:.6g} mm "
                        f"({100 * (m.l_eg_mm / l.l_eg_mm - 1):+.2f}%), within: "
                        f"{verdict(inside)}; the scene is scaled by the scene.toml's value")
            else:
                txt += "; no truth to compare (not a synthetic scene)"
        elif l.success:
            if m is not None:
                given.append(f"{esc(name)} ({esc(l.source)}; shape fit {esc(m.status)}: "
                             f"{esc(m.message)})")
            else:
                given.append(f"{esc(name)} ({esc(l.source)}, {l.l_eg_mm:.4g} mm)")
            continue
        else:
            txt = f"l_eg({esc(name)}): {esc(l.message)}"
        lines.append(f"<li>{txt}</li>")
    if given:
        lines.append("<li>l_eg given by the scene.toml and not measured (nothing in these "
                     "scenes measures it): " + ", ".join(given) + "</li>")
    return lines


def _fits_table(data: ReportData) -> str:
    rows = []
    for f in data.fits.values():
        rows.append({"parameter": f.name, "estimate": f.estimate,
                     "95% interval": "–" if f.ci is None else f"[{fmt(f.ci[0])}, {fmt(f.ci[1])}]",
                     "interval by": f.ci_method, "status": f.status, "n": f.n,
                     "message": f.message})
    return table(pd.DataFrame(rows), num=("estimate", "n"))


def _figure(pngs, name, caption) -> str:
    if name not in pngs:
        return f"<p class=\"note\">{esc(name)}: not drawn.</p>"
    return (f"<figure>{img(pngs[name], name)}<figcaption>{esc(caption)} Data: "
            f"<code>figures/{esc(name)}.csv</code>.</figcaption></figure>")


def _pictures(data: ReportData, which: str) -> str:
    items = []
    for s in data.scenes:
        if not s.ok:
            continue
        files = [s.summary["results"].get("chronophotograph")] if which == "chrono" else \
            list(s.summary.get("overlays") or [])
        for rel in files:
            if not rel:
                continue
            jpg = thumbnail(s.out / rel, 900 if which == "chrono" else THUMB_WIDTH)
            if jpg is not None:
                items.append(f"<figure>{img(jpg, f'{s.name} {rel}', 'image/jpeg')}"
                             f"<figcaption>{esc(s.name)}: {esc(rel)}</figcaption></figure>")
    if not items:
        return "<p class=\"note\">none.</p>"
    return (f"<div class=\"{'chrono' if which == 'chrono' else 'thumbs'}\">"
            + "\n".join(items) + "</div>")


def render(data: ReportData, comp: pd.DataFrame, pngs: dict, *, bench_note: str,
           sweep_end: str, command: str | None) -> str:
    comp = comp.copy()
    sections = [
        ("Recovered values", recovered(data)),
        ("Fits", _fits_table(data)),
        ("Measured against theory", "<p class=\"note\">z = (measured - reference) / sigma; "
         "for fits sigma = 95% half-width / 1.96 and <i>within</i> says whether the reference "
         "lies in the 95% interval (n/a: no interval, or nothing measured).</p>"
         + table(comp, num=("measured", "sigma", "reference", "z"), verdicts=("within",))),
        ("Fold height and free length (fig. 2c)", _figure(
            pngs, "fig2c_fold_shapes", "Every ok frame of every fold scene, scaled by its l_eg; "
            "theory: the heavy-elastica fold family (thin sheet); band: the slip threshold over "
            "the fitted mu's 95% interval.")),
        ("Thresholds against l_eg (fig. 2d)", _figure(
            pngs, "fig2d_thresholds", "Last stable gap of each sweep; lines: the flip, the flat "
            "end and the slip at the paper's mu; band: the fitted mu.")),
        ("Fold counts (figs. 3c, 3d)", _figure(
            pngs, "fig3cd_fold_counts", "Theory bounds (one fold uses 4.78 to 7.17 l_eg of "
            "sheet); stack scenes without a count are marked, not dropped.")),
        ("Unfolding speed (fig. 4b)", _figure(
            pngs, "fig4b_peak_speed", "Peak tip speed of each clip against its l_eg, one marker "
            "per family of clips ([meta] motion: prescribed, simulated; filmed when the "
            "scene names none), each family fitted on its own (line and band: C and its 95% "
            "interval); the energy scaling's C, the paper's measured 2.92 and the simulated "
            "dynamics' C (foldvision.dynamics.predicted_prefactor).")),
        ("Chronophotographs", _pictures(data, "chrono")),
        ("QA overlays", _pictures(data, "overlays")),
        ("Error against run time", f"<p class=\"note\">{esc(bench_note)}</p>"
         + _figure(pngs, "bench_error_vs_time", "Error against CPU time, one panel per "
                   "benchmark, each with its own error (see the axis labels); the tables "
                   "themselves are those the benches write.")),
        ("Scenes", table(scene_table(data), num=("l_eg [mm]",))),
        ("Notes and methods", _notes(data, sweep_end)),
    ]
    return page("foldvision report", sections, command)


def _notes(data: ReportData, sweep_end: str) -> str:
    items = [esc(n) for n in data.notes]
    items.append(
        "mu: profile likelihood over every sweep's last stable gap through the slip threshold "
        "with that sheet's end height (thickness / l_eg). A last gap at or below delta_- is "
        "censored (only mu above the flip value); a sweep that never slipped bounds mu from "
        "below. Sweeps whose last frame is stable with nothing after it were read as "
        + ("<b>slipped at the next step</b> (--sweep-end slip: the last gap measures the "
           "threshold, to one gap step)." if sweep_end == "slip" else
           "<b>stopped without slipping</b> (--sweep-end stable: lower bounds only)."))
    items.append("l_eg from fold shapes, for fold scenes whose scene.toml gives l_eg or the "
                 "material: the whole-shape fit of foldvision.fit.shape_l_eg on the analysis' "
                 "centrelines, with the stated thickness as the end height (kept in "
                 "scenes/&lt;name&gt;/l_eg_shape_check.json). A check only: those scenes are scaled "
                 "by the scene.toml's value. Its interval is the residual's profile, "
                 "statistical only.")
    items.append("C and the exponent: fitted for each family of clips apart ([meta] motion; "
                 "'filmed' where the scene names none), never pooled: a prescribed motion, a "
                 "simulation and real footage have C of their own. Parametric bootstrap "
                 "(2000 replicates, fixed seed) over each clip's v* and l_eg errors; errors widened by the Birge ratio where the "
                 "clips scatter more than their errors allow. A clip's v* error is the "
                 "tracker's statistical error and the size of its own bias estimate "
                 "(v_star_bias_estimate_m_s) in quadrature. An l_eg given by the scene.toml "
                 "carries no stated uncertainty (0).")
    items.append("H and b against theory: the fold solved at each frame's measured gap with that "
                 "sheet's end height; z per frame = (measured - theory) / the frame's error, the "
                 "table shows medians. This tests the shape at a given gap, not the contacts "
                 "(the gap itself is measured).")
    return "<ul>" + "".join(f"<li>{i}</li>" for i in items) + "</ul>"
