"""Cantilever (Peirce test) scenes: a heavy strip overhanging a clamp, from the side.

Physical frame (mm): the origin at the clamp point (where the strip leaves the clamp), x
along the table away from the clamp (into the overhang), y up; the strip leaves at the clamp
angle (positive: pointing up) and droops under its own weight, the shape of
:func:`~foldvision.theory.solve_cantilever` for L / l_eg. Scene pixels: ``col = cx + side x /
mpp``, ``row = cy - y / mpp`` with side = +1 for a clamp on the left, -1 on the right; the
camera's tilt then rotates the scene into the image, and every truth coordinate written is
in the *image*, from the renderer's own transform.

Two clamp placements: at the image's edge (default; the strip comes in from outside the
frame, prolonged straight behind the clamp so no end shows, and scene.toml's [clamp] has no
x_px / y_px), or at a given point, where a dark clamp block is drawn: a square-capped band
ending on the clamp point, across the strip's tangent there, so that block and strip join
seamlessly (their coverages add). Loose fibres (``Imaging.fibres``) grow from the strip
only, never from the block; dust and the soft shadow are the imaging's.

Truth is the theory's shape, never the image: per frame the centreline (mm and px), the tip,
the chord angle, L, l_eg, the Peirce bending length and rigidity from the exact shape
(:func:`~foldvision.theory.peirce_rigidity`, defined only for a tip below the clamp) and the
elastica rigidity W l_eg^3. l_eg itself is what a cantilever scene measures, so it goes to
``[meta]`` and truth.csv, never to [sheet].
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..theory import CantileverSolution, peirce_bending_length, peirce_rigidity, solve_cantilever
from ..theory.material import G
from ._distractors import make_fibres
from .imaging import Imaging
from .options import Curve, Distractors
from .render import frame_truth, render_frame
from .scenes import Material, _meta
from .writer import SceneWriter

#: grey level of the clamp block (dark whatever the sheet's polarity, like a steel clamp)
CLAMP_INTENSITY = 0.06


@dataclass(frozen=True)
class ClampLayout:
    """Where the clamp point sits in the scene (pixels, before the camera's tilt)."""

    x_px: float
    y_px: float
    side: str           # "left": the strip runs to +x; "right": to -x
    at_edge: bool

    @property
    def sign(self) -> int:
        return 1 if self.side == "left" else -1

    def to_px(self, x_mm, y_mm, mpp: float) -> np.ndarray:
        return np.stack([self.x_px + self.sign * np.asarray(x_mm) / mpp,
                         self.y_px - np.asarray(y_mm) / mpp], -1)


def _number(name: str, flag: str, value, *, lo=None, hi=None, positive=False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} ({flag}) must be a number, got {value!r}") from None
    bad = not math.isfinite(v) or (positive and v <= 0) or (lo is not None and v <= lo) \
        or (hi is not None and v > hi)
    if bad:
        what = "a positive finite number" if positive else f"a number in ({lo}, {hi}]"
        raise ValueError(f"{name} ({flag}) must be {what}, got {value!r}")
    return v


def solve_overhang(overhang_mm: float, l_eg_mm: float,
                   clamp_angle_deg: float) -> CantileverSolution:
    """The theory's strip for one overhang.

    Raises ValueError (naming the overhang) if the solver does not succeed: an overhang far
    beyond l_eg is the usual cause, and the fix is the input.
    """
    sol = solve_cantilever(overhang_mm / l_eg_mm, clamp_angle=math.radians(clamp_angle_deg))
    if not sol.success:
        raise ValueError(f"overhangs_mm (--overhang-mm): no cantilever solution for L = "
                         f"{overhang_mm:g} mm (L/l_eg = {overhang_mm / l_eg_mm:.4g}): "
                         f"{sol.message}")
    return sol


def cantilever_layout(sols, l_eg_mm: float, imaging: Imaging, *, clamp_px=None,
                      side: str = "left") -> ClampLayout:
    """One clamp point for every frame of a scene.

    At the edge, the clamp is on the image's left (or right) border, at the height that
    centres the frames' strips vertically. ``clamp_px`` = (x, y) puts it at that *image*
    point. Raises ValueError if a strip leaves the frame.
    """
    if side not in ("left", "right"):
        raise ValueError(f"side (--clamp-side) must be 'left' or 'right', got {side!r}")
    h, w = imaging.size
    mpp = imaging.mm_per_px
    shapes = [s.sample(600) for s in sols]
    opts = imaging.options(None)
    T = frame_truth([], size=opts["size"], camera=opts["camera"]).transform
    y_hi = max(float(s["y"].max()) for s in shapes) * l_eg_mm / mpp
    y_lo = min(float(s["y"].min()) for s in shapes) * l_eg_mm / mpp
    if clamp_px is None:
        # centre the strips vertically, then slide the clamp along the row onto the image's
        # border (after the tilt, so the border is the image's, not the scene's)
        guess = T.apply([[0.0, 0.5 * (h - 1) + 0.5 * (y_hi + y_lo)]])[0]
        guess[0] = -0.5 if side == "left" else w - 0.5
        cx, cy = T.inverse([guess])[0]
        layout = ClampLayout(float(cx), float(cy), side, True)
    else:
        try:
            cx_img, cy_img = (float(v) for v in clamp_px)
        except (TypeError, ValueError):
            raise ValueError(f"clamp_px (--clamp-px) must be an (x, y) pair, "
                             f"got {clamp_px!r}") from None
        cx, cy = T.inverse([[cx_img, cy_img]])[0]
        layout = ClampLayout(float(cx), float(cy), side, False)
    margin = 2.0
    for sol, sh in zip(sols, shapes):
        # at the edge the strip's root is meant to leave the frame (the tilt may carry the
        # clamp point a pixel or two out): check it from 10 px along
        keep = sh["s"] * l_eg_mm / mpp > (10.0 if layout.at_edge else -1.0)
        xy = T.apply(layout.to_px(sh["x"][keep] * l_eg_mm, sh["y"][keep] * l_eg_mm, mpp))
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        if lo.min() < margin or hi[0] > w - 1 - margin or hi[1] > h - 1 - margin:
            raise ValueError(f"overhangs_mm (--overhang-mm): the strip of L = "
                             f"{sol.L_over_l * l_eg_mm:g} mm leaves the {w} x {h} frame at "
                             f"{mpp} mm/px; use a coarser --mm-per-px, a larger --size or "
                             f"another --clamp-px")
    return layout


def _curves(sol: CantileverSolution, l_eg_mm: float, layout: ClampLayout, imaging: Imaging,
            t_px: float, sigma: float):
    """The strip (and the clamp block when the clamp is inside the frame), scene px."""
    mpp = imaging.mm_per_px
    n = max(600, int(np.ceil(2 * sol.L_over_l * l_eg_mm / mpp)))
    sh = sol.sample(n)
    xy = layout.to_px(sh["x"] * l_eg_mm, sh["y"] * l_eg_mm, mpp)
    a = sol.clamp_angle
    back = np.array([-layout.sign * math.cos(a), math.sin(a)])     # into the clamp, scene px
    level = imaging.sheet_intensity
    h, w = imaging.size
    if layout.at_edge:
        # prolong the strip straight into the clamp, past the image's border, so no end shows
        tilt = math.radians(imaging.tilt_deg)
        back_img_x = math.cos(tilt) * back[0] - math.sin(tilt) * back[1]
        reach = (t_px + 8.0 * sigma + 4.0) / max(abs(back_img_x), 0.05)
        sheet = np.vstack([xy[:1] + reach * back, xy])
        return [Curve(sheet, thickness_px=t_px, intensity=level, cap="square")], xy, None
    block_t = max(6.0 * t_px, 24.0)
    to_border = layout.x_px if layout.sign > 0 else (w - 1 - layout.x_px)
    length = (max(to_border, 0.0) + block_t + 10.0) / max(abs(back[0]), 0.1)
    block = Curve(np.vstack([xy[:1] + length * back, xy[:1]]), thickness_px=block_t,
                  intensity=CLAMP_INTENSITY, cap="square")
    return [Curve(xy, thickness_px=t_px, intensity=level, cap="square")], xy, block


def render_cantilever_frame(sol: CantileverSolution, l_eg_mm: float, imaging: Imaging,
                            layout: ClampLayout, *, thickness_mm: float | None,
                            areal_weight_N_m2: float, rng=None, frame: int = 0):
    """Render one cantilever frame; return (image, truth row dict, centreline dict)."""
    rng = np.random.default_rng(rng)
    mpp = imaging.mm_per_px
    t_px = imaging.sheet_thickness_px(thickness_mm)
    opts = imaging.options(None)
    sheet_curves, xy, block = _curves(sol, l_eg_mm, layout, imaging, t_px,
                                      opts["camera"].psf_sigma_px)
    spec = opts["distractors"]
    fibres = []
    if imaging.fibres:
        # grown here from the strip alone (the renderer would grow them from the block too)
        fibres = make_fibres([(c.xy_px, c.thickness_px, c.intensity) for c in sheet_curves],
                             Distractors(fibres=imaging.fibres), opts["size"], rng)
        spec = replace(spec, fibres=0)
    opts["distractors"] = spec
    curves = sheet_curves + ([block] if block is not None else []) + fibres
    img = render_frame(curves, rng=rng, **opts)
    T = frame_truth([], size=opts["size"], camera=opts["camera"]).transform
    L_mm = sol.L_over_l * l_eg_mm
    tip_mm = np.array([sol.tip_x, -sol.tip_drop]) * l_eg_mm
    clamp_img, tip_img = T.apply(np.vstack([[layout.x_px, layout.y_px],
                                            layout.to_px(tip_mm[0], tip_mm[1], mpp)]))
    chord = sol.chord_angle
    W = areal_weight_N_m2
    peirce_ok = 0.0 < chord < math.pi / 2
    row = {
        "frame": frame, "overhang_mm": L_mm, "L_over_l": sol.L_over_l, "l_eg_mm": l_eg_mm,
        "clamp_angle_deg": math.degrees(sol.clamp_angle), "clamp_x_px": clamp_img[0],
        "clamp_y_px": clamp_img[1], "tip_x_mm": tip_mm[0], "tip_y_mm": tip_mm[1],
        "tip_x_px": tip_img[0], "tip_y_px": tip_img[1], "tip_drop_mm": sol.tip_drop * l_eg_mm,
        "chord_angle_deg": math.degrees(chord), "end_angle_deg": math.degrees(sol.end_angle),
        "areal_weight_N_m2": W,
        "peirce_bending_length_mm": peirce_bending_length(L_mm, chord) if peirce_ok else math.nan,
        "peirce_rigidity_N_m": peirce_rigidity(W, L_mm * 1e-3, chord) if peirce_ok else math.nan,
        "elastica_rigidity_N_m": W * (l_eg_mm * 1e-3) ** 3,
        "thickness_px": t_px, "fibres": len(fibres),
    }
    sh = sol.sample(max(400, int(np.ceil(L_mm / mpp)) + 1))
    x_mm, y_mm = sh["x"] * l_eg_mm, sh["y"] * l_eg_mm
    px = T.apply(layout.to_px(x_mm, y_mm, mpp))
    centreline = {"frame": np.full(x_mm.size, frame), "s_mm": sh["s"] * l_eg_mm, "x_mm": x_mm,
                  "y_mm": y_mm, "x_px": px[:, 0], "y_px": px[:, 1], "theta": sh["theta"],
                  "kappa_per_mm": sh["kappa"] / l_eg_mm}
    return img, row, centreline


def cantilever_scene(out, *, overhangs_mm, l_eg_mm: float | None = None,
                     material: Material | None = None, thickness_mm: float | None = None,
                     areal_weight_N_m2: float | None = None, width_m: float = 0.06,
                     clamp_angle_deg: float = 0.0, clamp_px=None, side: str = "left",
                     imaging: Imaging = Imaging(), seed: int = 0,
                     command: str | None = None) -> Path:
    """Write a cantilever scene: one frame per overhang, one clamp and camera for all.

    Give the sheet as a ``material`` (l_eg, thickness and, unless given, the areal weight
    rho g h follow) or as ``l_eg_mm`` with ``areal_weight_N_m2`` (and ``thickness_mm`` unless
    ``Imaging.thickness_px`` fixes the drawn thickness).
    """
    ovh = np.atleast_1d(np.asarray(overhangs_mm, dtype=object))
    if ovh.size == 0:
        raise ValueError("overhangs_mm (--overhang-mm) needs at least one overhang")
    ovh = [_number("overhangs_mm", "--overhang-mm", v, positive=True) for v in ovh]
    angle = _number("clamp_angle_deg", "--clamp-angle-deg", clamp_angle_deg, lo=-90.0, hi=90.0)
    width = _number("width_m", "--width-m", width_m, positive=True)
    if material is not None:
        l_eg, t_mm = material.l_eg_mm, material.thickness_m * 1e3
        if areal_weight_N_m2 is None:
            areal_weight_N_m2 = material.density_kg_m3 * G * material.thickness_m
    elif l_eg_mm is None:
        raise ValueError("l_eg_mm (--l-eg-mm): give the sheet's l_eg or its material (--E, --h-um)")
    else:
        l_eg = _number("l_eg_mm", "--l-eg-mm", l_eg_mm, positive=True)
        t_mm = thickness_mm
    if areal_weight_N_m2 is None:
        raise ValueError("areal_weight_N_m2 (--areal-weight): a cantilever scene needs the "
                         "sheet's weight per area, N/m^2 (or its material)")
    W = _number("areal_weight_N_m2", "--areal-weight", areal_weight_N_m2, positive=True)
    sols = [solve_overhang(L, l_eg, angle) for L in ovh]
    layout = cantilever_layout(sols, l_eg, imaging, clamp_px=clamp_px, side=side)
    clamp = {"side": side, "angle_deg": angle}
    opts = imaging.options(None)
    T = frame_truth([], size=opts["size"], camera=opts["camera"]).transform
    if not layout.at_edge:
        cx, cy = T.apply([[layout.x_px, layout.y_px]])[0]
        clamp.update(x_px=float(cx), y_px=float(cy))
    extra = {}
    if material is not None:
        extra = {f"material_{k}": v for k, v in material.sheet_table().items()}
    doc = {"kind": "cantilever", "frames": "*.png", "camera": {"mm_per_px": imaging.mm_per_px},
           "sheet": {"areal_weight_N_m2": W, "width_m": width}, "clamp": clamp,
           "meta": _meta(command, seed, imaging, l_eg_mm=l_eg, overhangs_mm=ovh,
                         elastica_rigidity_N_m=W * (l_eg * 1e-3) ** 3,
                         clamp_at_edge=layout.at_edge, **extra)}
    wr = SceneWriter(out, doc, comment="synthetic cantilever (Peirce test) made by foldvision "
                     "synth; truth in truth.csv", expected_frames=len(sols))
    rng = np.random.default_rng(seed)
    try:
        for i, sol in enumerate(sols):
            img, row, cl = render_cantilever_frame(sol, l_eg, imaging, layout, thickness_mm=t_mm,
                                                   areal_weight_N_m2=W, rng=rng, frame=i)
            wr.add_frame(img, row, cl)
    except BaseException:
        wr.abort()
        raise
    return wr.commit()
