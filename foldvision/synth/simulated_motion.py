"""The simulated unfolding as a motion for synthetic clips (``--motion simulated``).

:class:`SimulatedUnfolding` offers what :class:`~foldvision.synth.motion.PrescribedUnfolding`
offers (``peak_speed``, ``duration``, ``peak_time``, ``shape(t)``, ``tip(t)``), from one run
of :func:`foldvision.dynamics.simulate_unfolding`: the theory's fold just past the flip
released on a table with Coulomb friction, stepped until the tip lands and a little after.
Its C is the simulation's own, not chosen: a report must recover it from the clip.

Time 0 is the release. Between the simulation's steps (dt = 2e-3 sqrt(l_eg / g), ~0.1 ms
for l_eg = 2 cm, against a frame interval of ~0.7 ms) the nodes are interpolated linearly
in time; along the sheet, a cubic spline through the nodes in arc length (exact segment
lengths) gives the drawn curve. The tip velocity is the simulation's half-step velocity,
interpolated linearly. ``progress`` is t / duration, clamped to [0, 1] (the drawing only
uses it to tell a flat sheet from a loop).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.interpolate import CubicSpline

from ..dynamics import simulate_unfolding
from ..dynamics.study import REFERENCE, reference_delta
from ..theory.material import G
from .unfold_scenes import UnfoldFrames

#: the landing is shown for this long after the impact (units sqrt(l_eg / g))
PAST_IMPACT = 0.5


@dataclass(frozen=True)
class SimulatedUnfolding:
    """The simulated motion for a sheet of elasto-gravity length ``l_eg_m`` (metres).

    Positions in metres in the theory frame (lift-off of the initial fold at the origin,
    x along the table towards the fold's far side, y up from the lower layer's centreline).
    """

    l_eg_m: float
    n_free: int = 64
    dt: float = 2e-3
    mu: float = REFERENCE["mu"]
    g: float = G

    def __post_init__(self):
        if not (np.isfinite(self.l_eg_m) and self.l_eg_m > 0):
            raise ValueError(f"l_eg_m must be a positive length in metres, got {self.l_eg_m!r}")

    @cached_property
    def run(self):
        r = simulate_unfolding(delta=reference_delta(), n_free=self.n_free, dt=self.dt,
                               mu=self.mu, lower_length=REFERENCE["lower_length"],
                               record_every=self.dt, past_impact=PAST_IMPACT, t_max=60.0)
        if r.status != 0:
            raise ValueError(f"the unfolding simulation failed: {r.message}")
        return r

    @cached_property
    def _nodes(self):
        r = self.run
        times = np.array(sorted(r.frames))
        return times, np.stack([r.frames[t] for t in times])

    @property
    def time_scale(self) -> float:
        """sqrt(l_eg / g), s: the simulation's unit of time."""
        return float(np.sqrt(self.l_eg_m / self.g))

    @property
    def C(self) -> float:
        return float(self.run.peak_speed)

    @property
    def peak_speed(self) -> float:
        return self.C * np.sqrt(self.g * self.l_eg_m)

    @property
    def duration(self) -> float:
        """Release to impact, s."""
        return float(self.run.impact_time) * self.time_scale

    @property
    def peak_time(self) -> float:
        return float(self.run.peak_time) * self.time_scale

    def smooth_peak(self, band: float = 0.04) -> tuple[float, float]:
        """The peak of the simulated speed's smooth trend: (time in s, value / sqrt(g l_eg)),
        the vertex of a quadratic through the speeds within ``band`` of the largest (before
        the impact).

        The simulated tip speed carries a ~0.2% ripple of flexural waves (nothing in the model
        damps them) on a top that stays within 2% of v* for ~10 frames at 1069 fps, so the
        largest sample (``peak_time``, ``C``) lands on whichever ripple crest is highest: for
        l_eg = 7.9 mm it lies 1.6 frames after this vertex and 0.24% above its value. A
        camera's velocities (and foldvision.speed.peak, the same 4% band) measure the trend;
        the band's depth moves the vertex by ~0.3 frame and its value by ~0.05%."""
        r = self.run
        k = int(np.searchsorted(r.t_half, r.impact_time))
        t, v = r.t_half[:k], r.tip_speed[:k]
        sel = v >= (1.0 - band) * v.max()
        c = np.polyfit(t[sel], v[sel], 2)
        tv = float(-c[1] / (2.0 * c[0]))
        return tv * self.time_scale, float(np.polyval(c, tv))

    def smooth_peak_time(self, band: float = 0.04) -> float:
        """Time of the smooth trend's peak, s (see :meth:`smooth_peak`)."""
        return self.smooth_peak(band)[0]

    def _nodes_at(self, t: float) -> np.ndarray:
        times, nodes = self._nodes
        tau = float(np.clip(t / self.time_scale, times[0], times[-1]))
        k = int(np.clip(np.searchsorted(times, tau) - 1, 0, times.size - 2))
        w = (tau - times[k]) / (times[k + 1] - times[k])
        return (1 - w) * nodes[k] + w * nodes[k + 1]

    def lift_off_index(self, t: float) -> int:
        """The last node of the run lying on the table from the far end (peeling moves it)."""
        X = self._nodes_at(t)
        off = np.flatnonzero(X[:, 1] > 1e-9)
        return int(max(off[0] - 1, 0)) if off.size else X.shape[0] - 1

    def lift_off_x(self, t: float) -> float:
        """Where the sheet leaves the table at time t, m."""
        return float(self._nodes_at(t)[self.lift_off_index(t), 0]) * self.l_eg_m

    def shape(self, t: float, n_points: int = 600) -> dict[str, np.ndarray]:
        """The lifted sheet from its current lift-off point to the tip at time t (m).

        The lower layer behind the lift-off lies flat on the table (the drawing adds it).
        """
        X = self._nodes_at(t)
        nodes = X[min(self.lift_off_index(t), X.shape[0] - 3):]
        s_nodes = np.arange(nodes.shape[0]) * np.linalg.norm(nodes[1] - nodes[0])
        spline = CubicSpline(s_nodes, nodes, axis=0)
        s = np.linspace(0.0, s_nodes[-1], n_points)
        xy = spline(s)
        xy[:, 1] = np.maximum(xy[:, 1], 0.0)   # the spline dips below the table between a
        d = spline(s, 1)                        # node on it and a lifted one; the sheet can't
        p = float(np.clip(t / self.duration, 0.0, 1.0))
        return {"s": s * self.l_eg_m, "x": xy[:, 0] * self.l_eg_m, "y": xy[:, 1] * self.l_eg_m,
                "theta": np.arctan2(d[:, 1], d[:, 0]), "progress": p}

    def tip(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Tip position (x, y) and velocity (vx, vy) at times t (arrays, m and m/s)."""
        r = self.run
        t = np.atleast_1d(np.asarray(t, dtype=float)) / self.time_scale
        pos = np.column_stack([np.interp(t, r.t, r.tip[:, k]) for k in (0, 1)]) * self.l_eg_m
        v = np.column_stack([np.interp(t, r.t_half, r.tip_velocity[:, k]) for k in (0, 1)])
        return pos, v * np.sqrt(self.g * self.l_eg_m)

    def meta(self) -> dict:
        """What a scene records about the simulation under [meta]."""
        t_smooth, c_smooth = self.smooth_peak()
        return {"simulation_n_free": self.n_free, "simulation_dt": self.dt,
                "simulation_mu": self.mu, "simulation_delta_over_l": reference_delta(),
                "simulation_lower_length_over_l": REFERENCE["lower_length"],
                # the speed's smooth trend (its largest sample rides a ripple: smooth_peak)
                "C_smooth": c_smooth, "peak_time_smooth_s": t_smooth}


class SimulatedUnfoldFrames(UnfoldFrames):
    """:class:`UnfoldFrames` whose flat lower layer ends where the simulated sheet lifts off.

    The prescribed motion never peels: its lower layer ends at x = 0 for good. The simulated
    sheet peels back (the flipping loop pulls it up) and lands, so the leading flat run of
    the first drawn curve is cut at the current lift-off point. The drawing itself is
    :class:`UnfoldFrames`'s, untouched.
    """

    def _parts(self, t: float):
        first, second = super()._parts(t)
        lift_px = self._px(self.motion.lift_off_x(t), 0.0)[0]
        on_line = first[:, 1] == self.y0
        run = int(np.argmin(on_line)) if not on_line.all() else first.shape[0]
        keep = np.ones(first.shape[0], bool)
        keep[:run] = first[:run, 0] <= lift_px + 1e-6
        x_lift = self.motion.lift_off_x(t)
        if x_lift > 0:                      # landed ahead of x = 0: the flat run goes on
            ahead = np.arange(0.0, x_lift, 0.5 * self.mpp * 1e-3)
            flat_ahead = self._px(ahead, np.zeros_like(ahead))
            k = int(keep[:run].sum())
            return np.vstack([first[keep][:k], flat_ahead, first[keep][k:]]), second
        return first[keep], second


def make_motion(kind: str, l_eg_m: float, *, C: float | None = None):
    """``prescribed`` (C chosen, default 2.92) or ``simulated`` (C is the simulation's)."""
    from .motion import PrescribedUnfolding

    if kind == "prescribed":
        return PrescribedUnfolding(l_eg_m, C=2.92 if C is None else float(C))
    if kind == "simulated":
        if C is not None:
            raise ValueError("--C does not apply to --motion simulated: the simulation's "
                             "peak speed sets C")
        return SimulatedUnfolding(l_eg_m)
    raise ValueError(f"motion must be 'prescribed' or 'simulated', got {kind!r}")
