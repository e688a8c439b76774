"""Side views of sheets, rendered with exact sub-pixel geometry, and the truth of what was drawn.

Coordinates (used by all of :mod:`foldvision.synth`)
---------------------------------------------------
x is the column, y the row (growing downwards); the origin is the centre of pixel (0, 0), so
pixel ``img[r, c]`` covers ``[c - 0.5, c + 0.5] x [r - 0.5, r + 0.5]``. Sizes are
``(height, width)``. Curves are given in *scene* pixel coordinates; the camera's tilt rotates
the scene into the image (:class:`SceneTransform`), and :func:`frame_truth` returns the
image-coordinate geometry that was drawn, so no later code needs to measure an image to know
the truth.

Image formation, in order
-------------------------
1. background level; the table (below its line) with its level and texture, its edge covered
   exactly (:func:`~._profile.edge_coverage`);
2. sheets and fibres: per pixel, the exact distance to the centreline and the analytic
   coverage of a straight band convolved with the pixel square and the Gaussian PSF
   (:mod:`._profile`). Coverages of different curves and of the table add, so regions that
   touch without overlapping (the upper layer lying on the lower, a sheet on the table)
   render exactly, with no background between; where they overlap the level is their
   coverage-weighted mean, never darker than either. Within one polyline the nearest point
   wins, so pass parts of a sheet that come back within a thickness of each other as
   separate curves. A moving curve's coverage is the mean over its sub-exposures;
3. illumination (gradient, vignetting), the soft shadow, dust: multiplicative;
4. optional image blur; colour gains; shot and read noise; quantisation.

Exact, for a straight band at any angle and for the table's edge: every pixel's value is the
integral over its square of the PSF-blurred scene, so the integrated coverage across a band is
t / cos(angle) per column. (A centroid of pixel values still carries the sampling's own bias:
up to ~0.01 px blur-free, ~1e-4 px with a 1 px PSF.) Approximate: curvature (the local
straight-band profile; error ~ sigma^2 * curvature), square caps (product of across- and
along-profiles; joins stay seamless), round caps, overlaps, the illumination's slope across a
sheet.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from . import _distance as dist
from ._distractors import apply_dust, make_fibres, shadow_field
from ._profile import band_coverage, box_widths, edge_coverage, support
from .noise import add_noise, as_dtype, quantise
from .options import Camera, Curve, Distractors, Lighting, MovingCurve, Noise, Table


@dataclass(frozen=True)
class SceneTransform:
    """The camera's roll: rotation by ``tilt_deg`` about ``pivot_px``, scene -> image.

    With rows growing down, a positive angle turns the scene clockwise on screen.

    Examples
    --------
    >>> T = SceneTransform(tilt_deg=90.0, pivot_px=(0.0, 0.0))
    >>> T.apply([[1.0, 0.0]]).round(12)
    array([[0., 1.]])
    >>> T.inverse(T.apply([[3.0, 4.0]])).round(12)
    array([[3., 4.]])
    """

    tilt_deg: float
    pivot_px: tuple[float, float]

    @property
    def matrix(self) -> np.ndarray:
        """The 2 x 3 affine matrix (as ``cv2.transform`` takes it)."""
        c, s = np.cos(np.radians(self.tilt_deg)), np.sin(np.radians(self.tilt_deg))
        px, py = self.pivot_px
        return np.array([[c, -s, px - c * px + s * py], [s, c, py - s * px - c * py]])

    def apply(self, xy) -> np.ndarray:
        """Map (n, 2) scene points to image points."""
        m = self.matrix
        return np.asarray(xy, dtype=float) @ m[:, :2].T + m[:, 2]

    def inverse(self, xy) -> np.ndarray:
        """Map (n, 2) image points back to the scene."""
        m = self.matrix
        return (np.asarray(xy, dtype=float) - m[:, 2]) @ m[:, :2]


@dataclass(frozen=True, eq=False)
class CurveTruth:
    """A drawn curve in image pixels: ``xy_px`` is the (mid-exposure) centreline."""

    xy_px: np.ndarray
    thickness_px: float
    intensity: float
    cap: str
    sub_xy_px: tuple[np.ndarray, ...]   # the sub-exposure polylines (one for a static curve)


@dataclass(frozen=True, eq=False)
class TableTruth:
    """The table's top line in image pixels; the table is on the side ``normal`` points to."""

    point_px: np.ndarray     # image of (pivot x, Table.y_px)
    direction: np.ndarray    # unit vector along the line, (cos tilt, sin tilt)
    intensity: float

    @property
    def normal(self) -> np.ndarray:
        return np.array([-self.direction[1], self.direction[0]])

    def row_at(self, x) -> np.ndarray:
        """Row (y) of the table line at column(s) ``x``."""
        (x0, y0), (dx, dy) = self.point_px, self.direction
        return y0 + (np.asarray(x, dtype=float) - x0) * dy / dx

    def signed_distance(self, xy) -> np.ndarray:
        """Distance of (n, 2) points from the line, positive inside the table."""
        return (np.asarray(xy, dtype=float) - self.point_px) @ self.normal


