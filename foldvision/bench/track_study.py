"""Studies for ``foldvision bench track``: every frame of a clip searched with no prediction
(the cold search); other estimators of the peak's time t* against the one
:func:`~foldvision.speed.peak_speed` uses, on the prescribed motion; and t* on simulated
motions (:func:`simulated_peak_study`). t*'s truth is the definition's everywhere
(:mod:`foldvision.speed.peak`, "What t* is"), computed from the exact motion.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..speed import peak_speed, tip_velocity
from ..speed.peak import _asymmetry_shift, top_vertex
from ..synth.motion import PrescribedUnfolding
from ..synth.unfold_scenes import clip_times
from ..track import locate_tip
from ..track.layer import clip_table


def cold_search(frames, truth: pd.DataFrame) -> dict:
    """Every frame searched without a prediction (as the first frame, or one after the
    track is lost): the RMS error of the ends it reports measured, how many of those are
    more than 1 px off (a wrong end passed as measured), how many it flags uncertain."""
    # the tracker's own line (picks replaced where a frame gives none): a line from five
    # fixed frames without that retry put the tilted clip's layer where 11 ends were wrong
    table, why, _ = clip_table(frames)
    if table is None:
        raise ValueError(f"cold search: no lower layer found in the frames: {why}")
    e, uncertain = [], 0
    for f in frames:
        r = locate_tip(f.image, table)
        uncertain += r.status == "tip_uncertain"
        if r.ok:
            row = truth.iloc[f.index]
            e.append(float(np.hypot(r.xy[0] - row.tip_x_px, r.xy[1] - row.tip_y_px)))
    e = np.asarray(e)
    return {"cold_measured": int(e.size),
            "cold_rms_px": float(np.sqrt(np.mean(e ** 2))) if e.size else float("nan"),
            "cold_wrong_ok": int((e > 1.0).sum()), "cold_uncertain": int(uncertain)}


def _band_vertex(t, speed, ok, k: int, drop: float) -> float:
    """Vertex of a quadratic through the run of speeds within ``drop`` of speed[k]."""
    s = np.where(ok, speed, -np.inf)
    lo = hi = k
    while lo > 0 and s[lo - 1] >= s[k] * (1 - drop):
        lo -= 1
    while hi < t.size - 1 and s[hi + 1] >= s[k] * (1 - drop):
        hi += 1
    if hi - lo < 4:
        return float(t[k])
    c2, c1, _ = np.polyfit(t[lo:hi + 1] - t[k], speed[lo:hi + 1], 2)
    return float(t[k] - c1 / (2 * c2)) if c2 < 0 else float(t[k])


def _position_poly_peak(t, x, y, k: int, half: int, deg: int) -> float:
    """Time of the largest speed of one polynomial of position through frames k +- half."""
    lo, hi = max(0, k - half), min(t.size, k + half + 1)
    tt = t[lo:hi] - t[k]
    cx, cy = np.polyfit(tt, x[lo:hi], deg), np.polyfit(tt, y[lo:hi], deg)
    u = np.linspace(tt[0], tt[-1], 2001)
    sp = np.hypot(np.polyval(np.polyder(cx), u), np.polyval(np.polyder(cy), u))
    return float(t[k] + u[int(np.argmax(sp))])


def prescribed_peak(motion: PrescribedUnfolding) -> tuple[float, float]:
    """(t*, v*) of a prescribed motion by the definition :func:`peak_speed` estimates (the
    vertex of the quadratic through the exact speed's top 4%, sampled densely up to the
    impact). It lies 0.1-0.26 frames before the closed-form maximum at 1069-1397 fps (the
    top is skewed: the speed rises slowly and falls faster towards the impact)."""
    # 4001 samples: within 0.001 frame at 1397 fps of 20001 (measured), in 0.1 s
    t = np.linspace(0.0, motion.duration, 4001)
    return top_vertex(t, np.hypot(*motion.tip(t)[1].T))


def flight_layouts(motion: PrescribedUnfolding, fps: float):
    """(layout, times, exact tip positions) of the flight, sampled at ``fps``: the whole
    unfolding, and the 70-frame layout of the sample clips."""
    for layout in ("whole", "70 frames"):
        t = np.arange(int(motion.duration * fps)) / fps if layout == "whole" else \
            clip_times(motion, fps, 70)
        t = t[t < motion.duration]
        yield layout, t, motion.tip(t)[0]


def peak_layouts(motion: PrescribedUnfolding, fps: float, before=(9.3, 20, 40)):
    """(layout, times): the flight from ``b`` frames before the peak to
    the impact, for each b, and the whole unfolding (the 70-frame layout of the sample clips
    has the peak 9.3 frames after its first frame)."""
    for b in before:
        t = motion.peak_time - b / fps + np.arange(int((motion.duration - motion.peak_time)
                                                       * fps + b) + 1) / fps
        yield f"peak {b:g} frames in", t[t < motion.duration]
    yield "whole", np.arange(int(motion.duration * fps)) / fps


def _poly_peak(t, x, y, pos, centre: float, p: int):
    """t* of one degree-p polynomial of (x, y) over ``pos`` (the speed's local maximum
    nearest ``centre``), and the linear weights of t* on x and on y (first order:
    t* is a root of g = v . a, so dt* = -(a . dv + v . da) / g'). NaN: no maximum inside."""
    dt = t[pos] - centre
    hs = float(np.abs(dt).max())
    u = dt / hs
    V = u[:, None] ** np.arange(p + 1)
    W = np.linalg.solve(V.T @ V, V.T)                   # coefficients in u from positions
    c = np.stack([W @ x[pos], W @ y[pos]])
    q = np.arange(p + 1.0)

    def rows(z, n):            # n-th derivative in u of each power, at the points z
        z = np.atleast_1d(np.asarray(z, float))[:, None]
        f = np.prod([q - i for i in range(n)], axis=0) if n else np.ones_like(q)
        return f * np.where(q >= n, z ** np.maximum(q - n, 0), 0.0)
    grid = np.linspace(u.min(), u.max(), 2001)
    s2 = np.sum((c @ rows(grid, 1).T) ** 2, axis=0)
    inner = np.flatnonzero((s2[1:-1] >= s2[:-2]) & (s2[1:-1] > s2[2:])) + 1
    if not inner.size:
        return float("nan"), None
    z = grid[inner[np.argmin(np.abs(grid[inner]))]]
    for _ in range(5):                                  # Newton on g = v . a
        v, a, j = (c @ rows(z, n)[0] for n in (1, 2, 3))
        dg = a @ a + v @ j
        if not dg < 0:
            return float("nan"), None
        z = z - (v @ a) / dg
    d1, d2 = rows(z, 1)[0], rows(z, 2)[0]
    v, a, j = c @ d1, c @ d2, c @ rows(z, 3)[0]
    dg = a @ a + v @ j
    L = np.stack([-(a[k] * d1 + v[k] * d2) @ W / dg for k in (0, 1)]) * hs
    return float(centre + z * hs), L


def peak_time_floor(t, x, y, t_star: float, sigma: float, *, degrees=(3, 4, 5, 6),
                    half_widths=(8, 12, 16, 20, 25, 32, 40, 50, 64, 80, 100)) -> dict:
    """The least root-mean-square error of t* that one polynomial of the positions can
    reach on these frames, the window and degree chosen knowing the truth (an oracle):
    its bias from the exact positions ``x, y`` (peak at ``t_star``), its noise from the
    first-order weights for white noise ``sigma`` (each coordinate). What no estimator of
    this family can beat on such a clip."""
    dtf = float(np.median(np.diff(t)))
    best = {"rms_frames": float("inf")}
    for p in degrees:
        for h in half_widths:
            pos = np.flatnonzero(np.abs(t - t_star) <= (h + 0.5) * dtf)
            if pos.size < p + 4:
                continue
            est, L = _poly_peak(t, x, y, pos, t_star, p)
            if L is None:
                continue
            bias, sd = (est - t_star) / dtf, sigma * float(np.sqrt(np.sum(L ** 2))) / dtf
            rms = float(np.hypot(bias, sd))
            if rms < best["rms_frames"]:
                best = {"rms_frames": rms, "bias_frames": bias, "noise_frames": sd, "degree": p,
                        "half_width": h, "frames": int(pos.size)}
    return best


def peak_time_study(noises_px=(0.02, 0.05, 0.1), *, seeds: int = 20, n_boot: int = 100,
                    l_eg_mm: float = 22.0, fps: float = 1397.0, mm_per_px: float = 0.268,
                    before=(9.3, 20, 40)) -> pd.DataFrame:
    """t* of :func:`peak_speed` on exact positions of the flight with white noise added,
    the flight starting ``before`` frames ahead of the peak (9.3: the sample clips) or the
    whole unfolding: its RMS error and mean (bias) in frames, how often its 95% interval
    holds the truth and the interval's mean width, against

    * ``floor``: :func:`peak_time_floor`, the least error of one polynomial of the positions
      with the window and degree chosen knowing the truth, and that oracle fit measured on
      the same draws (``oracle_poly``);
    * ``band8%_m6`` / ``band8%_m10``: the vertex through the speeds within 8%, the
      velocity's half-window forced to 6 or 10 frames;
    * ``posquartic_20``: one quartic of position through the 41 frames about the peak;
    * ``band4%_cubic``: the maximum of a cubic through the same band as ``peak_speed``.
    """
    motion = PrescribedUnfolding(l_eg_mm * 1e-3)
    t_def = prescribed_peak(motion)[0]          # the definition's t*, not the maximum
    rows = []
    for layout, t in peak_layouts(motion, fps, before):
        pos = motion.tip(t)[0] * 1e3
        for sigma in noises_px:
            s_mm = sigma * mm_per_px
            floor = peak_time_floor(t, pos[:, 0], pos[:, 1], t_def, s_mm)
            oracle = np.flatnonzero(np.abs(t - t_def)
                                    <= (floor["half_width"] + 0.5) / fps)
            errs: dict[str, list] = {}
            hit, width = 0, []
            for seed in range(seeds):
                rng = np.random.default_rng(300 + seed)
                x = pos[:, 0] + rng.normal(0, s_mm, t.size)
                y = pos[:, 1] + rng.normal(0, s_mm, t.size)
                vel = tip_velocity(t, x, y)
                pk = peak_speed(vel, n_boot=n_boot, rng=seed)
                hit += pk.t_star_ci[0] <= t_def <= pk.t_star_ci[1]
                width.append((pk.t_star_ci[1] - pk.t_star_ci[0]) * fps)
                got = {"peak_speed": pk.t_star,
                       "oracle_poly": _poly_peak(t, x, y, oracle, t_def,
                                                 floor["degree"])[0],
                       "posquartic_20": _position_poly_peak(t, x, y, pk.index, 20, 4)}
                fly = np.isfinite(vel.vx) & ~vel.contact & vel.centred
                got["band4%_cubic"] = pk.t_star + _asymmetry_shift(t, vel.speed, fly,
                                                                   vel.window, pk.t_star)
                for m in (6, 10):
                    v = tip_velocity(t, x, y, window=m)
                    ok = np.isfinite(v.speed) & v.centred
                    k = int(np.argmax(np.where(ok, v.speed, -np.inf)))
                    got[f"band8%_m{m}"] = _band_vertex(t, v.speed, ok, k, 0.08)
                for name, ts in got.items():
                    errs.setdefault(name, []).append((ts - t_def) * fps)
            base = {"layout": layout, "noise_px": sigma, "draws": seeds,
                    "floor_rms_frames": floor["rms_frames"],
                    "floor_fit": f"degree {floor['degree']}, {floor['frames']} frames"}
            for name, e in errs.items():
                e = np.asarray(e, float)
                rows.append({**base, "method": name,
                             "t_star_rms_frames": float(np.sqrt(np.nanmean(e ** 2))),
                             "t_star_bias_frames": float(np.nanmean(e)),
                             "failed": int(np.isnan(e).sum()),
                             "ci_coverage": hit / seeds if name == "peak_speed" else np.nan,
                             "ci_width_frames": float(np.mean(width))
                             if name == "peak_speed" else np.nan})
    return pd.DataFrame(rows)


def peak_time_summary(study: pd.DataFrame) -> str:
    """The study as printed by ``foldvision bench track``: t* RMS error per method, the
    floor, and the coverage and width of :func:`peak_speed`'s 95% interval."""
    rms = study.pivot_table(index=["layout", "noise_px"], columns="method",
                            values="t_star_rms_frames", sort=False)
    ours = study[study.method == "peak_speed"].set_index(["layout", "noise_px"])
    rms["floor"] = ours["floor_rms_frames"]
    rms["ci_coverage"] = ours["ci_coverage"]
    rms["ci_width"] = ours["ci_width_frames"]
    n = int(study.draws.iloc[0]) if len(study) else 0
    return ("\nt* on exact positions of the flight with white noise added (l_eg 22 mm, 1397 "
            f"fps, {n} draws): RMS error (frames) of peak_speed and of other estimators; "
            "floor: the least RMS error of one polynomial of the positions, window and degree "
            "chosen knowing the truth; ci_*: how often peak_speed's 95% interval holds the "
            "truth, and its mean width (frames)\n"
            + rms.to_string(float_format=lambda v: f"{v:.2f}"))


def simulated_peak_study(mus=(0.1, 0.3, 0.5), l_egs_mm=(8.0, 22.0, 34.0), fps=(1069.0, 1397.0),
                         before=(3.4, 5.6, 9.3), noises_px=(0.0, 0.03, 0.08), *, seeds: int = 4,
                         n_boot: int = 100, px_per_l_eg: float = 56.5) -> pd.DataFrame:
    """t* of :func:`peak_speed` on simulated unfoldings (the rod simulation with Coulomb
    friction ``mu``, whose tops are flat and rippled), against the definition computed from
    the simulation's own speeds (:meth:`SimulatedUnfolding.smooth_peak`, the vertex of the
    quadratic through the top 4%): exact tip positions at the frames of a flight that starts
    ``before`` frames ahead of that peak and runs to the impact, white noise of each size
    added (px, each coordinate; ``px_per_l_eg`` pixels per l_eg, the simulated sample clips'
    scale). One row per (mu, l_eg, fps, before, noise): error per draw, whether the 95%
    interval held the truth, its width, and whether the band was cut or had no vertex."""
    from ..synth.simulated_motion import SimulatedUnfolding

    rows = []
    runs = {}
    for mu in mus:
        for l_mm in l_egs_mm:
            m = SimulatedUnfolding(l_mm * 1e-3, mu=mu)
            if mu in runs:                       # the run is dimensionless: l_eg scales it
                m.__dict__["run"] = runs[mu]
            runs[mu] = m.run
            t_def = m.smooth_peak_time()
            s_mm = l_mm / px_per_l_eg
            for f in fps:
                for b in before:
                    t = t_def - b / f + np.arange(int((m.duration - t_def) * f + b) + 1) / f
                    t = t[t < m.duration]
                    pos = m.tip(t)[0] * 1e3
                    for sigma in noises_px:
                        for seed in range(seeds if sigma > 0 else 1):
                            rng = np.random.default_rng(500 + seed)
                            x = pos[:, 0] + rng.normal(0, sigma * s_mm, t.size)
                            y = pos[:, 1] + rng.normal(0, sigma * s_mm, t.size)
                            pk = peak_speed(tip_velocity(t, x, y), n_boot=n_boot, rng=seed)
                            rows.append({
                                "mu": mu, "l_eg_mm": l_mm, "fps": f, "before": b,
                                "noise_px": sigma, "seed": seed,
                                "t_star_err_frames": (pk.t_star - t_def) * f,
                                "ci_holds": bool(pk.t_star_ci[0] <= t_def <= pk.t_star_ci[1]),
                                "ci_width_frames": (pk.t_star_ci[1] - pk.t_star_ci[0]) * f,
                                "cut": pk.t_star_cut, "vertex": pk.t_star_vertex,
                                "v_star_err_pct": 100 * (pk.v_star / 1e3
                                                         / (m.smooth_peak()[1]
                                                            * np.sqrt(m.g * m.l_eg_m)) - 1)})
    return pd.DataFrame(rows)


def simulated_peak_summary(study: pd.DataFrame) -> str:
    """The simulated t* study by layout and noise: RMS error, the share within one frame,
    the interval's coverage and median width (frames), and |v*| error's largest (%)."""
    g = study.groupby(["before", "noise_px"])
    out = pd.DataFrame({
        "draws": g.size(),
        "t_star_rms_frames": g.t_star_err_frames.apply(lambda e: float(np.sqrt(np.mean(e ** 2)))),
        "within_1_frame": g.t_star_err_frames.apply(lambda e: float(np.mean(np.abs(e) <= 1))),
        "ci_coverage": g.ci_holds.mean(), "ci_width_median": g.ci_width_frames.median(),
        "cut": g.cut.mean(), "no_vertex": g.vertex.apply(lambda v: float(np.mean(~v))),
        "v_star_abs_err_max_pct": g.v_star_err_pct.apply(lambda e: float(np.abs(e).max()))})
    return ("\nt* on simulated unfoldings (mu, l_eg and fps varied; the flight starts `before` "
            "frames ahead of the definition's peak) against the definition from the "
            "simulation's own speeds\n" + out.to_string(float_format=lambda v: f"{v:.2f}"))
