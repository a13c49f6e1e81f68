"""Constrained Delaunay triangulation of a polygonal region, refined to a size field.

The triangulation starts from GEOS's constrained Delaunay triangulation of the region (through
shapely), which uses only the boundary vertices and keeps every boundary edge. Interior
(Steiner) points are then inserted by Bowyer-Watson cavities that never cross a boundary edge,
so boundary edges are never split: the caller's boundary nodes are exactly the boundary of the
result.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import shapely

__all__ = ["Triangulation", "triangulate_region"]


def _orient(a, b, c) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _incircle(a, b, c, d) -> float:
    """> 0 when d lies inside the circumcircle of the counter-clockwise triangle a, b, c."""
    adx, ady = a[0] - d[0], a[1] - d[1]
    bdx, bdy = b[0] - d[0], b[1] - d[1]
    cdx, cdy = c[0] - d[0], c[1] - d[1]
    return (
        (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy)
        - (bdx * bdx + bdy * bdy) * (adx * cdy - cdx * ady)
        + (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady)
    )


def circumcircle(a, b, c) -> tuple[np.ndarray, float]:
    """Centre and radius of the circle through three points."""
    ax, ay = a
    bx, by = b
    cx, cy = c
    d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    if d == 0:
        return np.array([np.inf, np.inf]), np.inf
    ux = ((ax * ax + ay * ay) * (by - cy) + (bx * bx + by * by) * (cy - ay) + (cx * cx + cy * cy) * (ay - by)) / d
    uy = ((ax * ax + ay * ay) * (cx - bx) + (bx * bx + by * by) * (ax - cx) + (cx * cx + cy * cy) * (bx - ax)) / d
    u = np.array([ux, uy])
    return u, float(np.hypot(ux - ax, uy - ay))


class Triangulation:
    """A mutable constrained triangulation (counter-clockwise triangles, directed-edge map).

    Attributes:
        points: list of ``(2,)`` float arrays; index = node id.
        tris: list of ``[a, b, c]`` node ids, counter-clockwise; ``None`` for deleted ones.
        constrained: set of undirected boundary edges ``(min, max)`` never crossed nor flipped.
    """

    def __init__(self, points: np.ndarray, tris: np.ndarray, constrained: set[tuple[int, int]]):
        self.points = [np.asarray(p, dtype=float) for p in points]
        self.tris: list[list[int] | None] = []
        self.edge: dict[tuple[int, int], int] = {}
        self.constrained = set(constrained)
        for t in tris:
            self._add(list(t))

    # -- bookkeeping ------------------------------------------------------------------------
    def _add(self, t: list[int]) -> int:
        a, b, c = t
        if _orient(self.points[a], self.points[b], self.points[c]) < 0:
            t = [a, c, b]
        k = len(self.tris)
        self.tris.append(t)
        for i in range(3):
            self.edge[(t[i], t[(i + 1) % 3])] = k
        return k

    def _remove(self, k: int) -> None:
        t = self.tris[k]
        for i in range(3):
            e = (t[i], t[(i + 1) % 3])
            if self.edge.get(e) == k:
                del self.edge[e]
        self.tris[k] = None

    def neighbour(self, k: int, i: int) -> int | None:
        """Triangle across edge i (from corner i to corner i+1) of triangle k."""
        t = self.tris[k]
        return self.edge.get((t[(i + 1) % 3], t[i]))

    def is_constrained(self, a: int, b: int) -> bool:
        return (min(a, b), max(a, b)) in self.constrained

    def triangles(self) -> np.ndarray:
        """``(t, 3)`` int64 array of the live triangles."""
        return np.array([t for t in self.tris if t is not None], dtype=np.int64).reshape(-1, 3)

    def coords(self) -> np.ndarray:
        return np.array(self.points, dtype=float).reshape(-1, 2)

    # -- insertion --------------------------------------------------------------------------
    def locate(self, p: np.ndarray, start: int) -> int | None:
        """Walk from triangle ``start`` to the one containing p; None if a boundary is in the way."""
        k = start
        for _ in range(4 * len(self.tris) + 10):
            t = self.tris[k]
            for i in range(3):
                a, b = self.points[t[i]], self.points[t[(i + 1) % 3]]
                if _orient(a, b, p) < 0:
                    if self.is_constrained(t[i], t[(i + 1) % 3]):
                        return None
                    nk = self.neighbour(k, i)
                    if nk is None:
                        return None
                    k = nk
                    break
            else:
                return k
        return None

    def insert(self, p: np.ndarray, start: int, min_dist: float = 0.0) -> int | None:
        """Insert point p by a constrained Bowyer-Watson cavity; return its id or None.

        The insertion is refused (nothing changes) when p is outside the region, closer than
        ``min_dist`` to a cavity vertex, or the new fan would not be strictly valid.
        """
        k0 = self.locate(p, start)
        if k0 is None:
            return None
        cavity = {k0}
        stack = [k0]
        while stack:
            k = stack.pop()
            t = self.tris[k]
            for i in range(3):
                if self.is_constrained(t[i], t[(i + 1) % 3]):
                    continue
                nk = self.neighbour(k, i)
                if nk is None or nk in cavity:
                    continue
                a, b, c = (self.points[j] for j in self.tris[nk])
                if _incircle(a, b, c, p) > 0:
                    cavity.add(nk)
                    stack.append(nk)
        rim = []
        for k in cavity:
            t = self.tris[k]
            for i in range(3):
                nk = self.neighbour(k, i)
                if nk is None or nk not in cavity:
                    rim.append((t[i], t[(i + 1) % 3]))
        for u, v in rim:
            pu, pv = self.points[u], self.points[v]
            scale = (pu - p) @ (pu - p) + (pv - p) @ (pv - p)
            if _orient(pu, pv, p) <= 1e-10 * scale:
                return None
            if min_dist > 0 and (np.hypot(*(pu - p)) < min_dist or np.hypot(*(pv - p)) < min_dist):
                return None
        new = len(self.points)
        self.points.append(np.asarray(p, dtype=float))
        for k in cavity:
            self._remove(k)
        for u, v in rim:
            self._add([u, v, new])
        return new


def triangulate_region(
    points: np.ndarray,
    loops: Sequence[np.ndarray],
    size: Callable[[np.ndarray], np.ndarray] | None = None,
    max_points: int = 200_000,
    accept: Callable[[np.ndarray], bool] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate a region given by node loops, optionally refined to a size field.

    Args:
        points: ``(n, 2)`` coordinates of the boundary nodes.
        loops: index arrays; the first is the outer loop, the rest holes (any orientation).
        size: maps ``(k, 2)`` points to ``(k,)`` target edge lengths; None keeps only the
            boundary nodes.
        max_points: cap on inserted interior points.
        accept: optional test a candidate interior point must pass (e.g. clearance from a
            boundary that the node loops only approximate).

    Returns:
        ``(points, tris)``: ``(n + s, 2)`` coordinates (boundary nodes first, unchanged) and
        ``(t, 3)`` counter-clockwise triangles.
    """
    points = np.asarray(points, dtype=float)
    poly = shapely.Polygon(points[loops[0]], [points[h] for h in loops[1:]])
    tri_geoms = shapely.get_parts(shapely.constrained_delaunay_triangles(poly))
    lookup = {(float(x), float(y)): i for i, (x, y) in enumerate(points)}
    tris = []
    for g in tri_geoms:
        xy = shapely.get_coordinates(g)[:3]
        try:
            tris.append([lookup[(float(x), float(y))] for x, y in xy])
        except KeyError:  # GEOS moved a vertex: fall back to the nearest node
            d = ((xy[:, None, :] - points[None]) ** 2).sum(-1)
            tris.append(list(np.argmin(d, axis=1)))
    constrained = set()
    for lp in loops:
        lp = np.asarray(lp)
        for a, b in zip(lp, np.roll(lp, -1)):
            constrained.add((int(min(a, b)), int(max(a, b))))
    tri = Triangulation(points, np.array(tris), constrained)
    if size is not None:
        _refine(tri, size, max_points, accept)
    return tri.coords(), tri.triangles()