@dataclass(frozen=True, eq=False)
class FrameTruth:
    """Everything :func:`render_frame` drew, in image pixel coordinates."""

    size: tuple[int, int]
    transform: SceneTransform
    curves: tuple[CurveTruth, ...]
    table: TableTruth | None
    fibres: tuple[CurveTruth, ...] = ()
    dust: np.ndarray | None = None      # (n, 4): x, y, radius, depth
    shadow: dict | None = None


def _check_size(size) -> tuple[int, int]:
    ok = isinstance(size, (tuple, list)) and len(size) == 2 and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 1 for v in size)
    if not ok:
        raise ValueError(f"size must be a (height, width) tuple of two positive ints, "
                         f"got {size!r}")
    return int(size[0]), int(size[1])


def _check_curves(curves) -> list:
    if isinstance(curves, (Curve, MovingCurve)):
        return [curves]
    if not isinstance(curves, Sequence) or isinstance(curves, (str, bytes)) or not all(
            isinstance(c, (Curve, MovingCurve)) for c in curves):
        raise ValueError("curves must be a list of Curve or MovingCurve objects "
                         f"(wrap raw polylines in Curve(xy_px, ...)), got {type(curves).__name__}")
    return list(curves)


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def frame_truth(curves, *, size, table: Table | None = None,
                camera: Camera | None = None) -> FrameTruth:
    """The exact geometry :func:`render_frame` draws for these arguments (no distractors).

    Examples
    --------
    >>> import numpy as np
    >>> c = Curve(np.array([[10.0, 50.0], [200.0, 50.0]]), thickness_px=2.0)
    >>> t = frame_truth([c], size=(120, 240), table=Table(y_px=80.0),
    ...                 camera=Camera(tilt_deg=2.0))
    >>> bool(np.allclose(t.curves[0].xy_px, t.transform.apply(c.xy_px)))
    True
    >>> round(float(t.table.row_at(t.table.point_px[0] + 100.0) - t.table.point_px[1]), 4)
    3.4921
    """
    height, width = _check_size(size)
    curves = _check_curves(curves)
    camera = Camera() if camera is None else camera
    pivot = camera.pivot_px if camera.pivot_px is not None else ((width - 1) / 2,
                                                                 (height - 1) / 2)
    T = SceneTransform(camera.tilt_deg, (float(pivot[0]), float(pivot[1])))
    out = []
    for c in curves:
        if isinstance(c, Curve):
            xy = _readonly(T.apply(c.xy_px))
            subs = (xy,)
        else:
            subs = tuple(_readonly(T.apply(p)) for p in c.polylines())
            xy = _readonly(T.apply(c.mid_exposure()))
        out.append(CurveTruth(xy, c.thickness_px, c.intensity, c.cap, subs))
    tt = None
    if table is not None:
        # from the same transform as the curves, so the two cannot disagree
        p0, p1 = T.apply([[pivot[0], table.y_px], [pivot[0] + 1.0, table.y_px]])
        tt = TableTruth(_readonly(p0), _readonly((p1 - p0) / np.hypot(*(p1 - p0))),
                        table.intensity)
    return FrameTruth((height, width), T, tuple(out), tt)


