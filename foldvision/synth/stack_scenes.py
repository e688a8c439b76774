"""Stack scenes: a strip folded n times seen from the side, a disc folded n times from above.

Side view (``[stack] view = "side"``)
-------------------------------------
A synthetic test of counting U-turns and measuring the sheet each one uses; it is *not* a
mechanical model of a stack. Physical frame (mm): x along the table, y up from the centreline
of the bottom layer (the theory's y = 0). The strip starts at the left on the table, runs
right, and turns over n times at alternating ends (fold 1 at the right end, fold 2 at the
left, ...); layer k (k = 0..n) lies flat at height k t on layer k - 1, t the drawn thickness,
so neighbouring layers touch. U-turn k is the theory's fold (:func:`~foldvision.theory.
solve_fold` with ``end_height = t / l_eg``) lifting off layer k - 1 at ``lift_k`` and landing
on it one thickness up, a gap ``delta_k`` back; a left-end U-turn is its mirror image. A gap
at or above delta_+ draws the delta_+ loop, whose end arrives flat, so the landing joins the
next layer with continuous tangent and zero curvature; below delta_+ the end lands at an
angle and the flat layer after it starts with a kink (an approximation: a real sheet would
round that corner).

Placement (the pyramid): a loop's body spans from its touchdown to its nose, which bulges
``X_k`` past the lift-off. The next loop at the same end lifts off one clearance ``c``
inside the previous loop's touchdown *after* its own bulge, so loops at one end form a
staircase inwards and never overlap (nor do loops at opposite ends: each layer lies inside
the one below). Every layer's length is then ``D + const``, D the distance between the
first two lift-offs, and D is solved so the strip's total arc length is L. The bottom layer
starts under the nose of the outer left loop; the top layer ends where the next U-turn would
lift off. The staircase spends strip on flat layers, so a scene needs more strip than its
folds alone use (the error names the shortest that fits), and the theory's fold-count
bounds for that length (in [meta]) may exceed the count drawn.

Approximations, stated: each loop is the single-fold equilibrium on a rigid flat lower layer
(the layers under it are not bent by its weight, the loops do not load one another, the
tension the layers carry is ignored); all same-end loops differ only by the layers'
thickness in height; the kinks above. Truth comes from these shapes, never from the image:
fold count, per-fold sheet length (delta + b of each loop, mm), each loop's nose (the apex,
where the tangent is vertical in the scene), top, lift-off and touchdown (image px), the
whole centreline.

Top view (``[stack] view = "top"``)
-----------------------------------
A disc of radius R folded n times is a sector of angle alpha = pi / 2^(n-1) (the theory's
rule, :mod:`foldvision.theory.stacking`; n = 0 is the flat disc) seen from above, flat on a
plate. It is drawn with the exact area of each pixel inside the sector
(:func:`sector_coverage`: clipped polygons against a disc, in closed form), then the optical
blur as a sampled Gaussian (which keeps the total exactly; the pixel values match the
continuous blur of the box-sampled scene to the sampling of a Gaussian of sigma >~ 0.5 px),
then the imaging's texture, illumination, dust, shadow and noise. The folded layers' own
thickness, the rounded fold lines and any bulge at the apex are not drawn.

Every coordinate written is in the image (after the camera's tilt, from the renderer's own
:class:`~foldvision.synth.render.SceneTransform`); scene-level truth goes under ``[meta]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..theory import FoldSolution, disc_fold_bounds, flat_end, flip, solve_fold, strip_fold_bounds
from ._distractors import apply_dust, shadow_field
from ._sector import sector_coverage
from .imaging import Imaging
from .noise import add_noise, quantise
from .options import Curve
from .render import _illumination, frame_truth, render_frame
from .scenes import Material, _meta
from .writer import SceneWriter

#: how far inwards the next same-end loop stands from the previous one's touchdown, and the
#: shortest flat layer allowed, in l_eg (at least 3 thicknesses)
CLEARANCE_OVER_L = 0.2


def _count(name: str, flag: str, value, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        raise ValueError(f"{name} ({flag}) must be an integer >= {lo}, got {value!r}")
    return int(value)


def _positive(name: str, flag: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} ({flag}) must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} ({flag}) must be a positive finite number, got {value!r}")
    return v


# ==================================================================== side view: geometry

@dataclass(frozen=True)
class UTurn:
    """One U-turn of a stack, in mm (physical frame of the module docstring)."""

    index: int             # 1-based fold number
    end: str               # "right" or "left"
    solution: FoldSolution
    gap_mm: float          # the loop's own gap, lift-off to touchdown (delta - dead length)
    b_mm: float
    bulge_mm: float        # how far the nose stands out past the lift-off
    lift_x_mm: float
    base_y_mm: float       # centreline height of the layer it lifts off

    @property
    def sign(self) -> int:
        return 1 if self.end == "right" else -1

    @property
    def touchdown_x_mm(self) -> float:
        return self.lift_x_mm - self.sign * self.gap_mm

    @property
    def length_mm(self) -> float:
        """Sheet the fold uses: its free length plus the lower layer under the loop."""
        return self.gap_mm + self.b_mm

    def shape(self, l_eg_mm: float, n_points: int) -> dict[str, np.ndarray]:
        """The loop in mm: s (from its lift-off), x, y, theta, kappa_per_mm; mirrored at the
        left end (x -> -x, theta -> pi - theta, curvature changes sign)."""
        smp = self.solution.sample(n_points)
        sg = self.sign
        return {"s": smp["s"] * l_eg_mm, "x": self.lift_x_mm + sg * smp["x"] * l_eg_mm,
                "y": self.base_y_mm + smp["y"] * l_eg_mm,
                "theta": smp["theta"] if sg > 0 else np.pi - smp["theta"],
                "kappa": sg * smp["kappa"] / l_eg_mm}


@dataclass(frozen=True)
class StackGeometry:
    """A folded strip: its U-turns, where it starts and ends, every flat layer's length."""

    length_mm: float
    l_eg_mm: float
    thickness_mm: float
    clearance_mm: float
    folds: tuple[UTurn, ...]
    start_x_mm: float
    end_x_mm: float
    layer_lengths_mm: tuple[float, ...]   # layer 0 (on the table) .. layer n (on top)

    def centreline(self, step_mm: float) -> tuple[dict[str, np.ndarray], list[int]]:
        """The whole strip from its start: s, x, y, theta, kappa (mm, per mm), vertices at
        most ``step_mm`` apart on the loops; and the vertex index of each loop's top."""
        n_loop = max(400, int(np.ceil(max(f.b_mm for f in self.folds) / step_mm)) + 1)
        keys = ("s", "x", "y", "theta", "kappa")
        parts: list[dict] = []
        tops: list[int] = []
        count, s_end = 0, 0.0

        def add(piece: dict, skip_first: bool) -> None:
            # consecutive pieces share their joining vertex: keep it once; s is the exact
            # arc length (the theory's s on a loop), not the polyline's chord sum
            nonlocal count, s_end
            piece = {k: piece[k][1:] if skip_first else piece[k] for k in keys}
            piece["s"] = piece["s"] + s_end
            s_end = float(piece["s"][-1])
            parts.append(piece)
            count += piece["x"].size

        def flat(x0: float, x1: float, y: float, theta: float) -> dict:
            k = max(2, int(np.ceil(abs(x1 - x0) / (8 * step_mm))) + 1)   # straight: few vertices
            return {"s": np.linspace(0.0, abs(x1 - x0), k), "x": np.linspace(x0, x1, k),
                    "y": np.full(k, y), "theta": np.full(k, theta), "kappa": np.zeros(k)}

        x_from = self.start_x_mm
        for i, f in enumerate(self.folds):
            add(flat(x_from, f.lift_x_mm, f.base_y_mm, 0.0 if f.sign > 0 else np.pi), i > 0)
            loop = f.shape(self.l_eg_mm, n_loop)
            tops.append(count - 1 + int(np.argmax(loop["y"])))
            add(loop, True)
            x_from = f.touchdown_x_mm
        last = self.folds[-1]
        add(flat(x_from, self.end_x_mm, last.base_y_mm + self.thickness_mm,
                 np.pi if last.sign > 0 else 0.0), True)
        return {k: np.concatenate([p[k] for p in parts]) for k in keys}, tops


