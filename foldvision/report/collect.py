"""From analysed scenes (their summary.json and measurements.csv) to tidy tables and fits.

Everything here reads result files and result objects only; nothing touches frames. Lengths
are scaled by each scene's l_eg (:func:`foldvision.fit.l_eg_from_summary`), from the mm
columns, so every scene is scaled the same way whatever its analyze run wrote.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import pandas as pd

from ..fit import (FitResult, SpeedObservation, SweepEnd, fit_mu, fit_speed_exponent,
                   fit_speed_prefactor, l_eg_from_summary)
from ..fit.l_eg import LEgEstimate, measured_l_eg
from .gather import AnalyzedScene
from .shape_check import needs_check, shape_check

log = logging.getLogger(__name__)

#: the motion of a clip whose scene.toml names none ([meta] motion): real footage
FILMED = "filmed"

#: how a sweep whose last frame is stable and followed by nothing ended (see fit.mu)
SWEEP_END_CHOICES = {"slip": "slipped", "stable": "not_slipped"}


@dataclass
class ReportData:
    scenes: list[AnalyzedScene]
    l_eg: dict[str, LEgEstimate]
    measured_l_eg: dict[str, LEgEstimate]
    folds: pd.DataFrame
    sweeps: pd.DataFrame
    clips: pd.DataFrame
    stacks: pd.DataFrame
    fits: dict[str, FitResult]
    dynamics: dict | None
    notes: list[str] = field(default_factory=list)

    def speed_groups(self) -> list[tuple[str | None, FitResult, FitResult]]:
        """(motion, C fit, exponent fit) for each motion; one (None, C, exponent) if no clips."""
        if "C" in self.fits:
            return [(None, self.fits["C"], self.fits["exponent"])]
        return [(m, self.fits[f"C[{m}]"], self.fits[f"exponent[{m}]"])
                for m in motions(self.clips)]


def _num(v) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan


def _meta(s: AnalyzedScene) -> dict:
    return (s.summary.get("scene") or {}).get("meta") or {}


def _sheet(s: AnalyzedScene) -> dict:
    return (s.summary.get("scene") or {}).get("sheet") or {}


def _end_height(s: AnalyzedScene, l_mm: float) -> tuple[float, bool]:
    """h / l_eg from the stated thickness (0 and False when the scene does not state it)."""
    h = _num(_sheet(s).get("thickness_m"))
    return (h * 1e3 / l_mm, True) if math.isfinite(h) and h > 0 else (0.0, False)


def fold_rows(s: AnalyzedScene, l_mm: float) -> pd.DataFrame:
    """Per-frame H, b, delta (ok frames) in l_eg, with the theory at each measured gap."""
    from ..theory import solve_fold

    try:
        t = pd.read_csv(s.out / "measurements.csv")
    except (OSError, ValueError) as exc:
        log.warning("%s: measurements.csv unreadable: %s", s.name, exc)
        return pd.DataFrame()
    t = t[t["status"] == "ok"]
    e, _ = _end_height(s, l_mm)
    rows = []
    for _, r in t.iterrows():
        row = {"scene": s.name, "frame": int(r["frame"]), "l_eg_mm": l_mm, "end_height_over_l": e}
        for q in ("delta", "H", "b"):
            row[f"{q}_over_l"] = _num(r.get(f"{q}_mm")) / l_mm
            row[f"{q}_err_over_l"] = _num(r.get(f"{q}_err_mm")) / l_mm
        d = row["delta_over_l"]
        try:
            th = solve_fold(delta=d, end_height=e) if math.isfinite(d) and d > 0 else None
        except ValueError:                  # a gap the theory has no fold for
            th = None
        ok = th is not None and th.success
        row["H_theory_over_l"] = th.H if ok else math.nan
        row["b_theory_over_l"] = th.b if ok else math.nan
        for q in ("H", "b"):
            # rounded as compare rounds z: at full precision a z of solver noise (a frame
            # drawn from the theory) would not be written the same twice
            z = (row[f"{q}_over_l"] - row[f"{q}_theory_over_l"]) / row[f"{q}_err_over_l"]
            row[f"{q}_z"] = round(z, 4) + 0.0 if math.isfinite(z) else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def sweep_row(s: AnalyzedScene, l_mm: float, sweep_end: str,
              l_err_mm: float | None = None) -> dict | None:
    """The sweep's end (results.last_stable) in l_eg, and how it ended.

    A measured l_eg's error (``l_err_mm``) joins the gap's own in quadrature: the ratio
    delta / l_eg carries both.
    """
    ls = (s.summary.get("results") or {}).get("last_stable")
    if not isinstance(ls, dict) or ls.get("status") != "ok" or ls.get("n_frames_in_sweep", 0) < 2:
        return None
    d, err = _num(ls.get("delta_mm")), _num(ls.get("delta_err_mm"))
    if not math.isfinite(d):
        return None
    e, known = _end_height(s, l_mm)
    observed = bool(ls.get("followed_by") or ls.get("ended_by"))
    ended = "slipped" if observed else SWEEP_END_CHOICES[sweep_end]
    meta = _meta(s)
    rel_l = (l_err_mm or 0.0) / l_mm
    return {"scene": s.name, "l_eg_mm": l_mm, "delta_over_l": d / l_mm,
            "delta_err_over_l": math.hypot(err / l_mm, d / l_mm * rel_l),
            "end_height_over_l": e, "thickness_known": known,
            "ended": ended, "end_seen": observed, "n_frames": ls.get("n_frames_in_sweep"),
            "truth_delta_over_l": _num(meta.get("last_stable_delta_over_l")),
            "truth_mu": _num(meta.get("sweep_mu"))}


def clip_row(s: AnalyzedScene, l: LEgEstimate) -> dict | None:
    ps = (s.summary.get("results") or {}).get("peak_speed")
    if not isinstance(ps, dict) or not ps.get("success"):
        return None
    v, stat = _num(ps.get("v_star_m_s")), _num(ps.get("v_star_err_m_s"))
    ci = ps.get("v_star_ci_m_s")
    if not math.isfinite(stat) and ci:
        stat = (_num(ci[1]) - _num(ci[0])) / (2 * 1.96)
    # the tracker's own estimate of its smoothing bias is a systematic it reports but does
    # not remove: it joins the statistical error in quadrature (0 when not reported)
    bias = abs(_num(ps.get("v_star_bias_estimate_m_s")))
    sv = math.hypot(stat, bias if math.isfinite(bias) else 0.0)
    meta = _meta(s)
    return {"scene": s.name, "motion": str(meta.get("motion") or FILMED),
            "l_eg_mm": l.l_eg_mm, "l_eg_err_mm": l.err_mm or 0.0,
            "v_m_s": v, "v_err_m_s": sv, "v_stat_err_m_s": stat,
            "v_bias_estimate_m_s": bias, "C": v / math.sqrt(9.81 * l.l_eg_mm * 1e-3),
            "truth_v_m_s": _num(meta.get("peak_speed_m_s")), "truth_C": _num(meta.get("C")),
            "truth_C_smooth": _num(meta.get("C_smooth"))}


def stack_row(s: AnalyzedScene, l: LEgEstimate | None) -> dict:
    """A stack scene: its fold count if the kernel gave one, else the reason; L/l and R/l."""
    sheet, meta = _sheet(s), _meta(s)
    l_mm = l.l_eg_mm if l is not None and l.l_eg_mm else _num(sheet.get("l_eg_mm"))
    if not math.isfinite(l_mm or math.nan):
        l_mm = None
    fc = (s.summary.get("results") or {}).get("fold_count") if s.ok else None
    row = {"scene": s.name, "status": s.status, "message": s.reason,
           "view": (s.summary.get("scene") or {}).get("stack_view"), "n_folds": math.nan,
           "L_over_l": _num(sheet.get("length_m")) * 1e3 / l_mm if l_mm else math.nan,
           "R_over_l": _num(sheet.get("radius_m")) * 1e3 / l_mm if l_mm else math.nan,
           "truth_n_folds": _num(meta.get("fold_count"))}
    if isinstance(fc, dict):
        row.update(status="ok" if fc.get("success") else str(fc.get("status", "failed")),
                   message=str(fc.get("message", "")), view=fc.get("view", row["view"]),
                   n_folds=_num(fc.get("n_folds")))
        for k in ("L_over_l", "R_over_l"):
            if math.isfinite(_num(fc.get(k))):
                row[k] = _num(fc.get(k))
    elif s.ok:
        row.update(status="failed", message="analyze gave no fold_count result")
    return row


def _dynamics() -> dict | None:
    """The simulated-dynamics prefactor, when that module exists (another part of foldvision)."""
    try:
        from ..dynamics import predicted_prefactor
    except ImportError:
        return None
    try:
        got = predicted_prefactor()
    except Exception as exc:  # noqa: BLE001 - a report shows why, it does not stop
        return {"C": None, "C_err": None, "message": f"predicted_prefactor failed: {exc}"}
    if not isinstance(got, dict):
        got = {k: getattr(got, k, None) for k in ("C", "C_err", "message")}
    return got


def motions(clips: pd.DataFrame) -> list[str]:
    """The clips' motions, prescribed first, then simulated, then any other, then filmed."""
    order = {"prescribed": 0, "simulated": 1, FILMED: 3}
    got = set(clips.motion) if len(clips) else set()
    return sorted(got, key=lambda m: (order.get(m, 2), m))


