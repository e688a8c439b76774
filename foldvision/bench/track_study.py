"""Two studies for ``foldvision bench track``: every frame of a clip searched with no
prediction (the cold search), and other estimators of the peak's time t* against the one
:func:`~foldvision.speed.peak_speed` uses."""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..speed import peak_speed, tip_velocity
from ..synth.motion import PrescribedUnfolding
from ..synth.unfold_scenes import clip_times
from ..track import find_unfold_table, locate_tip


def cold_search(frames, truth: pd.DataFrame) -> dict:
    """Every frame searched without a prediction (as the first frame, or one after the
    track is lost): the RMS error of the ends it reports measured, how many of those are
    more than 1 px off (a wrong end passed as measured), how many it flags uncertain."""
    n = len(frames)
    picks = [frames[int(i)].image for i in np.unique(np.linspace(0, n - 1, min(n, 5)).round())]
    table, _ = find_unfold_table(picks)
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


def flight_layouts(motion: PrescribedUnfolding, fps: float):
    """(layout, times, exact tip positions) of the flight, sampled at ``fps``: the whole
    unfolding, and the 70-frame layout of the sample clips."""
    for layout in ("whole", "70 frames"):
        t = np.arange(int(motion.duration * fps)) / fps if layout == "whole" else \
            clip_times(motion, fps, 70)
        t = t[t < motion.duration]
        yield layout, t, motion.tip(t)[0]


def peak_time_study(noises_px=(0.02, 0.05, 0.1), *, seeds: int = 20, l_eg_mm: float = 22.0,
                    fps: float = 1397.0, mm_per_px: float = 0.268) -> pd.DataFrame:
    """Other estimators of t* against the one :func:`peak_speed` uses, on exact positions
    of the flight with white noise added (the whole unfolding and the 70-frame layout,
    whose peak is 10 frames from the first): RMS error and mean (bias) in frames.

    * ``peak_speed``: the quadratic vertex through the speeds within 4% of the largest,
      the velocity's window chosen for the speed;
    * ``band8%_m6`` / ``band8%_m10``: the same through 8%, with the velocity's half-window
      forced to 6 or 10 frames (less noise in the speeds, more smoothing);
    * ``posquartic_20``: one quartic of position through the 41 frames about the peak.
    """
    motion = PrescribedUnfolding(l_eg_mm * 1e-3)
    rows = []
    for layout, t, pos in flight_layouts(motion, fps):
        for sigma in noises_px:
            errs: dict[str, list] = {}
            for seed in range(seeds):
                rng = np.random.default_rng(300 + seed)
                x = pos[:, 0] * 1e3 + rng.normal(0, sigma * mm_per_px, t.size)
                y = pos[:, 1] * 1e3 + rng.normal(0, sigma * mm_per_px, t.size)
                pk = peak_speed(tip_velocity(t, x, y), n_boot=0)
                got = {"peak_speed": pk.t_star,
                       "posquartic_20": _position_poly_peak(t, x, y, pk.index, 20, 4)}
                for m in (6, 10):
                    v = tip_velocity(t, x, y, window=m)
                    ok = np.isfinite(v.speed) & v.centred
                    k = int(np.argmax(np.where(ok, v.speed, -np.inf)))
                    got[f"band8%_m{m}"] = _band_vertex(t, v.speed, ok, k, 0.08)
                for name, ts in got.items():
                    errs.setdefault(name, []).append((ts - motion.peak_time) * fps)
            for name, e in errs.items():
                rows.append({"layout": layout, "noise_px": sigma, "method": name,
                             "t_star_rms_frames": float(np.sqrt(np.mean(np.square(e)))),
                             "t_star_bias_frames": float(np.mean(e))})
    return pd.DataFrame(rows)