def _fold_for(gap: float, end_height: float) -> FoldSolution:
    sol = solve_fold(delta=gap, end_height=end_height)
    if not sol.success:
        raise RuntimeError(f"theory failed at delta = {gap:.6g} l_eg: {sol.message}")
    if not sol.is_fold:
        raise ValueError(f"gaps_over_l (--fold-gaps): {gap:g} l_eg is below the flip for a "
                         f"sheet {end_height:.3g} l_eg thick (regime {sol.regime!r}); use a "
                         f"larger gap")
    return sol


def stack_geometry(folds: int, length_mm: float, l_eg_mm: float, thickness_mm: float, *,
                   gaps_over_l=None, clearance_over_l: float = CLEARANCE_OVER_L) -> StackGeometry:
    """Lay out a strip of ``length_mm`` folded ``folds`` times (module docstring).

    Parameters
    ----------
    folds : int >= 1
    length_mm, l_eg_mm, thickness_mm : float
        Strip length, elasto-gravity length and the layer spacing (the drawn thickness).
    gaps_over_l : float or sequence of ``folds`` floats, optional
        Each U-turn's gap in l_eg, in [delta_-, delta_+] (a gap past delta_+ draws the
        delta_+ loop); default delta_+ for all (ends arriving flat).

    Raises
    ------
    ValueError
        Bad input (naming it), or a strip too short for this many folds (giving the
        shortest that fits).
    """
    n = _count("folds", "--folds", folds, 1)
    L = _positive("length_mm", "--length-m", length_mm)
    l_eg = _positive("l_eg_mm", "--l-eg-mm", l_eg_mm)
    t = _positive("thickness_mm", "--h-um or --thickness-px", thickness_mm)
    if t / l_eg >= 0.1:
        raise ValueError(f"thickness_mm: a sheet {t:g} mm thick is {t / l_eg:.2f} l_eg; the "
                         f"stack layout needs t < 0.1 l_eg")
    lo, hi = flip().delta, flat_end().delta
    gaps = np.full(n, hi) if gaps_over_l is None else np.atleast_1d(np.asarray(gaps_over_l, float))
    if gaps.size == 1:
        gaps = np.full(n, gaps[0])
    if gaps.size != n or not np.all(np.isfinite(gaps)) or gaps.min() < lo:
        raise ValueError(f"gaps_over_l (--fold-gaps) must be one gap or {n} gaps (one per fold), "
                         f"each >= delta_- = {lo:.4f} l_eg; got {gaps_over_l!r}")
    e = t / l_eg
    cache: dict[float, FoldSolution] = {}
    sols = [cache.setdefault(float(g), _fold_for(float(g), e)) for g in gaps]
    gap = [(s.delta - s.dead_length) * l_eg for s in sols]
    bulge = [float(s.sample(2001)["x"].max()) * l_eg for s in sols]
    c = max(clearance_over_l * l_eg, 3.0 * t)

    def lifts(D: float) -> list[float]:
        # index k = 1..n+1 (k = n + 1 is where the next U-turn would lift off)
        bx = bulge + [bulge[-1]]
        lift = [np.nan, 0.0, -D]
        for k in range(3, n + 2):
            step = gap[k - 3] + bx[k - 1] + c
            lift.append(lift[k - 2] - step if k % 2 else lift[k - 2] + step)
        return lift

    def layers(D: float) -> tuple[list[float], list[float]]:
        lift = lifts(D)
        start = lift[2] - (bulge[1] if n >= 2 else bulge[0])
        lens = [lift[1] - start]
        for k in range(1, n + 1):
            td = lift[k] - (1 if k % 2 else -1) * gap[k - 1]
            lens.append(td - lift[k + 1] if k % 2 else lift[k + 1] - td)
        return lift, lens

    # every layer's length is D + const, so the total is linear in D with slope n + 1
    total0 = sum(layers(0.0)[1]) + sum(s.b * l_eg for s in sols)
    D = (L - total0) / (n + 1)
    lift, lens = layers(D)
    if min(lens) < c:
        D_min = D + c - min(lens)
        need = total0 + (n + 1) * D_min
        raise ValueError(f"length_mm (--length-m): a strip of {L:g} mm cannot hold {n} folds "
                         f"of this gap in the stack layout: it needs at least {need:.1f} mm "
                         f"({need / l_eg:.2f} l_eg)")
    turns = tuple(UTurn(k, "right" if k % 2 else "left", sols[k - 1], gap[k - 1],
                        sols[k - 1].b * l_eg, bulge[k - 1], float(lift[k]), (k - 1) * t)
                  for k in range(1, n + 1))
    start = lift[2] - (bulge[1] if n >= 2 else bulge[0])
    return StackGeometry(L, l_eg, t, c, turns, float(start), float(lift[n + 1]),
                         tuple(float(v) for v in lens))