def speed_fits(clips: pd.DataFrame) -> dict[str, FitResult]:
    """C and the exponent for each motion apart (``"C[prescribed]"``, ...): clips made by
    different motions (a prescribed one, a simulation, real footage) have different C and
    are never pooled. No clips at all still gives ``"C"`` and ``"exponent"`` as no_data."""
    if not len(clips):
        return {"C": fit_speed_prefactor([]), "exponent": fit_speed_exponent([])}
    fits = {}
    for motion in motions(clips):
        group = clips[clips.motion == motion]

        def obs(err_column):
            return [SpeedObservation(r.v_m_s, getattr(r, err_column), r.l_eg_mm * 1e-3,
                                     r.l_eg_err_mm * 1e-3, label=r.scene)
                    for r in group.itertuples()]
        tag = f"{motion} clips"
        c = fit_speed_prefactor(obs("v_err_m_s"))
        stat_only = fit_speed_prefactor(obs("v_stat_err_m_s"))
        c.details["statistical_errors_only"] = stat_only.as_dict()
        c.details["motion"] = motion
        p = fit_speed_exponent(obs("v_err_m_s"))
        fits[f"C[{motion}]"] = replace(c, name=f"C ({tag})")
        fits[f"exponent[{motion}]"] = replace(p, name=f"exponent ({tag})",
                                              details={**p.details, "motion": motion})
    return fits


