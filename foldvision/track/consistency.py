"""A tracked tip checked against its neighbours: a frame whose end lies far off the smooth
motion through the frames around it is not measured as stated.

A loose fibre or a dust speck crossing the sheet within a few pixels of its end changes the
end's profile without making the fit fail: the step moves by a pixel or more while the fit's
own error stays a few tenths. No single frame shows it, but the motion does: at these frame
rates the tip's path over a few frames is smooth (a cubic in time through three frames each
side is exact to well under the fit's error in flight). So every frame in flight is compared
with the cubic through its neighbours (itself left out), both sides required (an
interpolation, never an extrapolation), and a frame lying more than ``sigma`` of the
combined error off it is flagged; the worst first, each flagged frame then left out of the
others' fits (two neighbouring bad frames must not excuse each other).

Kernel on arrays; :func:`~.tracker.track_tip` applies it (status ``tip_uncertain``, the error
grown to cover the miss).
"""
from __future__ import annotations

import numpy as np

#: frames each side of the checked one
HALF = 3
#: a frame is flagged when its miss exceeds this many combined sigmas
SIGMA = 5.0


def _miss(t, x, y, ex, ey, use, k: int, half: int, segment=None):
    """(dx, dy, var_x, var_y): frame k minus the weighted cubic through the usable frames
    within ``half`` of it (in its segment), and the variances of that difference; None if
    too few."""
    lo, hi = max(0, k - half), min(t.size, k + half + 1)
    j = np.arange(lo, hi)
    j = j[use[j] & (j != k)]
    if segment is not None:
        j = j[segment[j] == segment[k]]
    if (j < k).sum() < 2 or (j > k).sum() < 2 or j.size < 5:
        return None
    scale = max(float(np.ptp(t[j])), 1e-12)
    A = np.vander((t[j] - t[k]) / scale, 4, increasing=True)   # value at t_k: coefficient 0
    out = []
    for v, e in ((x, ex), (y, ey)):
        w = 1.0 / np.square(e[j])
        AtW = A.T * w
        try:
            cov = np.linalg.inv(AtW @ A)
        except np.linalg.LinAlgError:
            return None
        coef = cov @ (AtW @ v[j])
        out.append((v[k] - coef[0], e[k] ** 2 + cov[0, 0]))
    (dx, vx), (dy, vy) = out
    return dx, dy, vx, vy


def inconsistent_frames(t, x, y, ex, ey, use, *, segment=None, half: int = HALF,
                        sigma: float = SIGMA) -> dict[int, tuple[float, float]]:
    """Frames (indices into the arrays) whose position is inconsistent with their
    neighbours', each with its miss (dx, dy), px.

    ``use`` marks the frames that take part (measured, in flight); ``segment`` (ints, one
    per frame) keeps the fits within one flight: a landing or a take-off is a kink the
    cubic does not describe (across a bounce's take-off a correct frame lay 0.43 px off
    its neighbours' cubic). A flagged frame is left out of the other frames' fits.
    """
    t, x, y = (np.asarray(a, float) for a in (t, x, y))
    ex, ey = (np.maximum(np.asarray(a, float), 1e-6) for a in (ex, ey))
    use = np.asarray(use, bool) & np.isfinite(t) & np.isfinite(x) & np.isfinite(y)
    segment = None if segment is None else np.asarray(segment)
    flagged: dict[int, tuple[float, float]] = {}
    z = np.zeros(t.size)
    miss: dict[int, tuple[float, float]] = {}

    def score(k: int) -> None:
        m = _miss(t, x, y, ex, ey, use, k, half, segment) if use[k] else None
        if m is None:
            z[k] = 0.0
            return
        dx, dy, vx, vy = m
        z[k] = float(np.sqrt(0.5 * (dx * dx / vx + dy * dy / vy)))
        miss[k] = (float(dx), float(dy))

    for k in range(t.size):
        score(k)
    while True:
        worst = int(np.argmax(z)) if t.size else 0
        if not t.size or z[worst] <= sigma:
            return flagged
        flagged[worst] = miss[worst]
        use[worst] = False
        # only the frames whose fits it was in change
        for k in range(max(0, worst - half), min(t.size, worst + half + 1)):
            score(k)