# ==================================================================== side view: frames

def _interp_at(s_q: float, s: np.ndarray, *arrays) -> list[float]:
    return [float(np.interp(s_q, s, a)) for a in arrays]


def render_stack_side(geo: StackGeometry, imaging: Imaging, *, rng=None, frame: int = 0):
    """Render a side view of the stack; return (image, truth row, per-fold rows, centreline).

    Raises ValueError if the stack does not fit the frame at this scale.
    """
    mpp = imaging.mm_per_px
    h, w = imaging.size
    t_px = geo.thickness_mm / mpp
    cl, tops = geo.centreline(0.5 * mpp)
    x_lo, x_hi = float(cl["x"].min()), float(cl["x"].max())
    top = float(cl["y"].max())
    y0 = imaging.baseline_frac * (h - 1)
    if (x_hi - x_lo) / mpp > 0.94 * w or top / mpp > 0.9 * y0:
        raise ValueError(f"the stack ({(x_hi - x_lo) / mpp:.0f} x {top / mpp:.0f} px) does not "
                         f"fit a {w} x {h} frame at {mpp} mm/px: use a coarser --mm-per-px, a "
                         f"larger --size or a shorter strip")
    x0 = 0.5 * (w - 1) - 0.5 * (x_lo + x_hi) / mpp

    def to_px(x, y):
        return np.stack([x0 + np.asarray(x) / mpp, y0 - np.asarray(y) / mpp], -1)

    xy = to_px(cl["x"], cl["y"])
    # one curve from each loop's top to the next: a layer and the layer lying on it, or a
    # loop's two branches, are never in one polyline (the nearest point of a polyline wins)
    cuts = [0] + tops + [xy.shape[0] - 1]
    level = imaging.sheet_intensity
    curves = [Curve(xy[a:b + 1], thickness_px=t_px, intensity=level, cap="square")
              for a, b in zip(cuts[:-1], cuts[1:])]
    opts = imaging.options(y0 + 0.5 * t_px)            # the bottom layer lies on the table
    img = render_frame(curves, rng=rng, **opts)
    truth = frame_truth(curves, size=opts["size"], table=opts["table"], camera=opts["camera"])
    T, tt = truth.transform, truth.table
    slope = tt.direction[1] / tt.direction[0]
    row0 = float(tt.point_px[1] - slope * tt.point_px[0]) - 0.5 * t_px / tt.direction[0]
    fold_rows = []
    n_dense = 4001
    for f in geo.folds:
        sh = f.shape(geo.l_eg_mm, n_dense)
        # nose: the first point where the tangent is vertical (theta = pi/2 on the loop
        # before mirroring); top: the highest point, at the theory's s_H
        th = sh["theta"] if f.sign > 0 else np.pi - sh["theta"]
        i = int(np.argmax(th >= np.pi / 2))
        s_nose = np.interp(np.pi / 2, th[i - 1:i + 1], sh["s"][i - 1:i + 1])
        nose = _interp_at(s_nose, sh["s"], sh["x"], sh["y"])
        top_pt = _interp_at(f.solution.s_H * geo.l_eg_mm, sh["s"], sh["x"], sh["y"])
        pts = T.apply(to_px(*np.array([[f.lift_x_mm, f.base_y_mm], nose, top_pt,
                                       [f.touchdown_x_mm, f.base_y_mm + geo.thickness_mm]]).T))
        fold_rows.append({
            "frame": frame, "fold": f.index, "end": f.end, "layer_below": f.index - 1,
            "gap_mm": f.gap_mm, "b_mm": f.b_mm, "fold_length_mm": f.length_mm,
            "fold_length_over_l": f.length_mm / geo.l_eg_mm, "H_mm": f.solution.H * geo.l_eg_mm,
            "end_angle_deg": float(np.degrees(f.solution.end_angle)), "regime": f.solution.regime,
            "liftoff_x_px": pts[0, 0], "liftoff_y_px": pts[0, 1],
            "apex_x_px": pts[1, 0], "apex_y_px": pts[1, 1],
            "top_x_px": pts[2, 0], "top_y_px": pts[2, 1],
            "touchdown_x_px": pts[3, 0], "touchdown_y_px": pts[3, 1]})
    img_xy = T.apply(xy)
    lengths = [f.length_mm for f in geo.folds]
    row = {"frame": frame, "fold_count": len(geo.folds), "length_mm": geo.length_mm,
           "fold_length_mean_mm": float(np.mean(lengths)), "fold_length_min_mm": min(lengths),
           "fold_length_max_mm": max(lengths), "l_eg_mm": geo.l_eg_mm,
           "thickness_mm": geo.thickness_mm, "thickness_px": t_px,
           "start_x_px": img_xy[0, 0], "start_y_px": img_xy[0, 1],
           "end_x_px": img_xy[-1, 0], "end_y_px": img_xy[-1, 1],
           "table_row_at_col0_px": row0, "table_slope": float(slope)}
    centreline = {"frame": np.full(cl["s"].size, frame), "s_mm": cl["s"], "x_mm": cl["x"],
                  "y_mm": cl["y"], "x_px": img_xy[:, 0], "y_px": img_xy[:, 1],
                  "theta": cl["theta"], "kappa_per_mm": cl["kappa"]}
    return img, row, fold_rows, centreline


