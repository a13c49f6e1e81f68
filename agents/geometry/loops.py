"""Boundary loops of planar regions.

A region is an outer loop (counter-clockwise) and zero or more hole loops (clockwise). Loops are
``(n, 2) float64`` arrays of distinct points, not closed (the first point is not repeated).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "roll",
    "signed_area",
    "oriented",
    "interior_angles",
    "edge_lengths",
    "loop_defects",
    "resample_loop",
]


def roll(a: np.ndarray, shift: int, axis: int = 0) -> np.ndarray:
    """``np.roll(a, shift, axis)`` by two slices and a concatenation: the same array, several
    times cheaper on the small arrays of the meshing loop (np.roll is its most called function)."""
    n = a.shape[axis]
    s = shift % n if n else 0
    if s == 0:
        return a.copy()
    head = [slice(None)] * a.ndim
    tail = [slice(None)] * a.ndim
    head[axis] = slice(n - s, None)
    tail[axis] = slice(0, n - s)
    return np.concatenate((a[tuple(head)], a[tuple(tail)]), axis=axis)


def signed_area(loop: np.ndarray) -> float:
    """Shoelace area of a closed polygon: positive when counter-clockwise.

    Args:
        loop: ``(n, 2)`` float points, not closed.
    """
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.dot(x, roll(y, -1)) - np.dot(roll(x, -1), y))


def oriented(loop: np.ndarray, ccw: bool) -> tuple[np.ndarray, np.ndarray]:
    """Return the loop wound as asked and the permutation used (new[i] = loop[perm[i]])."""
    perm = np.arange(len(loop))
    if (signed_area(loop) > 0) != ccw:
        perm = perm[::-1].copy()
    return loop[perm], perm


def edge_lengths(loop: np.ndarray) -> np.ndarray:
    """``(n,)`` length of edge i -> i+1 (cyclic)."""
    return np.linalg.norm(roll(loop, -1, axis=0) - loop, axis=1)


def interior_angles(loop: np.ndarray, ccw: bool = True) -> np.ndarray:
    """``(n,)`` interior angle at each vertex, in radians in ``(0, 2*pi)``.

    The region lies to the left of a counter-clockwise loop (``ccw=True``) and to the right of a
    clockwise hole loop (``ccw=False``): the angle is measured on the region's side.
    """
    prev = roll(loop, 1, axis=0) - loop
    nxt = roll(loop, -1, axis=0) - loop
    # angle swept from the next edge to the previous edge, counter-clockwise
    ang = np.arctan2(
        nxt[:, 0] * prev[:, 1] - nxt[:, 1] * prev[:, 0], (nxt * prev).sum(axis=1)
    )
    ang = np.where(ang <= 0, ang + 2 * np.pi, ang)
    return ang if ccw else 2 * np.pi - ang


def loop_defects(loop: np.ndarray, rel_tol: float = 1e-9) -> list[str]:
    """Describe what makes a loop unusable as a region boundary (empty list: it is fine).

    Checks: at least 3 points, finite coordinates, no zero-length edge, non-zero area, no two
    non-adjacent edges touching or crossing.
    """
    out: list[str] = []
    if loop.ndim != 2 or loop.shape[1] != 2:
        return [f"expected an (n, 2) array of points, got shape {loop.shape}"]
    if len(loop) < 3:
        return [f"a loop needs at least 3 points, got {len(loop)}"]
    if not np.all(np.isfinite(loop)):
        return ["coordinates must be finite"]
    scale = float(np.ptp(loop, axis=0).max())
    lengths = edge_lengths(loop)
    short = np.flatnonzero(lengths <= rel_tol * max(scale, 1e-300))
    if len(short):
        out.append(f"zero-length edge after point {int(short[0])} (repeated point)")
        return out
    from .predicates import self_intersections

    pairs = self_intersections(loop)
    if len(pairs):
        i, j = pairs[0]
        out.append(f"loop self-intersects: edge {int(i)} meets edge {int(j)}")
    elif abs(signed_area(loop)) <= rel_tol * scale * scale:
        out.append("loop has zero area")
    return out


def resample_loop(
    loop: np.ndarray, size: float, corner_angle: float = np.deg2rad(160.0)
) -> np.ndarray:
    """Resample a closed polyline to edges of about ``size``, keeping its corners.

    A vertex is a corner when its turning leaves the interior angle further than
    ``pi - corner_angle`` from straight. Each stretch between corners is split evenly by
    arc length into ``max(1, round(len / size))`` segments. The result has no closing repeat; the
    caller fixes parity.

    Args:
        loop: ``(n, 2)`` points.
        size: target edge length, > 0.
        corner_angle: vertices whose interior angle is outside
            ``[corner_angle, 2*pi - corner_angle]`` are kept.
    """
    ang = interior_angles(loop, ccw=signed_area(loop) > 0)
    corners = np.flatnonzero((ang < corner_angle) | (ang > 2 * np.pi - corner_angle))
    if len(corners) == 0:
        corners = np.array([0])
    n = len(loop)
    out = []
    for k, c0 in enumerate(corners):
        c1 = corners[(k + 1) % len(corners)]
        idx = [(c0 + j) % n for j in range(((c1 - c0) % n or n) + 1)]
        pts = loop[idx]
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        m = max(1, int(round(s[-1] / size)))
        t = np.linspace(0.0, s[-1], m + 1)[:-1]
        out.append(np.column_stack([np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])]))
    return np.concatenate(out, axis=0)
