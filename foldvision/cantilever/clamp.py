"""The clamp: where the strip leaves it, and its error across the clamp's direction.

On the image edge (x = -0.5 for a left clamp), where the line from the points near it, fitted
with the known clamp tangent (c2 a^2 + c3 a^3 across the clamp's direction, within a fraction
of the clamp's boundary layer ~ l_eg (l_eg / L)^(1/2)), crosses the edge; or the given clamp
point, the centreline then starting at its foot.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .centerline import Line, knot_step
from .free_end import FreeEnd
from .result import FrameFailure
from .robust import robust_lstsq

#: of the clamp's boundary layer, for the clamp-point fit
CLAMP_WINDOW = 0.5


@dataclass(frozen=True)
class ClampPoint:
    xy: np.ndarray             # (x, y) px in the work image
    err: float                 # one-sigma across the clamp's direction, px
    s_b: float                 # arc length (station frame) where the spline part starts
    b_xy: np.ndarray           # the spline there


def clamp_on_edge(pts: np.ndarray, y0: float, alpha: float, ell: float):
    """Where the strip crosses the clamp edge x = -0.5, from the points within ``ell`` px of
    it and the known clamp angle: across the clamp's direction the strip leaves as
    c2 a^2 + c3 a^3 (no constant once the crossing is right, no linear term: the tangent is the
    clamp's). Returns (y, one-sigma error) or None if too few points."""
    tc = np.array([math.cos(alpha), -math.sin(alpha)])   # image rows grow down
    nc = np.array([-tc[1], tc[0]])
    y = y0
    for _ in range(3):
        d = pts - np.array([-0.5, y])
        a = d @ tc
        sel = (a > 0) & (a <= ell)
        if sel.sum() < 12:
            return None
        a, b = a[sel], (d @ nc)[sel]
        X = np.column_stack([np.full(a.size, nc[1]), a * a, a ** 3])
        coef, cov = robust_lstsq(X, b)
        y += coef[0]
        if abs(coef[0]) < 1e-6:
            break
    return y, math.sqrt(max(float(cov[0, 0]), 0.0))


def find_clamp(line: Line, end: FreeEnd, alpha_deg: float, clamp_given,
               polarity: int) -> ClampPoint:
    """The clamp point of ``line`` (work-image px): on the image edge x = -0.5 along the first
    tangent, sharpened by the known clamp angle, or ``clamp_given`` (then ``line`` starts at
    its foot: ``good`` and ``i_first`` narrowed in place). Raises :class:`FrameFailure`
    ("no_strip", "not_at_clamp") when the strip does not start at the clamp."""
    sp2, s_2, w_med, sig2 = line.sp, line.s, line.width, line.sigma
    tip, t_end = end.tip, end.t_end
    s_b = sp2.s[line.i_first]
    b_xy = sp2(np.array([s_b]))[0]
    tb0 = sp2(np.array([s_b]), 1)[0]
    tb0 /= math.hypot(*tb0)
    clamp_err = 0.0
    if clamp_given is None:
        if tb0[0] <= 1e-3:
            raise FrameFailure("no_strip", "the strip does not leave the clamp side toward the "
                               "image", polarity=polarity)
        lam = (b_xy[0] + 0.5) / tb0[0]
        if lam > max(10.0, 3.0 * w_med):
            raise FrameFailure("not_at_clamp", f"the strip starts {lam:.1f} px from the clamp "
                               f"side", polarity=polarity)
        clamp = b_xy - lam * tb0
        # the strip turns in a layer of ~ l_eg (l_eg / L)^(1/2) at the clamp: fit within
        # a fraction of it (l_eg from the chord, Peirce's rule, is good enough here)
        L0 = float(s_2[-1] - s_2[line.i_first] + t_end)
        ch0 = math.atan2(tip[1] - clamp[1], tip[0] - clamp[0])
        ell = 0.1 * L0
        if 0.0 < ch0 < math.pi / 2:
            c0 = L0 * (math.cos(ch0 / 2) / (8 * math.tan(ch0))) ** (1 / 3)
            ell = min(ell, CLAMP_WINDOW * c0 * math.sqrt(c0 / L0))
        est = clamp_on_edge(line.pts[line.good], clamp[1], math.radians(alpha_deg),
                            float(np.clip(ell, 15.0, 60.0)))
        # the known tangent sharpens the crossing; it must not move it far from the line's
        # own extrapolation (too few points near the clamp, fibres there): then keep that
        extrap_err = 4.0 * sig2 * math.sqrt(2.0 / knot_step(s_2[-1], w_med)) + 0.05 * lam
        if est is not None and est[1] < 0.5 and abs(est[0] - clamp[1]) < max(1.0, 4.0 * est[1]):
            clamp = np.array([-0.5, est[0]])
            clamp_err = est[1]
        else:
            clamp_err = extrap_err
    else:
        clamp = np.array(clamp_given)
        # cut the centreline at the foot of the perpendicular from the clamp point
        i_first, i_last = line.i_first, line.i_last
        dense_s = np.linspace(sp2.s[i_first], sp2.s[i_last], max(4 * (i_last - i_first), 8))
        dense = sp2(dense_s)
        j = int(np.argmin(np.hypot(*(dense - clamp).T)))
        s_b = dense_s[j]
        b_xy = dense[j]
        line.good = line.good & (sp2.s >= s_b)
        if line.good.sum() < 8:
            raise FrameFailure("not_at_clamp", "the strip barely starts at the given clamp "
                               "point", polarity=polarity)
        line.i_first = int(np.nonzero(line.good)[0][0])
    return ClampPoint(xy=clamp, err=clamp_err, s_b=s_b, b_xy=b_xy)