def _sheet_and_thickness(material: Material | None, l_eg_mm, thickness_mm):
    if material is not None:
        return material.sheet_table(), material.l_eg_mm, material.thickness_m * 1e3
    if l_eg_mm is None:
        raise ValueError("l_eg_mm (--l-eg-mm): give the sheet's l_eg or its material (--E, --h-um)")
    return {"l_eg_mm": float(l_eg_mm)}, float(l_eg_mm), thickness_mm


def stack_side_scene(out, *, folds: int, length_mm: float, l_eg_mm: float | None = None,
                     material: Material | None = None, thickness_mm: float | None = None,
                     gaps_over_l=None, imaging: Imaging = Imaging(), seed: int = 0,
                     command: str | None = None) -> Path:
    """Write a one-frame side-view stack scene (strip of ``length_mm`` folded ``folds`` times).

    The layers are spaced by the *drawn* thickness (``Imaging.thickness_px`` if set, else the
    physical one), so they touch in the image. Writes scene.toml, the frame, truth.csv,
    truth_folds.csv (one row per U-turn) and truth_centerlines.csv.
    """
    sheet, l_eg, t_phys = _sheet_and_thickness(material, l_eg_mm, thickness_mm)
    t_mm = imaging.sheet_thickness_px(t_phys) * imaging.mm_per_px
    geo = stack_geometry(folds, length_mm, l_eg, t_mm, gaps_over_l=gaps_over_l)
    sheet = {**sheet, "length_m": geo.length_mm * 1e-3}
    bounds = strip_fold_bounds(geo.length_mm / l_eg)
    lengths = [f.length_mm for f in geo.folds]
    doc = {"kind": "stack", "frames": "*.png", "camera": {"mm_per_px": imaging.mm_per_px},
           "sheet": sheet, "stack": {"view": "side"},
           "meta": _meta(command, seed, imaging, fold_count=len(geo.folds),
                         fold_lengths_mm=lengths,
                         fold_gaps_over_l=[f.gap_mm / l_eg for f in geo.folds],
                         length_mm=geo.length_mm, l_eg_mm=l_eg, layer_spacing_mm=t_mm,
                         clearance_mm=geo.clearance_mm,
                         theory_fold_count_bounds=[bounds.n_min, bounds.n_max])}
    w = SceneWriter(out, doc, comment="synthetic stack (side view) made by foldvision synth; "
                    "truth in truth.csv and truth_folds.csv", expected_frames=1)
    try:
        img, row, fold_rows, cl = render_stack_side(geo, imaging, rng=np.random.default_rng(seed))
        name = w.add_frame(img, row, cl)
        df = pd.DataFrame(fold_rows)
        df.insert(1, "file", name)
        w.add_file("truth_folds.csv", df.to_csv(index=False, float_format="%.10g").encode())
    except BaseException:
        w.abort()
        raise
    return w.commit()


