"""What to draw and how: small frozen option objects for :func:`~.render.render_frame`.

Grey levels (``intensity``, ``background``) are fractions of the output's full scale, before
illumination; all lengths are in pixels, in the coordinates of :mod:`foldvision.synth.render`.
Every object validates itself on construction and names the offending field.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

CAPS = ("square", "round")


def _number(owner: str, name: str, value, *, lo=None, hi=None, lo_open=False) -> float:
    where = f"{owner}.{name}"
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be a number, got {value!r}") from None
    bad = not np.isfinite(v) or (lo is not None and (v <= lo if lo_open else v < lo)) \
        or (hi is not None and v > hi)
    if bad:
        rng = f"{'(' if lo_open else '['}{lo if lo is not None else '-inf'}, " \
              f"{hi if hi is not None else 'inf'}]"
        raise ValueError(f"{where} must be a finite number in {rng}, got {value!r}")
    return v


def _pair(owner: str, name: str, value, *, lo=0.0, lo_open=True) -> tuple[float, float]:
    where = f"{owner}.{name}"
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be a (low, high) pair, got {value!r}") from None
    a = _number(owner, name, a, lo=lo, lo_open=lo_open)
    b = _number(owner, name, b, lo=lo, lo_open=lo_open)
    if b < a:
        raise ValueError(f"{where} must have low <= high, got {value!r}")
    return a, b


def as_polyline(value, where: str) -> np.ndarray:
    """Validate an (n, 2) polyline of (x, y) pixel coordinates; return a read-only copy.

    Consecutive repeated vertices are dropped (they carry no direction); at least two
    distinct vertices must remain.
    """
    try:
        xy = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be an (n, 2) array of (x, y) pixel coordinates, "
                         f"got {type(value).__name__}") from None
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"{where} must have shape (n, 2) with columns (x, y), "
                         f"got shape {xy.shape}")
    if xy.shape[0] == 0:
        raise ValueError(f"{where} is empty: a polyline needs at least two vertices")
    if not np.all(np.isfinite(xy)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(xy), axis=1))[0])
        raise ValueError(f"{where} has a non-finite vertex (first at index {bad}); "
                         "remove NaN/inf points before rendering")
    if np.abs(xy).max() > 1e6:
        raise ValueError(f"{where} has coordinates beyond 1e6 px; clip the curve first")
    keep = np.concatenate([[True], np.any(np.diff(xy, axis=0) != 0, axis=1)])
    xy = xy[keep]
    if len(xy) < 2:
        raise ValueError(f"{where} needs at least two distinct vertices, got {len(xy)}")
    xy.flags.writeable = False
    return xy


@dataclass(frozen=True, eq=False)
class Curve:
    """A sheet's centreline, seen edge-on, as a dense sub-pixel polyline.

    Parameters
    ----------
    xy_px : (n, 2) array
        Vertices (x = column, y = row), in scene pixel coordinates (before camera tilt).
    thickness_px : float
        Sheet thickness, px (> 0; 0.5 is a faint ridge, 40 a thick band).
    intensity : float
        Grey level of the sheet, fraction of full scale; darker or brighter than the
        background sets the polarity.
    cap : {"square", "round"}
        End shape. Square (default) ends flat across the end tangent, so two curves that
        share an end point and tangent join without a seam (coverages add); round ends are
        half-discs.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0, 300, 1201)
    >>> c = Curve(np.c_[x, 100 + 30 * np.sin(x / 50)], thickness_px=3.0, intensity=0.1)
    """

    xy_px: np.ndarray
    thickness_px: float = 2.0
    intensity: float = 0.15
    cap: str = "square"

    def __post_init__(self):
        object.__setattr__(self, "xy_px", as_polyline(self.xy_px, "Curve.xy_px"))
        _check_sheet(self, "Curve")


@dataclass(frozen=True, eq=False)
class MovingCurve:
    """A curve that moves during the exposure: the frame averages its sub-exposure renders.

    Parameters
    ----------
    path : callable or sequence of (n, 2) arrays
        ``path(tau)`` gives the polyline at exposure fraction tau in [0, 1]; it is sampled at
        the ``n_sub`` mid-points ``tau = (k + 0.5) / n_sub``, so a uniform motion averages to
        its mid-exposure position. A sequence gives the sub-exposure polylines directly
        (equal weights; ``n_sub`` is then ignored).
    thickness_px, intensity, cap
        As for :class:`Curve`.
    n_sub : int
        Sub-exposure count for a callable path.
    """

    path: Callable[[float], np.ndarray] | Sequence[np.ndarray]
    thickness_px: float = 2.0
    intensity: float = 0.15
    cap: str = "square"
    n_sub: int = 16

    def __post_init__(self):
        if not callable(self.path):
            if isinstance(self.path, np.ndarray) or not isinstance(self.path, Sequence) \
                    or len(self.path) == 0:
                raise ValueError("MovingCurve.path must be a callable tau -> (n, 2) polyline "
                                 "or a non-empty list of (n, 2) polylines")
            object.__setattr__(self, "path", tuple(
                as_polyline(p, f"MovingCurve.path[{i}]") for i, p in enumerate(self.path)))
        if not isinstance(self.n_sub, (int, np.integer)) or self.n_sub < 1:
            raise ValueError(f"MovingCurve.n_sub must be a positive int, got {self.n_sub!r}")
        _check_sheet(self, "MovingCurve")

    def taus(self) -> np.ndarray:
        """Exposure fractions of the sub-exposures (mid-points of equal slices)."""
        n = self.n_sub if callable(self.path) else len(self.path)
        return (np.arange(n) + 0.5) / n

    def polylines(self) -> list[np.ndarray]:
        """The validated sub-exposure polylines, in scene coordinates."""
        if not callable(self.path):
            return list(self.path)
        return [as_polyline(self.path(float(t)), f"MovingCurve.path({t:g})")
                for t in self.taus()]

    def mid_exposure(self) -> np.ndarray:
        """The mid-exposure polyline: ``path(0.5)``, or for a list the vertex-wise mean
        (equal shapes; for a uniform motion this is the mid-exposure position), else the
        middle element."""
        if callable(self.path):
            return as_polyline(self.path(0.5), "MovingCurve.path(0.5)")
        shapes = {p.shape for p in self.path}
        if len(shapes) == 1:
            return as_polyline(np.mean(np.stack(self.path), axis=0), "MovingCurve.path mean")
        return self.path[len(self.path) // 2]


def _check_sheet(obj, owner):
    object.__setattr__(obj, "thickness_px",
                       _number(owner, "thickness_px", obj.thickness_px, lo=0.0, lo_open=True))
    object.__setattr__(obj, "intensity", _number(owner, "intensity", obj.intensity, lo=0, hi=1))
    if obj.cap not in CAPS:
        raise ValueError(f"{owner}.cap must be one of {CAPS}, got {obj.cap!r}")


@dataclass(frozen=True)
class Lighting:
    """Background and illumination.

    The illumination multiplies the whole scene (sheet, table, background):
    ``L = (1 + gradient * u / r) * (1 - vignetting * (rho / r)^2)``, with u the position
    along ``gradient_angle_deg`` (0 = towards +x, 90 = towards +y, i.e. down) and rho the
    distance from the image centre, both over the half-diagonal r. So ``gradient`` is the
    fractional brightening one half-diagonal from the centre along its direction (at the
    corner it points to, for a diagonal direction), ``vignetting`` the fractional loss at
    the corners.
    """

    background: float = 0.8
    gradient: float = 0.0
    gradient_angle_deg: float = 0.0
    vignetting: float = 0.0

    def __post_init__(self):
        for name, lo, hi in (("background", 0, 1), ("gradient", -0.9, 0.9),
                             ("gradient_angle_deg", None, None), ("vignetting", 0, 0.9)):
            object.__setattr__(self, name, _number("Lighting", name, getattr(self, name),
                                                   lo=lo, hi=hi))


@dataclass(frozen=True)
class Table:
    """The substrate: everything below the line ``y = y_px`` of the scene (before tilt).

    ``texture`` is the standard deviation of a smooth random grey-level texture (fraction
    of full scale), correlated over about ``texture_scale_px``.
    """

    y_px: float
    intensity: float = 0.45
    texture: float = 0.0
    texture_scale_px: float = 6.0

    def __post_init__(self):
        object.__setattr__(self, "y_px", _number("Table", "y_px", self.y_px))
        object.__setattr__(self, "intensity",
                           _number("Table", "intensity", self.intensity, lo=0, hi=1))
        object.__setattr__(self, "texture", _number("Table", "texture", self.texture, lo=0))
        object.__setattr__(self, "texture_scale_px", _number(
            "Table", "texture_scale_px", self.texture_scale_px, lo=1.0))


@dataclass(frozen=True)
class Camera:
    """Pose and optics.

    Parameters
    ----------
    tilt_deg : float
        Roll of the camera: the whole scene (curves and table) is rotated by this angle about
        ``pivot_px``; positive turns it clockwise on screen (rows grow down), so the table
        line's row rises by ``tan(tilt)`` per column. See :class:`~.render.SceneTransform`.
    pivot_px : (x, y) or None
        Centre of the rotation; None is the image centre ``((w - 1) / 2, (h - 1) / 2)``.
    psf_sigma_px : float
        Gaussian optical blur, applied analytically to sheets, fibres and the table edge.
    image_blur_sigma_px : float
        Extra Gaussian blur of the finished image (texture, dust, shadows included), px.
    tint : (3,) floats or None
        Per-channel gains for colour output, in the array's channel order.
    """

    tilt_deg: float = 0.0
    pivot_px: tuple[float, float] | None = None
    psf_sigma_px: float = 0.6
    image_blur_sigma_px: float = 0.0
    tint: tuple[float, float, float] | None = None

    def __post_init__(self):
        object.__setattr__(self, "tilt_deg",
                           _number("Camera", "tilt_deg", self.tilt_deg, lo=-45, hi=45))
        if self.pivot_px is not None:
            try:
                px, py = self.pivot_px
            except (TypeError, ValueError):
                raise ValueError(f"Camera.pivot_px must be an (x, y) pair or None, got "
                                 f"{self.pivot_px!r}") from None
            object.__setattr__(self, "pivot_px", (_number("Camera", "pivot_px", px),
                                                  _number("Camera", "pivot_px", py)))
        for name in ("psf_sigma_px", "image_blur_sigma_px"):
            object.__setattr__(self, name, _number("Camera", name, getattr(self, name), lo=0))
        if self.tint is not None:
            tint = tuple(_number("Camera", "tint", v, lo=0) for v in np.ravel(self.tint))
            if len(tint) != 3:
                raise ValueError(f"Camera.tint must have 3 gains, got {len(tint)}")
            object.__setattr__(self, "tint", tint)


@dataclass(frozen=True)
class Noise:
    """Sensor noise, added before quantisation.

    Shot noise: a pixel at level I (fraction of full scale) collects ``I * full_well``
    electrons; its variance is the mean (the Gaussian approximation of Poisson, exact in
    mean and variance, good above ~20 electrons). None turns it off. Read noise: Gaussian,
    standard deviation ``read_pct`` % of the contrast, which is ``contrast`` if given, else
    the largest |sheet intensity - background| in the frame.
    """

    full_well: float | None = 20000.0
    read_pct: float = 1.0
    contrast: float | None = None

    def __post_init__(self):
        if self.full_well is not None:
            object.__setattr__(self, "full_well", _number("Noise", "full_well",
                                                          self.full_well, lo=0, lo_open=True))
        object.__setattr__(self, "read_pct", _number("Noise", "read_pct", self.read_pct, lo=0))
        if self.contrast is not None:
            object.__setattr__(self, "contrast", _number("Noise", "contrast", self.contrast,
                                                         lo=0, lo_open=True, hi=1))


@dataclass(frozen=True)
class Distractors:
    """Things a real frame has that are not the sheet; drawn at random from ``rng``.

    ``fibres`` loose strands attached to the sheets' edges (curved, short, thin, the sheet's
    intensity); ``dust`` dark specks on the optics (multiplicative, depth = fraction of light
    lost at the centre); a soft elliptical shadow darkening the scene by ``shadow_depth``
    over a ``shadow_softness_px`` edge (0 = none).
    """

    fibres: int = 0
    fibre_length_px: tuple[float, float] = (6.0, 30.0)
    fibre_thickness_px: tuple[float, float] = (0.5, 1.5)
    dust: int = 0
    dust_radius_px: tuple[float, float] = (0.5, 2.5)
    dust_depth: tuple[float, float] = (0.1, 0.5)
    shadow_depth: float = 0.0
    shadow_softness_px: float = 40.0

    def __post_init__(self):
        for name in ("fibres", "dust"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"Distractors.{name} must be a count >= 0, got {v!r}")
        for name in ("fibre_length_px", "fibre_thickness_px", "dust_radius_px"):
            object.__setattr__(self, name, _pair("Distractors", name, getattr(self, name)))
        depth = _pair("Distractors", "dust_depth", self.dust_depth, lo=0.0, lo_open=False)
        if depth[1] > 1:
            raise ValueError(f"Distractors.dust_depth must lie in [0, 1], got {self.dust_depth}")
        object.__setattr__(self, "dust_depth", depth)
        object.__setattr__(self, "shadow_depth",
                           _number("Distractors", "shadow_depth", self.shadow_depth, lo=0, hi=1))
        object.__setattr__(self, "shadow_softness_px", _number(
            "Distractors", "shadow_softness_px", self.shadow_softness_px, lo=1.0))
