"""The chronophotograph of an unfolding (the paper's Fig. 4a) and its speed-time plot.

Frames taken at intervals are overlaid into one picture, the tip's trajectory is drawn over
them coloured by its instantaneous speed (with a colour bar and a scale bar), and the speed
against time, with the peak marked, sits in an inset. Figures are drawn with matplotlib's
Agg canvas (no display needed); each function takes ``ax=None`` and returns what it drew on.

Overlaying: for a sheet darker than its background (``polarity = -1``) the composite keeps
each pixel's darkest value over the frames (its minimum), for a brighter sheet its maximum,
so every frame's sheet shows and the still background stays as it is.

>>> import numpy as np
>>> frames = [np.full((40, 60), 0.8, np.float32) for _ in range(3)]
>>> for k, f in enumerate(frames):
...     f[10:12, 10 + 15 * k: 20 + 15 * k] = 0.2
>>> c = composite(frames, polarity=-1)
>>> int((c < 0.5).sum())          # all three positions of the sheet
60
"""
from __future__ import annotations

import numpy as np


def composite(images, *, polarity: int) -> np.ndarray:
    """Overlay grey frames: their minimum (dark sheet, ``polarity = -1``) or maximum.

    ``images`` is any iterable of equal-size float arrays, consumed one at a time (memory
    holds one frame and the composite).
    """
    out = None
    pick = np.minimum if polarity < 0 else np.maximum
    for img in images:
        img = np.asarray(img, np.float32)
        out = img.copy() if out is None else pick(out, img, out=out)
    if out is None:
        raise ValueError("composite() needs at least one frame; got none")
    return out


def pick_frames(t: np.ndarray, use: np.ndarray, n: int = 12) -> list[int]:
    """Positions of up to ``n`` frames evenly spaced *in time* over the frames in ``use``.

    >>> pick_frames(np.arange(10.0), np.array([0, 1, 1, 1, 1, 1, 1, 1, 1, 0], bool), 3)
    [1, 4, 8]
    """
    t = np.asarray(t, float)
    idx = np.flatnonzero(np.asarray(use, bool) & np.isfinite(t))
    if idx.size == 0:
        return []
    goals = np.linspace(t[idx[0]], t[idx[-1]], min(n, idx.size))
    picks = sorted({int(idx[np.argmin(np.abs(t[idx] - g))]) for g in goals})
    return picks


def _nice_length(span_mm: float) -> float:
    """A round scale-bar length (1, 2 or 5 x 10^k mm) about a fifth of ``span_mm``."""
    target = max(span_mm / 5.0, 1e-9)
    k = np.floor(np.log10(target))
    for m in (5.0, 2.0, 1.0):
        if m * 10 ** k <= target:
            return float(m * 10 ** k)
    return float(10 ** k)


def _length_label(mm: float) -> str:
    if mm >= 10 and mm % 10 == 0:
        return f"{mm / 10:g} cm"
    return f"{mm:g} mm"


def chronophotograph(image: np.ndarray, xy_px: np.ndarray, speed: np.ndarray, *,
                     mm_per_px: float, ax=None, cmap: str = "plasma", vmin: float = 0.0,
                     vmax: float | None = None,
                     scale_mm: float | None = None, speed_unit: str = "m/s", colorbar: bool = True):
    """Draw the overlaid frames and the tip's trajectory coloured by speed; returns the Axes.

    Parameters
    ----------
    image : (H, W) array
        The composite (:func:`composite`), grey in [0, 1].
    xy_px : (n, 2) array
        The tip per frame, image pixels (NaN where not measured: the line breaks there).
    speed : (n,) array
        Its speed (in ``speed_unit``) per frame, NaN where unknown.
    mm_per_px : float
        For the scale bar.
    vmin, vmax : float
        The colour scale's range (default 0 to the largest speed).
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 8 * image.shape[0] / image.shape[1]))
    h, w = image.shape
    ax.imshow(image, cmap="gray", vmin=float(np.percentile(image, 0.5)),
              vmax=float(np.percentile(image, 99.5)), extent=(-0.5, w - 0.5, h - 0.5, -0.5),
              interpolation="antialiased")
    xy = np.asarray(xy_px, float)
    v = np.asarray(speed, float)
    good = np.all(np.isfinite(xy), axis=1)
    seg_ok = good[:-1] & good[1:]
    segs = np.stack([xy[:-1], xy[1:]], axis=1)[seg_ok]
    vals = 0.5 * (v[:-1] + v[1:])[seg_ok]
    finite = np.isfinite(vals)
    top = vmax if vmax is not None else (float(np.nanmax(vals)) if finite.any() else 1.0)
    lc = LineCollection(segs, cmap=cmap, norm=plt.Normalize(vmin, top), linewidths=2.5,
                        capstyle="round")
    lc.set_array(np.where(finite, vals, 0.0))
    ax.add_collection(lc)
    if colorbar:
        cb = ax.figure.colorbar(lc, ax=ax, fraction=0.035, pad=0.02)
        cb.set_label(f"tip speed ({speed_unit})")
    length = scale_mm if scale_mm is not None else _nice_length(w * mm_per_px)
    bar = AnchoredSizeBar(ax.transData, length / mm_per_px, _length_label(length),
                          "lower right", pad=0.6, color="white", frameon=False,
                          size_vertical=max(2.0, h / 150))
    ax.add_artist(bar)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_xticks([])
    ax.set_yticks([])
    return ax


def speed_plot(t: np.ndarray, speed: np.ndarray, *, speed_err=None, t_star: float | None = None,
               v_star: float | None = None, v_star_ci=None, ax=None, unit: str = "m/s",
               t_unit: str = "ms", t0: float = 0.0, reference=None):
    """Speed against time with the peak marked (a red point, its interval as a bar).

    ``t`` in s, drawn in ``t_unit`` ("ms" or "s") from ``t0``; ``reference`` an optional
    ``(t, speed)`` drawn as a thin line (a finite difference, or the truth). Returns the Axes.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    k = 1e3 if t_unit == "ms" else 1.0
    tt = (np.asarray(t, float) - t0) * k
    v = np.asarray(speed, float)
    if reference is not None:
        ax.plot((np.asarray(reference[0]) - t0) * k, reference[1], color="0.6", lw=0.8,
                label=reference[2] if len(reference) > 2 else None)
    if speed_err is not None:
        e = np.asarray(speed_err, float)
        ax.fill_between(tt, v - e, v + e, color="C0", alpha=0.25, lw=0)
    ax.plot(tt, v, color="C0", lw=1.5)
    if t_star is not None and v_star is not None and np.isfinite(v_star):
        if v_star_ci is not None and np.all(np.isfinite(v_star_ci)):
            ax.errorbar([(t_star - t0) * k], [v_star],
                        yerr=[[v_star - v_star_ci[0]], [v_star_ci[1] - v_star]], color="red",
                        capsize=3, lw=1)
        ax.plot([(t_star - t0) * k], [v_star], "o", color="red", ms=6,
                label=f"v* = {v_star:.3g} {unit}")
        ax.legend(loc="best", fontsize=8, frameon=False)
    ax.set_xlabel(f"t ({t_unit})")
    ax.set_ylabel(f"tip speed ({unit})")
    ax.set_ylim(bottom=0.0)
    return ax