# ==================================================================== top view

@dataclass(frozen=True)
class Sector:
    """A folded disc seen from above, in image pixels (angles as in :func:`sector_coverage`)."""

    folds: int
    apex_px: tuple[float, float]
    radius_px: float
    bisector: float        # direction of the sector's axis, radians

    @property
    def alpha(self) -> float:
        return math.pi / 2 ** (self.folds - 1)

    @property
    def start_angle(self) -> float:
        return self.bisector - 0.5 * self.alpha

    def extent(self) -> np.ndarray:
        """(x_min, y_min, x_max, y_max) relative to the apex: apex, arc ends, arc extremes."""
        ang = [self.start_angle, self.start_angle + self.alpha]
        k = np.arange(-8, 9) * (np.pi / 2)
        ang += [a for a in k if self.start_angle <= a <= self.start_angle + self.alpha]
        p = np.vstack([[0.0, 0.0], self.radius_px * np.c_[np.cos(ang), np.sin(ang)]])
        return np.r_[p.min(axis=0), p.max(axis=0)]


def _plate(size, level: float, texture: float, rng, scale: float = 6.0) -> np.ndarray:
    """The plate: a flat grey level with a smooth random texture of std ``texture``."""
    h, w = size
    img = np.full(size, level, np.float32)
    if texture > 0:
        coarse = rng.standard_normal((int(h / scale) + 4, int(w / scale) + 4)).astype(np.float32)
        tex = cv2.resize(coarse, (int(coarse.shape[1] * scale), int(coarse.shape[0] * scale)),
                         interpolation=cv2.INTER_CUBIC)[:h, :w]
        tex -= tex.mean()
        img += tex * np.float32(texture / tex.std())
    return img