def collect(scenes: list[AnalyzedScene], *, sweep_end: str = "slip") -> ReportData:
    """Tables and fits for the report; failed scenes stay in ``scenes`` (and stacks)."""
    if sweep_end not in SWEEP_END_CHOICES:
        raise ValueError(f"sweep_end must be one of {sorted(SWEEP_END_CHOICES)}, got {sweep_end!r}")
    l_eg, measured, folds, sweeps, clips, stacks = {}, {}, [], [], [], []
    notes = []
    for s in scenes:
        if not s.ok:
            if s.kind == "stack":
                stacks.append(stack_row(s, None))
            continue
        l = l_eg_from_summary(s.summary, s.name)
        l_eg[s.name] = l
        m = measured_l_eg(s.summary, s.name)
        if needs_check(s, l.source):
            m = shape_check(s) or m
        if m is not None:
            measured[s.name] = m
        if s.kind == "stack":
            stacks.append(stack_row(s, l))
        if not l.success:
            notes.append(f"{s.name}: not scaled by l_eg ({l.message})")
            continue
        if s.kind == "fold":
            folds.append(fold_rows(s, l.l_eg_mm))
            row = sweep_row(s, l.l_eg_mm, sweep_end, l.err_mm)
            if row:
                sweeps.append(row)
                if not row["thickness_known"]:
                    notes.append(f"{s.name}: thickness not stated; its end is taken at the "
                                 "table (end height 0) in the slip threshold")
        elif s.kind == "unfold":
            row = clip_row(s, l)
            if row:
                clips.append(row)
    folds = pd.concat(folds, ignore_index=True) if folds else pd.DataFrame()
    sweeps, clips, stacks = pd.DataFrame(sweeps), pd.DataFrame(clips), pd.DataFrame(stacks)
    # an observation without a usable uncertainty cannot be weighted: left out, and said so
    if len(sweeps):
        bad = ~(sweeps.delta_err_over_l > 0)
        for name in sweeps.scene[bad]:
            notes.append(f"{name}: last stable gap has no uncertainty; left out of the mu fit")
        sweeps = sweeps[~bad].reset_index(drop=True)
    if len(clips):
        bad = ~((clips.v_err_m_s > 0) & (clips.v_m_s > 0) & (clips.l_eg_mm > 0))
        for name in clips.scene[bad]:
            notes.append(f"{name}: peak speed without a usable uncertainty; left out of the C fit")
        clips = clips[~bad].reset_index(drop=True)
    ends = [SweepEnd(r.delta_over_l, r.delta_err_over_l, r.end_height_over_l, r.ended,
                     label=r.scene) for r in sweeps.itertuples()] if len(sweeps) else []
    fits = {"mu": fit_mu(ends)}
    fits.update(speed_fits(clips))
    return ReportData(scenes, l_eg, measured, folds, sweeps, clips, stacks, fits, _dynamics(),
                      notes)