def _inset_box(xy: np.ndarray, h: int, w: int, size: float = 0.34) -> tuple:
    """Where the inset covers the fewest tip positions: one of the four corners (axes
    fractions), the upper ones preferred (the table is at the bottom)."""
    good = np.all(np.isfinite(xy), axis=1)
    fx, fy = xy[good, 0] / max(w, 1), 1.0 - xy[good, 1] / max(h, 1)
    best, box = None, (0.05, 0.6, size, size)
    for x0, y0, penalty in ((0.05, 0.6, 0), (0.61, 0.6, 0), (0.05, 0.12, 0.5), (0.61, 0.12, 0.5)):
        inside = np.sum((fx > x0 - 0.03) & (fx < x0 + size + 0.03) & (fy > y0 - 0.03)
                        & (fy < y0 + size + 0.03))
        score = inside + penalty
        if best is None or score < best:
            best, box = score, (x0, y0, size, size)
    return box


def chronophotograph_figure(image: np.ndarray, xy_px, t, speed, *, mm_per_px: float,
                            speed_err=None, t_star=None, v_star=None, v_star_ci=None,
                            flight=None, title: str = "", inset: bool = True):
    """The whole figure: the chronophotograph with the speed-time plot as an inset (or as a
    second panel below when ``inset`` is False). Returns the Figure (Agg canvas).

    ``flight`` (bool per frame) sets the colour scale to the speeds in flight, so that their
    variation shows (a sheet at rest after impact is drawn at the bottom of the scale)."""
    from matplotlib.figure import Figure

    h, w = image.shape
    aspect = h / w
    fig = Figure(figsize=(9, 9 * aspect + (0 if inset else 3.5)), dpi=120)
    if inset:
        ax = fig.add_axes((0.02, 0.02, 0.86, 0.92 if title else 0.96))
    else:
        ax = fig.add_axes((0.02, 0.38, 0.86, 0.58))
    v = np.asarray(speed, float)
    fly = np.isfinite(v) if flight is None else (np.asarray(flight, bool) & np.isfinite(v))
    lo = float(np.min(v[fly])) if fly.any() else 0.0
    hi = float(np.max(v[fly])) if fly.any() else None
    chronophotograph(image, xy_px, speed, mm_per_px=mm_per_px, ax=ax, vmin=lo, vmax=hi)
    t = np.asarray(t, float)
    finite = np.isfinite(t)
    t0 = float(t[finite][0]) if finite.any() else 0.0
    if inset:
        sub = ax.inset_axes(_inset_box(np.asarray(xy_px, float), h, w))
        sub.patch.set_alpha(0.85)
        sub.tick_params(labelsize=7)
        sub.xaxis.label.set_size(8)
        sub.yaxis.label.set_size(8)
    else:
        sub = fig.add_axes((0.1, 0.07, 0.72, 0.25))
    speed_plot(t, speed, speed_err=speed_err, t_star=t_star, v_star=v_star,
               v_star_ci=v_star_ci, ax=sub, t0=t0)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
