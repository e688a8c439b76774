"""Exact pixel coverage of a circular sector (a folded disc seen from above).

A pixel's value is the area of its unit square inside the sector. Squares wholly inside or
outside are 1 or 0 (decided from the centre's distances to the arc and the two edges); the
others, a band about two pixels wide along the boundary, are clipped to the wedge's two
half-planes and the clipped polygon is integrated against the disc in closed form (each edge
contributes the part of the triangle (apex, a, b) inside the disc: a triangle where the edge
is inside, a circular sector R^2 angle / 2 where it is outside). Exact to round-off, for any
radius, angle, rotation and sub-pixel apex.
"""
from __future__ import annotations

import math

import numpy as np


def _clip(P: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Clip closed polygons ``P`` (N, k, 2) to the half-plane ``normal . p >= 0``; (N, 2k, 2).

    Each edge emits (its start, or the start's projection on the line if outside) and (the
    crossing, or that first point again). The outside runs become back-and-forth paths along
    the line, which enclose nothing, so every winding-number integral (areas, areas inside a
    disc) equals the clipped polygon's, with no variable-length bookkeeping.
    """
    Q = np.roll(P, -1, axis=1)
    dp, dq = P @ normal, Q @ normal
    first = np.where((dp >= 0)[..., None], P, P - dp[..., None] * normal)
    cross = (dp * dq) < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(cross, dp / (dp - dq), 0.0)
    second = np.where(cross[..., None], P + t[..., None] * (Q - P), first)
    return np.stack([first, second], axis=2).reshape(P.shape[0], -1, 2)


def _disc_polygon_area(P: np.ndarray, R: float) -> np.ndarray:
    """Signed area of closed polygons ``P`` (N, k, 2) inside the disc |p| <= R: the sum over
    edges of the triangle (0, a, b) inside the disc (segments inside add a triangle, those
    outside a circular sector R^2 angle / 2)."""
    a = P
    b = np.roll(P, -1, axis=1)
    d = b - a
    A = np.einsum("...i,...i", d, d)
    B = 2.0 * np.einsum("...i,...i", a, d)
    C = np.einsum("...i,...i", a, a) - R * R
    disc = B * B - 4.0 * A * C
    ok = (disc > 0) & (A > 0)
    root = np.sqrt(np.where(ok, disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = np.where(ok, np.clip((-B - root) / (2 * A), 0.0, 1.0), 0.0)
        t2 = np.where(ok, np.clip((-B + root) / (2 * A), 0.0, 1.0), 0.0)
    # the end points exactly when a root is clipped (a + 1 * (b - a) is not b in floating
    # point, and a vertex on the apex must stay on it)
    p1 = np.where((t1 == 0)[..., None], a, a + t1[..., None] * d)
    p2 = np.where((t2 == 1)[..., None], b, a + t2[..., None] * d)

    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    def angle(u, v):
        # an outside run never straddles the apex (it lies inside the disc), so a zero cross
        # product means a zero angle; atan2 would give pi for (+0, -0) at a vertex on the apex
        c = cross(u, v)
        return np.where(c == 0, 0.0, np.arctan2(c, np.einsum("...i,...i", u, v)))

    area = 0.5 * R * R * (angle(a, p1) + angle(p2, b)) + 0.5 * cross(p1, p2)
    return area.sum(axis=1)


def sector_coverage(size, apex, radius: float, start_angle: float, alpha: float) -> np.ndarray:
    """Exact area of each pixel's square inside a circular sector, (height, width) float64.

    The sector has its apex at ``apex`` (x, y) px, radius ``radius`` px and spans directions
    ``start_angle .. start_angle + alpha`` (radians, measured as ``atan2(dy, dx)`` in image
    coordinates, so increasing clockwise on screen); ``alpha`` in (0, pi] or 2 pi (a disc).

    Pixels whose square lies wholly inside or outside are 1 or 0; the rest are clipped to the
    wedge's two half-planes (:func:`_clip`) and integrated against the disc in closed form.

    Examples
    --------
    >>> cov = sector_coverage((60, 80), (40.3, 30.1), 20.0, 0.3, np.pi / 2)
    >>> round(float(cov.sum()) / (np.pi / 4 * 20.0**2), 12)
    1.0
    """
    height, width = size
    full = alpha >= 2 * np.pi - 1e-12
    if not (0 < alpha <= np.pi + 1e-12 or full):
        raise ValueError(f"alpha must lie in (0, pi] or be 2 pi, got {alpha!r}")
    ax, ay = float(apex[0]), float(apex[1])
    cov = np.zeros((height, width))
    c0, c1 = max(int(np.floor(ax - radius)) - 1, 0), min(int(np.ceil(ax + radius)) + 2, width)
    r0, r1 = max(int(np.floor(ay - radius)) - 1, 0), min(int(np.ceil(ay + radius)) + 2, height)
    if c0 >= c1 or r0 >= r1:
        return cov
    px = np.arange(c0, c1) - ax
    py = np.arange(r0, r1) - ay
    X, Y = np.meshgrid(px, py)
    half = math.sqrt(0.5) * (1 + 1e-9)     # the square lies within this of its centre
    r = np.hypot(X, Y)
    inside = r + half <= radius
    outside = r - half >= radius
    normals = []
    if not full:
        u0 = np.array([math.cos(start_angle), math.sin(start_angle)])
        u1 = np.array([math.cos(start_angle + alpha), math.sin(start_angle + alpha)])
        normals = [np.array([-u0[1], u0[0]]), np.array([u1[1], -u1[0]])]
        for nrm in normals:
            d = X * nrm[0] + Y * nrm[1]
            inside &= d >= half
            outside |= d <= -half
    block = np.where(inside, 1.0, 0.0)
    edge = ~(inside | outside)
    if edge.any():
        corners = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
        P = np.stack([X[edge], Y[edge]], -1)[:, None, :] + corners[None]
        for nrm in normals:
            P = _clip(P, nrm)
        block[edge] = np.clip(_disc_polygon_area(P, radius), 0.0, 1.0)
    cov[r0:r1, c0:c1] = block
    return cov


__all__ = ["sector_coverage"]