def curve_coverage(xy: np.ndarray, thickness: float, sigma: float, shape, *,
                   cap: str = "square") -> tuple[np.ndarray, np.ndarray]:
    """Pixel coverage of one curve: flat pixel indices and coverage in (0, 1].

    Only pixels within :func:`~._profile.support` of the centreline are touched.

    Examples
    --------
    >>> import numpy as np
    >>> idx, cov = curve_coverage(np.array([[-20.0, 10.25], [80.0, 10.25]]), 3.0, 0.0,
    ...                           (30, 50))
    >>> round(float(cov.sum()) / 50, 9)        # 3 px per column, exactly
    3.0
    """
    radius = support(thickness, sigma)
    length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
    if cap == "square":
        # prolonged ends carry the pixels beyond each end; their along-coordinate is
        # negative (or > length) and the end profile takes them to zero
        pad = radius + 1.0
        near = dist.band_nearest(dist.extend_ends(xy, pad), radius, shape, round_ends=False)
    else:
        pad = 0.0
        near = dist.band_nearest(xy, radius, shape, round_ends=True)
    rows, cols = near.rows, near.cols
    a, b = box_widths(near.tangent[:, 0], near.tangent[:, 1])
    # deep inside a thick band the coverage is 1 to within 2e-9: skip the special functions
    edge = near.dist > 0.5 * (thickness - a - b) - 6.0 * sigma
    cov = np.ones(rows.size)
    cov[edge] = band_coverage(near.dist[edge], thickness, a[edge], b[edge], sigma)
    if cap == "square":
        s = near.arc - pad
        end = (s < radius) | (s > length - radius)
        cov[end] *= (edge_coverage(s[end], a[end], b[end], sigma)
                     * edge_coverage(length - s[end], a[end], b[end], sigma))
    good = cov > 1e-12
    return rows[good] * shape[1] + cols[good], cov[good]


def _table_cover(tt: TableTruth, rows, cols, sigma: float) -> np.ndarray:
    """Exact pixel coverage of the table (a half-plane) at the given pixels."""
    u = (cols - tt.point_px[0]) * tt.normal[0] + (rows - tt.point_px[1]) * tt.normal[1]
    radius = support(0.0, sigma)
    cover = (u > 0).astype(float)
    edge = np.abs(u) < radius
    a, b = box_widths(tt.direction[0], tt.direction[1])
    cover[edge] = edge_coverage(u[edge], a, b, sigma)
    return cover


def _draw_table(img, tt: TableTruth, table: Table, sigma: float, rng):
    """Paint the table below its line; only the pixels along its edge are computed exactly.

    Returns the table's grey level: a scalar, or the (h, w) field when it is textured.
    """
    height, width = img.shape
    (x0, y0), (dx, dy) = tt.point_px, tt.direction
    cols = np.arange(width)
    edge_row = y0 + (cols - x0) * (dy / dx)
    # the signed distance into the table is (y - edge_row) * cos(tilt), and dx = cos(tilt)
    reach = support(0.0, sigma) / dx
    r_lo = (np.floor(edge_row - reach) + 1).astype(np.int64)
    r_hi = (np.ceil(edge_row + reach) - 1).astype(np.int64)
    level = np.float32(table.intensity)
    if table.texture > 0:
        s = table.texture_scale_px
        coarse = rng.standard_normal((int(height / s) + 4, int(width / s) + 4)).astype(np.float32)
        tex = cv2.resize(coarse, (int(coarse.shape[1] * s), int(coarse.shape[0] * s)),
                         interpolation=cv2.INTER_CUBIC)[:height, :width]
        sample = tex[::4, ::4]       # the statistics of a subsample are plenty to scale by
        tex -= sample.mean()
        tex *= np.float32(table.texture / sample.std())
        tex += level
        level = tex
    below = np.arange(height)[:, None] > r_hi[None, :]
    np.copyto(img, level, where=below)
    k = int((r_hi - r_lo).max()) + 1
    rr = r_lo[None, :] + np.arange(k)[:, None]
    ok = (rr <= r_hi[None, :]) & (rr >= 0) & (rr < height)
    rr, cc = rr[ok], np.broadcast_to(cols, ok.shape)[ok]
    cover = _table_cover(tt, rr, cc, sigma)
    lev = level[rr, cc] if np.ndim(level) else level
    img[rr, cc] += (lev - img[rr, cc]) * cover
    return level