def _refine(
    tri: Triangulation,
    size: Callable[[np.ndarray], np.ndarray],
    max_points: int,
    accept: Callable[[np.ndarray], bool] | None,
) -> None:
    """Insert circumcentres (or safer points toward the centroid) of triangles that are too big."""
    tried: set[tuple[int, int, int]] = set()
    inserted = 0
    for _round in range(200):
        live = [(k, t) for k, t in enumerate(tri.tris) if t is not None and tuple(t) not in tried]
        if not live:
            return
        cand = []
        for k, t in live:
            a, b, c = (tri.points[j] for j in t)
            cc, r = circumcircle(a, b, c)
            cand.append((k, t, cc, r, (a + b + c) / 3.0))
        cents = np.array([c[4] for c in cand])
        h = size(cents)
        # an equilateral triangle of edge h has circumradius h / sqrt(3)
        ratio = np.array([c[3] for c in cand]) / (h / np.sqrt(3.0))
        order = np.argsort(-ratio)
        n_before = inserted
        for o in order:
            if ratio[o] <= 1.35:
                break
            k, t, cc, r, g = cand[o]
            if tri.tris[k] != t:
                continue
            ok = None
            for w in (1.0, 0.6, 0.25, 0.0):
                p = w * cc + (1.0 - w) * g
                if not np.all(np.isfinite(p)) or (accept is not None and not accept(p)):
                    continue
                ok = tri.insert(p, k, min_dist=0.45 * float(h[o]))
                if ok is not None:
                    break
            if ok is None:
                tried.add(tuple(t))
            else:
                inserted += 1
                if inserted >= max_points:
                    return
        if inserted == n_before:
            return
