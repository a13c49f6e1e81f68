"""Vectorised geometric predicates: segment crossings, point location, quad validity."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely

from agents.geometry.loops import roll

__all__ = [
    "orient2d",
    "segments_intersect",
    "self_intersections",
    "region_polygon",
    "points_in_region",
    "quad_is_convex",
    "quad_is_valid",
]


def orient2d(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Twice the signed area of triangles (a, b, c), broadcast over leading axes."""
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
        c[..., 0] - a[..., 0]
    )


def segments_intersect(
    p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray, *, proper: bool = False
) -> np.ndarray:
    """Whether segments p0-p1 and q0-q1 meet, broadcast over leading axes.

    Args:
        p0, p1, q0, q1: ``(..., 2)`` end points.
        proper: when True only interior crossings count (touching at an end point or collinear
            overlap does not); when False any common point counts.

    Returns:
        bool array of the broadcast leading shape.
    """
    d1 = orient2d(q0, q1, p0)
    d2 = orient2d(q0, q1, p1)
    d3 = orient2d(p0, p1, q0)
    d4 = orient2d(p0, p1, q1)
    cross = ((d1 > 0) & (d2 < 0) | (d1 < 0) & (d2 > 0)) & (
        (d3 > 0) & (d4 < 0) | (d3 < 0) & (d4 > 0)
    )
    if proper:
        return cross

    def on_seg(a, b, c, d):  # c collinear with a-b (d == 0) and within its box
        return (
            (d == 0)
            & (np.minimum(a[..., 0], b[..., 0]) <= c[..., 0])
            & (c[..., 0] <= np.maximum(a[..., 0], b[..., 0]))
            & (np.minimum(a[..., 1], b[..., 1]) <= c[..., 1])
            & (c[..., 1] <= np.maximum(a[..., 1], b[..., 1]))
        )

    return (
        cross
        | on_seg(q0, q1, p0, d1)
        | on_seg(q0, q1, p1, d2)
        | on_seg(p0, p1, q0, d3)
        | on_seg(p0, p1, q1, d4)
    )


def self_intersections(loop: np.ndarray) -> np.ndarray:
    """``(k, 2)`` index pairs (i < j) of edges of a closed loop that meet without being adjacent.

    Edge i joins point i to point i+1. Adjacent edges may share their common end point only; a
    fold-back (adjacent edges overlapping) is reported too. Uses an STR-tree, so it scales to
    loops of many thousand points.
    """
    n = len(loop)
    a, b = loop, roll(loop, -1, axis=0)
    segs = shapely.linestrings(np.stack([a, b], axis=1))
    tree = shapely.STRtree(segs)
    i, j = tree.query(segs, predicate="intersects")
    keep = i < j
    i, j = i[keep], j[keep]
    adjacent = (j == i + 1) | ((i == 0) & (j == n - 1))
    hit = ~adjacent
    if np.any(adjacent):
        ia, ja = i[adjacent], j[adjacent]
        wrap = (ia == 0) & (ja == n - 1)
        first = np.where(wrap, ja, ia)  # the edge whose end is the shared point
        second = np.where(wrap, ia, ja)
        u = b[first] - a[first]
        v = b[second] - a[second]
        crs = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
        dot = (u * v).sum(axis=1)
        scale = np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1)
        hit[adjacent] = (np.abs(crs) <= 1e-14 * scale) & (dot < 0)
    out = np.column_stack([i[hit], j[hit]])
    return out[np.lexsort((out[:, 1], out[:, 0]))] if len(out) else out


def region_polygon(outer: np.ndarray, holes: Sequence[np.ndarray] = ()) -> shapely.Polygon:
    """A shapely polygon of the region (orientation of the inputs does not matter)."""
    return shapely.Polygon(outer, [h for h in holes])


def points_in_region(
    points: np.ndarray, region: shapely.Polygon, *, boundary: bool = False
) -> np.ndarray:
    """``(n,)`` bool: which points lie in the region (on its boundary counts if ``boundary``)."""
    shapely.prepare(region)
    if boundary:
        return shapely.intersects_xy(region, points[:, 0], points[:, 1])
    return shapely.contains_xy(region, points[:, 0], points[:, 1])


def quad_is_convex(quad: np.ndarray, tol: float = 0.0) -> bool | np.ndarray:
    """Strict convexity of counter-clockwise quads ``(..., 4, 2)``: every corner turns left."""
    a = quad
    b = roll(quad, -1, axis=-2)
    c = roll(quad, -2, axis=-2)
    turn = orient2d(a, b, c)
    out = np.all(turn > tol, axis=-1)
    return bool(out) if out.ndim == 0 else out


def quad_is_valid(
    quad: np.ndarray, region: shapely.Polygon, edges: tuple[np.ndarray, np.ndarray] | None = None
) -> bool:
    """The meshing environment's strict test for a candidate quad.

    A quad is valid when it is strictly convex (counter-clockwise), lies inside the current
    region (its boundary may touch the region's boundary) and none of its four sides properly
    crosses an edge of the current front.

    Args:
        quad: ``(4, 2)`` counter-clockwise corners.
        region: the current (prepared or not) region still to be meshed.
        edges: optional ``(p0, p1)`` arrays ``(m, 2)`` of front edges to test for crossings.
    """
    if not quad_is_convex(quad):
        return False
    poly = shapely.Polygon(quad)
    shapely.prepare(region)
    if not region.covers(poly):
        return False
    if edges is not None and len(edges[0]):
        a = quad[:, None, :]
        b = roll(quad, -1, axis=0)[:, None, :]
        if np.any(segments_intersect(a, b, edges[0][None], edges[1][None], proper=True)):
            return False
    return True
