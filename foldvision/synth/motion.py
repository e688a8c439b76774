"""A prescribed unfolding motion with its tip velocity in closed form.

Until the rod dynamics (:mod:`foldvision.dynamics`) provides trajectories, synthetic
unfolding clips follow this motion. It is kinematics, not mechanics: smooth, monotone,
released from rest, with the peak tip speed set to ``v* = C sqrt(g l_eg)`` for a chosen C so
that a report can be checked to recover C.

Shape. The fold at the flip threshold (theta_f(s), free length b_-) opens by scaling its
tangent angle: ``theta(s, p) = (1 - p) theta_f(s)`` for progress p from 0 (the fold) to 1
(flat on the table, the tip at x = +b_-). The lift-off point stays put; the sheet never goes
below the table (checked in the tests); the tip sweeps over the top, as in the paper's
chronophotograph.

Time law. ``p = P(t / T)`` with ``P(tau) = (1 - cos(pi k tau)) / (1 - cos(pi k))``, k = 0.65:
P'(0) = 0 (released from rest), P' peaks at tau = 1 / (2k) and the tip still strikes the
table at speed (P'(1) = 0.89 of its peak), so the tip speed peaks shortly before impact, as
the paper observes. After impact (t > T) the sheet lies flat and still, unless it bounces.

Bounce (``restitution`` e > 0): at impact the progress rate reverses to -e P'(1) / T and the
sheet rises off the table, then falls back under a constant deceleration of the progress
(chosen so that the first bounce lasts ``bounce_fraction`` T); each later bounce starts at e
times the previous one's rate, until one lasts less than a thousandth of T. It is a
restitution law on the progress, not contact mechanics: enough for a tip that strikes the
table, leaves it and comes back, with its velocity in closed form throughout.

Velocity. The tip is X(p) = b_- integral (cos, sin)((1 - p) theta_f) ds, so
``dX/dp = b_- integral theta_f (sin, -cos)((1 - p) theta_f) ds`` and V = dX/dp P'(t/T) / T:
closed form up to a Clenshaw-Curtis quadrature of a smooth function (spectrally exact on the
theory's own nodes). T is fixed by ``max |V| = v*``.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.optimize import minimize_scalar

from ..theory import flip
from ..theory._chebyshev import cheb_grid, interpolate
from ..theory.material import G

KAPPA = 0.65


def progress(tau):
    """P(tau) on [0, 1], clamped outside (rest before release, flat after impact)."""
    tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    return (1.0 - np.cos(np.pi * KAPPA * tau)) / (1.0 - np.cos(np.pi * KAPPA))


def progress_rate(tau):
    """dP/dtau (zero before release and after impact)."""
    tau = np.asarray(tau, dtype=float)
    rate = np.pi * KAPPA * np.sin(np.pi * KAPPA * np.clip(tau, 0, 1)) / (1.0 - np.cos(np.pi * KAPPA))
    return np.where((tau >= 0) & (tau <= 1), rate, 0.0)


@dataclass(frozen=True)
class PrescribedUnfolding:
    """The prescribed motion for a sheet of elasto-gravity length ``l_eg_m`` (metres).

    Positions are in metres in the theory frame: lift-off at the origin, x along the table
    towards the fold's far side, y up from the lower layer's centreline. Time 0 is release.
    """

    l_eg_m: float
    C: float = 2.92
    g: float = G
    restitution: float = 0.0
    bounce_fraction: float = 0.15

    def __post_init__(self):
        if not 0.0 <= self.restitution < 1.0:
            raise ValueError(f"restitution must be in [0, 1), got {self.restitution!r}")
        if not self.bounce_fraction > 0.0:
            raise ValueError(f"bounce_fraction must be > 0, got {self.bounce_fraction!r}")

    def bounces(self) -> list[tuple[float, float]]:
        """(start, end) times of the bounces after the first impact (s); [] without any."""
        if self.restitution <= 0.0:
            return []
        T, out = self.duration, []
        start, length = T, self.bounce_fraction * T
        while length > 1e-3 * T:
            out.append((start, start + length))
            start, length = start + length, length * self.restitution
        return out

    def progress_at(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Progress p and its rate dp/dt (1/s) at times t (rest before release; flat, or
        bouncing, after impact)."""
        T = self.duration
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p, rate = progress(t / T), progress_rate(t / T) / T
        # the bounce: p = 1 - r u + a u^2 / 2 on each (start, end), r the take-off rate
        r = self.restitution * float(progress_rate(1.0)) / T
        for i, (a, b) in enumerate(self.bounces()):
            inside = (t > a) & (t < b)
            if i:
                r *= self.restitution
            acc = 2.0 * r / (b - a)
            u = t[inside] - a
            p = np.where(inside, 0.0, p)
            p[inside] = 1.0 - r * u + 0.5 * acc * u ** 2
            rate = np.where(inside, 0.0, rate)
            rate[inside] = -r + acc * u
        return p, rate

    @cached_property
    def _fold(self):
        f = flip().solution
        return f.theta.copy(), f.b, cheb_grid(f.n_nodes - 1)

    def _tip_derivative(self, p: float) -> np.ndarray:
        th, b, grid = self._fold
        a = (1.0 - p) * th
        return self.l_eg_m * b * np.array([grid.w @ (th * np.sin(a)), -(grid.w @ (th * np.cos(a)))])

    def _speed_shape(self, tau: float) -> float:
        """|dX/dp| P'(tau): the tip speed times T."""
        return float(np.hypot(*self._tip_derivative(float(progress(tau))))) * float(progress_rate(tau))

    @cached_property
    def _peak(self) -> tuple[float, float]:
        res = minimize_scalar(lambda t: -self._speed_shape(t), bounds=(0.0, 1.0),
                              method="bounded", options={"xatol": 1e-12})
        return float(res.x), float(-res.fun)

    @property
    def peak_speed(self) -> float:
        """v* = C sqrt(g l_eg), m/s."""
        return self.C * np.sqrt(self.g * self.l_eg_m)

    @property
    def duration(self) -> float:
        """T: release to impact, s."""
        return self._peak[1] / self.peak_speed

    @property
    def peak_time(self) -> float:
        return self._peak[0] * self.duration

    def shape(self, t: float, n_points: int = 600) -> dict[str, np.ndarray]:
        """The free part at time t: s, x, y (m) at ``n_points`` equal arc-length steps."""
        th, b, grid = self._fold
        p = float(self.progress_at(t)[0][0])
        a = (1.0 - p) * th
        x, y = b * (grid.Q @ np.cos(a)), b * (grid.Q @ np.sin(a))
        s = np.linspace(0.0, 1.0, n_points)
        xs, ys = interpolate(grid, np.vstack([x, y]), s)
        return {"s": s * b * self.l_eg_m, "x": xs * self.l_eg_m, "y": ys * self.l_eg_m,
                "theta": interpolate(grid, a, s), "progress": p}

    def tip(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Tip position (x, y) and velocity (vx, vy) at times t (arrays, m and m/s)."""
        th, b, grid = self._fold
        t = np.atleast_1d(np.asarray(t, dtype=float))
        pos = np.empty((t.size, 2))
        vel = np.empty((t.size, 2))
        ps, rates = self.progress_at(t)
        for i, (p, rate) in enumerate(zip(ps, rates)):
            a = (1.0 - p) * th
            pos[i] = self.l_eg_m * b * np.array([grid.w @ np.cos(a), grid.w @ np.sin(a)])
            vel[i] = self._tip_derivative(float(p)) * float(rate)
        return pos, vel
