"""The report's figures: each function draws on given axes (or new ones) and returns them.

Every figure's data (points and theory curves) are also returned as DataFrames, which the
report writes beside the PNG as CSV, so a figure can be redrawn in any tool.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pandas as pd

G = 9.81
PAPER_MU = 0.28
PAPER_C = 2.92


def _axes(ax, n=1, size=(6.4, 4.4)):
    import matplotlib.pyplot as plt

    if ax is not None:
        return ax
    fig, axes = plt.subplots(1, n, figsize=(size[0] * n, size[1]), squeeze=False)
    return axes[0] if n > 1 else axes[0][0]


@lru_cache(maxsize=1)
def theory_points() -> dict:
    """The thresholds used on the figures (thin sheet), computed, not typed in."""
    from ..theory import flat_end, flip, scaling_prefactor, slip

    fl, fe, sl = flip(), flat_end(), slip(PAPER_MU)
    return {"delta_minus": fl.delta, "b_minus": fl.b, "H_minus": fl.H, "mu_flip": fl.friction_ratio,
            "delta_plus": fe.delta, "b_plus": fe.b, "delta_slip_paper": sl.delta,
            "C_scaling": scaling_prefactor()}


@lru_cache(maxsize=1)
def theory_branch() -> pd.DataFrame:
    """H and b along the fold family between delta_- and delta_+ (and the pulling side)."""
    from ..theory import fold_branch

    t = fold_branch(ds_max=0.03, b_min=2.6).table
    df = pd.DataFrame({k: np.asarray(t[k]) for k in ("delta", "H", "b", "regime", "friction_ratio")})
    keep = (df.regime == "fold") | ((df.regime == "pulling") & (df.delta > 0.9))
    return df[keep].sort_values("delta").reset_index(drop=True)


def _slip_band(mu_fit):
    """Gaps of the slip threshold over the fitted mu's interval (thin sheet), or None."""
    from ..theory import slip

    if mu_fit is None or mu_fit.ci is None:
        return None
    lo, hi = mu_fit.ci
    hi = min(hi, theory_points()["mu_flip"])
    return slip(hi).delta, slip(lo).delta


def fold_shapes(folds: pd.DataFrame, mu_fit=None, axes=None):
    """Paper fig. 2c: H / l_eg and b / l_eg against delta / l_eg, theory and friction band."""
    axes = _axes(axes, 2)
    tp, br = theory_points(), theory_branch()
    band = _slip_band(mu_fit)
    for ax, q, label in ((axes[0], "H", "H / l_eg"), (axes[1], "b", "b / l_eg")):
        for regime, ls in (("fold", "-"), ("pulling", ":")):
            d = br[br.regime == regime]
            ax.plot(d.delta, d[q], "k", ls=ls, lw=1.2,
                    label="theory (heavy elastica)" if regime == "fold" else "theory, pulling side")
        ax.axvline(tp["delta_minus"], color="tab:red", lw=0.8, ls="--", label="delta_- (flip)")
        ax.axvline(tp["delta_plus"], color="tab:blue", lw=0.8, ls="--", label="delta_+ (flat end)")
        ax.axvline(tp["delta_slip_paper"], color="tab:orange", lw=0.8, ls=":",
                   label=f"slip at mu = {PAPER_MU} (paper)")
        if band is not None:
            ax.axvspan(*band, color="tab:orange", alpha=0.25, label="slip, fitted mu (95%)")
        if len(folds):
            # sweeps filmed at the same gaps land on the same points: open markers of a
            # shape and size each, so that one sweep's points do not hide another's
            for k, (name, d) in enumerate(folds.groupby("scene", sort=True)):
                ax.errorbar(d.delta_over_l, d[f"{q}_over_l"], xerr=d.delta_err_over_l,
                            yerr=d[f"{q}_err_over_l"], fmt="osD^v<>p"[k % 8], ms=9 - 1.2 * (k % 4),
                            mfc="none", mew=1.1, capsize=2, label=name)
        ax.set_xlabel("delta / l_eg")
        ax.set_ylabel(label)
        ax.set_xlim(0.9, 2.65)
    axes[0].legend(fontsize=7, loc="best")
    axes[0].set_title("Fold height against gap")
    axes[1].set_title("Free length against gap")
    theory = br[["delta", "H", "b", "regime", "friction_ratio"]]
    return axes, theory