def render_sector(sector: Sector, imaging: Imaging, *, rng=None) -> np.ndarray:
    """Render the top view of a folded disc (module docstring) with the imaging's options.

    Random draws, in order: plate texture, shadow, dust, noise. Loose fibres are not drawn.
    """
    rng = np.random.default_rng(rng)
    opts = imaging.options(None)
    size, lighting, camera = opts["size"], opts["lighting"], opts["camera"]
    cov = sector_coverage(size, sector.apex_px, sector.radius_px, sector.start_angle,
                          sector.alpha).astype(np.float32)
    if camera.psf_sigma_px > 0:
        cov = cv2.GaussianBlur(cov, (0, 0), camera.psf_sigma_px, borderType=cv2.BORDER_CONSTANT)
    img = _plate(size, lighting.background, imaging.table_texture, rng)
    img += (np.float32(imaging.sheet_intensity) - img) * cov
    field = _illumination(size, lighting)
    if field is not None:
        img *= field
    spec = opts["distractors"]
    if spec is not None and spec.shadow_depth > 0:
        img *= shadow_field(size, spec, rng)[0]
    if spec is not None and spec.dust > 0:
        apply_dust(img, spec, camera.psf_sigma_px, rng)
    if camera.image_blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), camera.image_blur_sigma_px,
                               borderType=cv2.BORDER_REFLECT)
    if opts["channels"] == 3:
        img = np.repeat(img[:, :, None], 3, axis=2)
    if opts["noise"] is not None:
        img = add_noise(img, opts["noise"], imaging.contrast, rng)
    return quantise(img, opts["dtype"])


