"""H, the loop's height: the vertex of a parabola through the traced loop's top.

The highest traced point alone is biased up by the noise (the maximum of noisy heights);
the top's radius is ~0.5 l_eg, so a parabola over the top few pixels of height is the
shape there, and its vertex is read with the fit's covariance. It never depends on the
contact models: only the trace, in the table frame (u along, v up).
"""
from __future__ import annotations

import numpy as np

from .fastmedian import median


#: the loop's top is fitted where it lies within this of its highest point: the top's
#: radius is ~0.5 l_eg, so 3 px spans ~+-20 px of trace (a +-6 point window spanned 0.2 px
#: of height, and its vertex ran 1.4 px high on noise: foldvision bench vision)
TOP_DROP_PX = 3.0


def loop_top(u: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """H and its one-sigma error: the vertex of a parabola through the trace's top (the
    highest point alone is biased up by the noise)."""
    j = int(np.argmax(v))
    lo, hi = j, j
    while lo > 0 and v[lo - 1] > v[j] - TOP_DROP_PX:
        lo -= 1
    while hi < len(v) - 1 and v[hi + 1] > v[j] - TOP_DROP_PX:
        hi += 1
    x, y = u[lo:hi + 1] - u[j], v[lo:hi + 1]
    if x.size >= 7:
        cq, cov = np.polyfit(x, y, 2, cov=True)
        xv = -cq[1] / (2 * cq[0]) if cq[0] < 0 else np.nan
        if np.isfinite(xv) and x.min() <= xv <= x.max():
            H = float(np.polyval(cq, xv))
            # the vertex's variance, at the vertex, from the fit's covariance
            g = np.array([xv**2, xv, 1.0])
            return H, float(np.sqrt(max(g @ cov @ g, 0.0)) + 0.02)
    top = v[max(0, j - 3): j + 4]
    return float(median(top)), float(np.std(top) + 0.02)