def _draw_sheets(img, sheets, sigma: float, background: float, table=None) -> None:
    """Add the sheets' coverages; ``table`` is (TableTruth, level) or None.

    sheets: list of (polylines, thickness, intensity, cap). Coverages of disjoint regions add
    exactly, so the table is one more layer here: a sheet lying on it fills the pixel it
    shares with the table edge, with no background showing through. Where coverages sum
    past 1 (real overlap) the pixel takes their coverage-weighted mean level.
    """
    idx, cov, lev = [], [], []
    for polylines, thickness, intensity, cap in sheets:
        w = 1.0 / len(polylines)
        for xy in polylines:
            i, c = curve_coverage(xy, thickness, sigma, img.shape, cap=cap)
            idx.append(i)
            cov.append(c * w)
            lev.append(c * (w * intensity))
    if not idx:
        return
    idx, cov, lev = np.concatenate(idx), np.concatenate(cov), np.concatenate(lev)
    if len(sheets) > 1 or len(sheets[0][0]) > 1:
        idx, inv = np.unique(idx, return_inverse=True)
        cov = np.bincount(inv, weights=cov)
        lev = np.bincount(inv, weights=lev)
    if table is not None:
        tt, level = table
        rows, cols = np.divmod(idx, img.shape[1])
        ct = _table_cover(tt, rows, cols, sigma)
        cov = cov + ct
        lev = lev + ct * (level[rows, cols] if np.ndim(level) else level)
    img.reshape(-1)[idx] = background * (1.0 - np.minimum(cov, 1.0)) + lev / np.maximum(cov, 1.0)


def _illumination(size, lighting: Lighting) -> np.ndarray | None:
    if lighting.gradient == 0 and lighting.vignetting == 0:
        return None
    height, width = size
    cx, cy, r = (width - 1) / 2, (height - 1) / 2, np.hypot(width - 1, height - 1) / 2
    x = (np.arange(width) - cx) / r
    y = (np.arange(height) - cy) / r
    a = np.radians(lighting.gradient_angle_deg)
    g, v = lighting.gradient, lighting.vignetting
    # separable pieces, so the full-image work is two broadcasts and a product
    field = np.add.outer((g * np.sin(a) * y).astype(np.float32),
                         (1.0 + g * np.cos(a) * x).astype(np.float32))
    if v:
        field *= np.add.outer((-v * y * y).astype(np.float32),
                              (1.0 - v * x * x).astype(np.float32))
    return field