def stack_top_scene(out, *, folds: int, radius_mm: float, rotation_deg: float | None = None,
                    apex_px=None, l_eg_mm: float | None = None, material: Material | None = None,
                    imaging: Imaging = Imaging(), seed: int = 0,
                    command: str | None = None) -> Path:
    """Write a one-frame top view of a disc of ``radius_mm`` folded ``folds`` times.

    ``rotation_deg`` is the direction of the sector's axis in the scene (atan2(dy, dx) in
    image coordinates, before the camera's tilt; default: drawn from the seed); ``apex_px``
    the apex's (x, y) in the scene (default: the sector centred in the frame). The sector
    must lie inside the frame.
    """
    n = _count("folds", "--folds", folds, 0)
    R = _positive("radius_mm", "--radius-mm", radius_mm)
    rng = np.random.default_rng(seed)
    if rotation_deg is None:
        rotation_deg = float(rng.uniform(0.0, 360.0))
    rot = math.radians(_finite("rotation_deg", "--rotation-deg", rotation_deg))
    h, w = imaging.size
    opts = imaging.options(None)
    T = frame_truth([], size=opts["size"], camera=opts["camera"]).transform
    tilt = math.radians(imaging.tilt_deg)
    sec = Sector(n, (0.0, 0.0), R / imaging.mm_per_px, rot + tilt)
    ext = sec.extent()
    if apex_px is None:
        apex_img = np.array([0.5 * (w - 1), 0.5 * (h - 1)]) - 0.5 * (ext[:2] + ext[2:])
    else:
        try:
            apex_img = T.apply(np.asarray(apex_px, float).reshape(1, 2))[0]
        except ValueError:
            raise ValueError(f"apex_px (--apex-px) must be an (x, y) pair, got {apex_px!r}") from None
    sec = Sector(n, (float(apex_img[0]), float(apex_img[1])), sec.radius_px, sec.bisector)
    lo, hi = apex_img + ext[:2], apex_img + ext[2:]
    margin = 2.0 + 4.0 * imaging.psf_sigma_px
    if lo[0] < margin or lo[1] < margin or hi[0] > w - 1 - margin or hi[1] > h - 1 - margin:
        raise ValueError(f"radius_mm (--radius-mm): the sector ({hi[0] - lo[0]:.0f} x "
                         f"{hi[1] - lo[1]:.0f} px, apex at {apex_img.round(1).tolist()}) does not "
                         f"fit the {w} x {h} frame; use a coarser --mm-per-px or move --apex-px")
    if material is not None:
        sheet = {k: v for k, v in material.sheet_table().items() if k not in ("width_m", "length_m")}
        l_eg = material.l_eg_mm
    else:
        sheet = {} if l_eg_mm is None else {"l_eg_mm": float(l_eg_mm)}
        l_eg = l_eg_mm
    sheet["radius_m"] = R * 1e-3
    bounds = disc_fold_bounds(R / l_eg) if l_eg else None
    alpha = math.pi / 2 ** (n - 1)
    area_px = 0.5 * alpha * sec.radius_px ** 2
    row = {"frame": 0, "fold_count": n, "sector_angle_rad": alpha,
           "sector_angle_deg": math.degrees(alpha), "apex_x_px": sec.apex_px[0],
           "apex_y_px": sec.apex_px[1], "radius_px": sec.radius_px, "radius_mm": R,
           "bisector_deg": math.degrees(sec.bisector) % 360.0,
           "start_angle_deg": math.degrees(sec.start_angle) % 360.0,
           "area_px2": area_px, "area_mm2": area_px * imaging.mm_per_px ** 2,
           "sheet_intensity": imaging.sheet_intensity, "plate_intensity": imaging.background}
    doc = {"kind": "stack", "frames": "*.png", "camera": {"mm_per_px": imaging.mm_per_px},
           "sheet": sheet, "stack": {"view": "top"},
           "meta": _meta(command, seed, imaging, fold_count=n, sector_angle_rad=alpha,
                         radius_mm=R, rotation_deg=float(rotation_deg),
                         l_eg_mm=None if l_eg is None else float(l_eg),
                         theory_fold_count_bounds=None if bounds is None
                         else [bounds.n_min, bounds.n_max])}
    wr = SceneWriter(out, doc, comment="synthetic folded disc (top view) made by foldvision "
                     "synth; truth in truth.csv", expected_frames=1)
    try:
        wr.add_frame(render_sector(sec, imaging, rng=rng), row)
    except BaseException:
        wr.abort()
        raise
    return wr.commit()