def thresholds(sweeps: pd.DataFrame, mu_fit=None, ax=None):
    """Paper fig. 2d: each sweep's last stable gap against its l_eg, with the thresholds."""
    ax = _axes(ax)
    tp = theory_points()
    ax.axhline(tp["delta_minus"], color="tab:red", ls="--", lw=1, label="delta_- (flip)")
    ax.axhline(tp["delta_plus"], color="tab:blue", ls="--", lw=1, label="delta_+ (flat end)")
    ax.axhline(tp["delta_slip_paper"], color="tab:orange", ls=":", lw=1,
               label=f"slip, mu = {PAPER_MU} (paper)")
    band = _slip_band(mu_fit)
    if band is not None:
        ax.axhspan(*band, color="tab:orange", alpha=0.25, label="slip, fitted mu (95%)")
    if len(sweeps):
        pt = sweeps[sweeps.ended == "slipped"]
        lb = sweeps[sweeps.ended != "slipped"]
        ax.errorbar(pt.l_eg_mm, pt.delta_over_l, yerr=pt.delta_err_over_l, fmt="o", capsize=3,
                    color="k", label="last stable gap")
        if len(lb):
            ax.errorbar(lb.l_eg_mm, lb.delta_over_l, yerr=lb.delta_err_over_l, fmt="^",
                        capsize=3, color="grey", label="never slipped (bounds mu from below)")
        ax.set_xscale("log")
        from matplotlib.ticker import LogLocator, ScalarFormatter

        ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_minor_formatter(ScalarFormatter())
        ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.set_xlabel("l_eg [mm]")
    ax.set_ylabel("gap / l_eg")
    ax.set_ylim(1.0, 2.7)
    ax.legend(fontsize=7, loc="upper left", ncol=2)
    ax.set_title("Thresholds against l_eg")
    return ax


def _bound_curves(kind: str, x: np.ndarray) -> pd.DataFrame:
    from ..theory import disc_fold_bounds, strip_fold_bounds

    f = strip_fold_bounds if kind == "strip" else disc_fold_bounds
    b = [f(v) for v in x]
    return pd.DataFrame({"x": x, "lower": [v.lower for v in b], "upper": [v.upper for v in b],
                         "n_min": [v.n_min for v in b], "n_max": [v.n_max for v in b]})


def fold_counts(stacks: pd.DataFrame, axes=None):
    """Paper figs. 3c, 3d: fold count against L / l_eg (strips) and R / l_eg (discs)."""
    axes = _axes(axes, 2)
    curves = {}
    for ax, kind, col, label in ((axes[0], "strip", "L_over_l", "L / l_eg"),
                                 (axes[1], "disc", "R_over_l", "R / l_eg")):
        x = np.linspace(1.0, 60.0, 400) if kind == "strip" else np.geomspace(1.0, 60.0, 400)
        c = _bound_curves(kind, x)
        curves[kind] = c
        ax.fill_between(c.x, c.lower, c.upper, color="tab:green", alpha=0.2,
                        label="theory: between l/l_+ and l/l_- folds")
        ax.step(c.x, c.n_min, where="post", color="tab:green", lw=0.8, ls="--", label="integer bounds")
        ax.step(c.x, c.n_max, where="post", color="tab:green", lw=0.8, ls="--")
        d = stacks[np.isfinite(stacks[col])] if len(stacks) and col in stacks else stacks.iloc[0:0]
        got = d[np.isfinite(d.n_folds)] if len(d) else d
        miss = d[~np.isfinite(d.n_folds)] if len(d) else d
        if len(got):
            ax.plot(got[col], got.n_folds, "ko", label="measured", zorder=5)
            for _, r in got.iterrows():
                ax.annotate(str(r.scene), (r[col], r.n_folds), textcoords="offset points",
                            xytext=(6, -10), fontsize=7)
        for _, r in miss.iterrows():
            ax.axvline(r[col], color="grey", lw=0.8, ls=":")
            ax.annotate(f"{r.scene}: no count", (r[col], 0.02), rotation=90, fontsize=6,
                        color="grey", va="bottom", ha="right", xycoords=("data", "axes fraction"))
        ax.set_xlabel(label)
        ax.set_ylabel("number of folds")
        ax.set_ylim(0, None)
        ax.legend(fontsize=7, loc="upper left")
    axes[0].set_title("Strips (side view)")
    axes[1].set_title("Discs (top view)")
    theory = pd.concat([c.assign(kind=k) for k, c in curves.items()], ignore_index=True)
    return axes, theory


