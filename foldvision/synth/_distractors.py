"""Random distractors: loose fibres on the sheet, dust specks, a soft shadow.

All randomness comes from the caller's Generator, drawn in a fixed order, so a seed fixes
the frame. Fibres are returned as ordinary curves (in image coordinates) and rendered by the
same exact machinery as the sheet; dust and shadow are multiplicative fields.
"""
from __future__ import annotations

import cv2
import numpy as np
from scipy.special import ndtr

from ._distance import densify
from .options import Curve, Distractors

_FIBRE_STEP_PX = 0.5
_MAX_FIBRE_ANGLE = np.radians(60.0)   # fibres leave within +-60 degrees of the normal


def make_fibres(sheets: list[tuple[np.ndarray, float, float]], spec: Distractors,
                size: tuple[int, int], rng: np.random.Generator) -> list[Curve]:
    """Short curved strands starting at a sheet's edge, pointing away from it.

    ``sheets`` holds (xy in image px, thickness, intensity). Attachment points are uniform
    in arc length over the parts of the sheets inside the image.
    """
    if spec.fibres == 0 or not sheets:
        return []
    height, width = size
    pts, tans, which = [], [], []
    for i, (xy, _, _) in enumerate(sheets):
        d = densify(xy, 1.0)
        t = np.gradient(d, axis=0)
        inside = (d[:, 0] >= 0) & (d[:, 0] <= width - 1) & (d[:, 1] >= 0) & (d[:, 1] <= height - 1)
        pts.append(d[inside])
        tans.append(t[inside])
        which.append(np.full(int(inside.sum()), i))
    pts, tans, which = np.concatenate(pts), np.concatenate(tans), np.concatenate(which)
    if len(pts) == 0:
        return []
    w = np.hypot(tans[:, 0], tans[:, 1])
    pick = rng.choice(len(pts), size=spec.fibres, p=w / w.sum())
    side = rng.choice([-1.0, 1.0], size=spec.fibres)
    turn = rng.uniform(-_MAX_FIBRE_ANGLE, _MAX_FIBRE_ANGLE, spec.fibres)
    length = rng.uniform(*spec.fibre_length_px, spec.fibres)
    thick = rng.uniform(*spec.fibre_thickness_px, spec.fibres)
    bend = rng.uniform(-1.5, 1.5, spec.fibres)   # total turning along the fibre, rad
    fibres = []
    for k, j in enumerate(pick):
        _, t_sheet, level = sheets[which[j]]
        tx, ty = tans[j] / w[j]
        nx, ny = side[k] * -ty, side[k] * tx
        # start just inside the sheet's edge so the strand visibly grows out of it
        start = pts[j] + max(0.5 * t_sheet - 0.5 * thick[k], 0.0) * np.array([nx, ny])
        n = max(int(np.ceil(length[k] / _FIBRE_STEP_PX)), 2)
        s = np.linspace(0.0, length[k], n + 1)
        phi = np.arctan2(ny, nx) + turn[k] + bend[k] * s / length[k]
        mid = 0.5 * (phi[1:] + phi[:-1])
        ds = np.diff(s)
        xy = start + np.vstack([[0.0, 0.0], np.cumsum(np.c_[np.cos(mid) * ds,
                                                             np.sin(mid) * ds], axis=0)])
        fibres.append(Curve(xy, thickness_px=float(thick[k]), intensity=level, cap="square"))
    return fibres


def apply_dust(img: np.ndarray, spec: Distractors, sigma: float,
               rng: np.random.Generator) -> np.ndarray:
    """Darken ``img`` (2-D float, in place) by dust specks; return (n, 4) x, y, radius, depth."""
    height, width = img.shape
    n = spec.dust
    specks = np.c_[rng.uniform(0, width - 1, n), rng.uniform(0, height - 1, n),
                   rng.uniform(*spec.dust_radius_px, n), rng.uniform(*spec.dust_depth, n)]
    s = np.hypot(sigma, np.sqrt(1.0 / 12.0))   # disc edge: blur plus the pixel, as a Gaussian
    for x, y, r, depth in specks:
        reach = r + 5.0 * s + 1.0
        c0, c1 = max(int(x - reach), 0), min(int(x + reach) + 1, width)
        r0, r1 = max(int(y - reach), 0), min(int(y + reach) + 1, height)
        cc, rr = np.meshgrid(np.arange(c0, c1), np.arange(r0, r1))
        cover = ndtr((r - np.hypot(cc - x, rr - y)) / s)
        img[r0:r1, c0:c1] *= (1.0 - depth * cover).astype(img.dtype)
    return specks


def shadow_field(size: tuple[int, int], spec: Distractors, rng: np.random.Generator):
    """A soft elliptical shadow as a multiplicative field, and its parameters.

    Evaluated on a grid ``softness / 4`` apart and resized bilinearly: the field is smooth
    on that scale, and this keeps it a few ms at any image size.
    """
    height, width = size
    cx, cy = rng.uniform(0, width - 1), rng.uniform(0, height - 1)
    ax, ay = rng.uniform(0.15, 0.45) * width, rng.uniform(0.15, 0.45) * height
    angle = rng.uniform(0.0, np.pi)
    params = {"centre_px": (cx, cy), "semi_axes_px": (ax, ay), "angle_rad": angle,
              "depth": spec.shadow_depth, "softness_px": spec.shadow_softness_px}
    step = max(1, int(spec.shadow_softness_px // 4))
    gx = np.arange(0, width + step, step, dtype=float)
    gy = np.arange(0, height + step, step, dtype=float)
    X, Y = np.meshgrid(gx - cx, gy - cy)
    u = (np.cos(angle) * X + np.sin(angle) * Y) / ax
    v = (-np.sin(angle) * X + np.cos(angle) * Y) / ay
    inside = (1.0 - np.hypot(u, v)) * np.sqrt(ax * ay) / spec.shadow_softness_px
    coarse = (1.0 - spec.shadow_depth * ndtr(inside)).astype(np.float32)
    # cv2.resize puts node k at pixel k * step + (step - 1) / 2: crop so it lands on
    # k * step (to half a pixel, nothing next to a shadow edge tens of pixels wide)
    full = cv2.resize(coarse, (len(gx) * step, len(gy) * step), interpolation=cv2.INTER_LINEAR)
    off = (step - 1) // 2
    return full[off:off + height, off:off + width], params