def _finite(name: str, flag: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} ({flag}) must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} ({flag}) must be finite, got {value!r}")
    return v


# ==================================================================== CLI entry

def run_cli(args, imaging: Imaging, material: Material | None, command: str | None) -> Path:
    """``foldvision synth --kind stack|cantilever``: build the scene from parsed arguments."""
    if args.kind == "cantilever":
        from .cantilever_scenes import cantilever_scene

        if not args.overhang_mm:
            raise ValueError("a cantilever scene needs --overhang-mm (one frame per overhang)")
        return cantilever_scene(
            args.out, overhangs_mm=args.overhang_mm, l_eg_mm=args.l_eg_mm, material=material,
            areal_weight_N_m2=args.areal_weight, width_m=args.width_m,
            clamp_angle_deg=args.clamp_angle_deg, clamp_px=args.clamp_px, side=args.clamp_side,
            imaging=imaging, seed=args.seed, command=command)
    if args.kind != "stack":
        raise ValueError(f"run_cli builds stack or cantilever scenes, not {args.kind!r}")
    if args.folds is None:
        raise ValueError("a stack scene needs --folds N")
    if args.view == "top":
        if args.radius_mm is None:
            raise ValueError("a top-view stack scene needs --radius-mm (the disc's radius)")
        return stack_top_scene(args.out, folds=args.folds, radius_mm=args.radius_mm,
                               rotation_deg=args.rotation_deg, apex_px=args.apex_px,
                               l_eg_mm=args.l_eg_mm, material=material, imaging=imaging,
                               seed=args.seed, command=command)
    length_m = args.length_m if args.length_m is not None else (
        material.length_m if material is not None else None)
    if length_m is None:
        raise ValueError("a side-view stack scene needs --length-m (the strip's length)")
    return stack_side_scene(args.out, folds=args.folds, length_mm=length_m * 1e3,
                            l_eg_mm=args.l_eg_mm, material=material, gaps_over_l=args.fold_gaps,
                            imaging=imaging, seed=args.seed, command=command)