def render_frame(curves, *, size, lighting: Lighting | None = None, table: Table | None = None,
                 camera: Camera | None = None, noise: Noise | None = None,
                 distractors: Distractors | None = None, dtype=np.uint8, channels: int = 1,
                 rng=None, return_truth: bool = False):
    """Render one side-view frame of sheets seen edge-on.

    Parameters
    ----------
    curves : list of Curve or MovingCurve
        Sheet centrelines in scene pixel coordinates (module docstring); may be empty.
    size : (height, width)
        Image size in pixels.
    lighting, table, camera, noise, distractors
        Options (:mod:`.options`); None means ``Lighting()``, no table, ``Camera()``,
        no noise, no distractors.
    dtype : uint8, uint16 or float32
        Integer output spans the type's full range (1.0 = 255 or 65535); float32 is the
        linear signal, neither clipped nor quantised.
    channels : 1 or 3
        Grey ``(h, w)`` or colour ``(h, w, 3)`` with ``camera.tint`` gains and independent
        noise per channel.
    rng : numpy.random.Generator or int, optional
        The only source of randomness (texture, distractors, noise); None draws fresh
        entropy.
    return_truth : bool
        Also return the :class:`FrameTruth` (with the random distractors).

    Returns
    -------
    image : ndarray, or (image, FrameTruth) if ``return_truth``.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(-10, 330, 1361)
    >>> sheet = Curve(np.c_[x, 120 + 30 * np.sin(x / 40)], thickness_px=3.0, intensity=0.1)
    >>> img = render_frame([sheet], size=(240, 320), table=Table(y_px=200.0), rng=0)
    >>> img.shape, img.dtype.name, int(img[120, 0]) < int(img[60, 0])
    ((240, 320), 'uint8', True)
    """
    size = _check_size(size)
    curves = _check_curves(curves)
    lighting = Lighting() if lighting is None else lighting
    camera = Camera() if camera is None else camera
    dt = as_dtype(dtype)
    if channels not in (1, 3):
        raise ValueError(f"channels must be 1 (grey) or 3 (colour), got {channels!r}")
    try:
        rng = np.random.default_rng(rng)
    except (TypeError, ValueError):
        raise ValueError(f"rng must be a numpy Generator, an int seed or None, "
                         f"got {type(rng).__name__}") from None
    truth = frame_truth(curves, size=size, table=table, camera=camera)
    sigma = camera.psf_sigma_px

    # the random draws happen in a fixed order: texture, fibres, shadow, dust, noise
    img = np.full(size, lighting.background, np.float32)
    table_layer = None
    if table is not None:
        table_layer = (truth.table, _draw_table(img, truth.table, table, sigma, rng))
    sheets = [(ct.sub_xy_px, ct.thickness_px, ct.intensity, ct.cap) for ct in truth.curves]
    fibres, specks, shadow = [], None, None
    if distractors is not None:
        fibres = make_fibres([(ct.xy_px, ct.thickness_px, ct.intensity) for ct in truth.curves],
                             distractors, size, rng)
        sheets += [((f.xy_px,), f.thickness_px, f.intensity, f.cap) for f in fibres]
    _draw_sheets(img, sheets, sigma, lighting.background, table_layer)
    field = _illumination(size, lighting)
    if field is not None:
        img *= field
    if distractors is not None and distractors.shadow_depth > 0:
        field, shadow = shadow_field(size, distractors, rng)
        img *= field
    if distractors is not None and distractors.dust > 0:
        specks = apply_dust(img, distractors, sigma, rng)
    if camera.image_blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), camera.image_blur_sigma_px,
                               borderType=cv2.BORDER_REFLECT)
    if channels == 3:
        tint = np.asarray(camera.tint if camera.tint is not None else (1, 1, 1), np.float32)
        img = img[:, :, None] * tint
    if noise is not None:
        img = add_noise(img, noise, _contrast(noise, lighting, truth), rng)
    out = quantise(img, dt)
    if not return_truth:
        return out
    fibre_truth = tuple(CurveTruth(f.xy_px, f.thickness_px, f.intensity, f.cap, (f.xy_px,))
                        for f in fibres)
    return out, FrameTruth(truth.size, truth.transform, truth.curves, truth.table,
                           fibre_truth, specks, shadow)


def _contrast(noise: Noise, lighting: Lighting, truth: FrameTruth) -> float:
    if noise.contrast is not None:
        return noise.contrast
    levels = [c.intensity for c in truth.curves]
    c = max((abs(v - lighting.background) for v in levels), default=0.0)
    return c if c > 0 else lighting.background


__all__ = ["CurveTruth", "FrameTruth", "SceneTransform", "TableTruth",
           "curve_coverage", "frame_truth", "render_frame"]