#: marker and colour of each clip family on fig. 4b (others cycle through MARKERS)
FAMILY_STYLE = {"prescribed": ("o", "tab:red"), "simulated": ("s", "tab:blue"),
                "filmed": ("D", "k")}
MARKERS = (("^", "tab:green"), ("v", "tab:brown"), ("P", "tab:olive"))


def peak_speed(clips: pd.DataFrame, groups=(), dynamics: dict | None = None, axes=None):
    """Paper fig. 4b: peak unfolding speed against l_eg, theory and a fit per clip family;
    beside it each clip's C = v* / sqrt(g l_eg), where families and references separate.

    ``groups``: (motion, C fit, exponent fit) per family (:meth:`ReportData.speed_groups`);
    each family gets its own markers, fit line and band, never a pooled one.
    """
    axes = _axes(axes, 2)
    ax, axc = axes
    tp = theory_points()
    hi = max(40.0, float(clips.l_eg_mm.max()) * 1.25) if len(clips) else 60.0
    l = np.linspace(0.0, hi, 300)
    root = np.sqrt(G * l * 1e-3)
    refs = [(tp["C_scaling"], 0.0, "k", "--", f"energy scaling, C = {tp['C_scaling']:.3f}"),
            (PAPER_C, 0.0, "tab:purple", ":", f"paper's experiments, C = {PAPER_C}")]
    if dynamics and dynamics.get("C"):
        c, e = float(dynamics["C"]), float(dynamics.get("C_err") or 0.0)
        refs.append((c, e, "tab:cyan", "-.", f"simulated dynamics, C = {c:.3f} ± {e:.3f}"))
    curves = {"l_eg_mm": l}
    # references on top of the fits (zorder), dashed and thicker: a fit that agrees with
    # one must not hide it
    for c, e, colour, ls, label in refs:
        ax.plot(l, c * root, color=colour, ls=ls, lw=1.6, zorder=4, label=label)
        axc.axhline(c, color=colour, ls=ls, lw=1.6, zorder=4)
        # named on the line itself: a legend here would sit on one of the lines
        axc.annotate(label, (0.01, c), xycoords=("axes fraction", "data"), xytext=(0, 3),
                     textcoords="offset points", fontsize=7, color=colour, va="bottom")
        if e:
            axc.axhspan(c - e, c + e, color=colour, alpha=0.25, lw=0)
        curves[f"v_C_{c:.4f}_m_s"] = c * root
    extra = iter(MARKERS * 4)
    for motion, C_fit, _ in groups:
        marker, colour = FAMILY_STYLE.get(motion) or next(extra)
        d = clips[clips.motion == motion] if motion is not None and len(clips) else clips
        tag = motion or "all"
        if C_fit is not None and C_fit.success:
            lab = f"fit, {tag}: C = {C_fit.estimate:.3f} [{C_fit.ci[0]:.3f}, {C_fit.ci[1]:.3f}]"
            ax.plot(l, C_fit.estimate * root, color=colour, lw=1.0, zorder=3, label=lab)
            ax.fill_between(l, C_fit.ci[0] * root, C_fit.ci[1] * root, color=colour,
                            alpha=0.15, lw=0)
            axc.axhspan(*C_fit.ci, color=colour, alpha=0.18, lw=0)
            curves[f"v_fit_{tag}_m_s"] = C_fit.estimate * root
        if len(d):
            ax.errorbar(d.l_eg_mm, d.v_m_s, xerr=d.l_eg_err_mm, yerr=d.v_err_m_s, fmt=marker,
                        color=colour, mfc="white", mew=1.3, ms=6, capsize=3, zorder=5,
                        label=f"measured v*, {tag} clips ({len(d)})")
            rel = np.hypot(d.v_err_m_s / d.v_m_s, 0.5 * d.l_eg_err_mm / d.l_eg_mm)
            axc.errorbar(d.l_eg_mm, d.C, yerr=d.C * rel, fmt=marker, color=colour, mfc="white",
                         mew=1.3, ms=6, capsize=3, zorder=5)
    ax.set_xlabel("l_eg [mm]")
    ax.set_ylabel("peak tip speed v* [m/s]")
    ax.set_xlim(0, hi)
    ax.set_ylim(0, None)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("Unfolding speed against l_eg")
    axc.set_xlabel("l_eg [mm]")
    axc.set_ylabel("C = v* / sqrt(g l_eg)")
    axc.set_xlim(0, hi)
    lo_c = min([r[0] for r in refs] + (list(clips.C) if len(clips) else []))
    hi_c = max([r[0] for r in refs] + (list(clips.C) if len(clips) else []))
    axc.set_ylim(lo_c - 0.1 * (hi_c - lo_c) - 0.05, hi_c + 0.12 * (hi_c - lo_c) + 0.05)
    axc.set_title("Prefactor of each clip (markers, bands: as on the left)")
    return axes, pd.DataFrame(curves)


def _short(label: str, width: int = 22) -> str:
    return label if len(label) <= width else label[:width - 1] + "…"


def bench(df: pd.DataFrame, axes=None):
    """Error against run time: one panel per bench (its own error), one line per method.

    Points of a method are joined in order of resolution where there is one (``n``), else
    drawn unjoined (the fold kernel's option sets are alternatives, not a sequence).
    """
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    import matplotlib.pyplot as plt

    panels = list(dict.fromkeys(df.panel))
    if axes is None:
        # two a row: four panels in one row of a 1250 px page would print at 6 px text
        cols = min(2, len(panels))
        rows = -(-len(panels) // cols)
        fig, grid = plt.subplots(rows, cols, figsize=(6.4 * cols, 4.6 * rows), squeeze=False)
        for extra_ax in grid.ravel()[len(panels):]:
            extra_ax.set_visible(False)
        axes = grid.ravel()[:len(panels)]
    axes = np.atleast_1d(axes)
    for ax, panel in zip(axes, panels):
        d_panel = df[df.panel == panel]
        # a resolution sequence is joined; alternatives (option sets, (n, dt) pairs) are not
        joined = panel.startswith("fold thresholds")
        labelled = joined or panel.startswith("unfolding")
        series = "series" in d_panel and d_panel["series"].notna().any()
        for method, d in d_panel.groupby("method", sort=False):
            order = "n" if "n" in d and d["n"].notna().all() else "time_s"
            d = d.sort_values(order)
            if series:
                # alternatives (option sets): a marker each, filled and open for the series
                b, o = (d[d["series"] == k] for k in d["series"].drop_duplicates()[:2])
                line = ax.loglog(b.time_s * 1e3, np.maximum(b.error, 1e-16), "o", ms=6,
                                 label=_short(str(method), 34))[0]
                ax.loglog(o.time_s * 1e3, np.maximum(o.error, 1e-16), "o", ms=6,
                          mfc="none", color=line.get_color())
                continue
            err = np.maximum(d.error.to_numpy(float), 1e-16)
            ax.loglog(d.time_s * 1e3, err, "o-" if joined else "o", ms=5, label=method)
            if labelled:
                for t, e, lab in zip(d.time_s * 1e3, err, d.label):
                    ax.annotate(_short(str(lab)), (t, e), textcoords="offset points",
                                xytext=(4, 3), fontsize=6.5)
        # a narrow time range gets only minor log ticks; label 1-2-5 ticks plainly instead
        ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.margins(x=0.25, y=0.15)
        kind = "CPU time"
        if "time_is" in d_panel and d_panel["time_is"].notna().any():
            kind = str(d_panel["time_is"].dropna().iloc[0])
        ax.set_xlabel(f"{kind} [ms]" + (" per frame" if not labelled else ""))
        ax.set_ylabel(str(d_panel.error_is.iloc[0]))
        if series:
            # headroom above the points for the option sets' legend (log axis: a factor)
            lo, hi = ax.get_ylim()
            ax.set_ylim(lo, hi * 6.0)
            ax.legend(fontsize=6.5, loc="upper left", ncol=2)
        else:
            ax.legend(fontsize=7, loc="best")
        ax.set_title(panel, fontsize=10)
    return axes


def save(ax_or_axes, dpi: int = 110) -> bytes:
    """PNG bytes of the figure holding these axes (the caller writes them atomically)."""
    import io

    import matplotlib.pyplot as plt

    ax = ax_or_axes[0] if isinstance(ax_or_axes, (list, tuple, np.ndarray)) else ax_or_axes
    fig = ax.figure
    fig.tight_layout()
    buf = io.BytesIO()
    # no timestamps or software tags: the same data give the same bytes
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()
