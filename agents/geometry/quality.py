"""Element quality: the scaled Jacobian of quads, in 2D and along a surface normal in 3D.

At each corner of a quad, with ``e1`` the edge to the next corner and ``e2`` the edge to the
previous one (both leaving the corner, counter-clockwise order), the corner value is
``cross(e1, e2) / (|e1| |e2|)``; the quad's scaled Jacobian is the minimum over its corners.
1 is a square, <= 0 an inverted or degenerate quad. In 3D the cross product is projected on the
surface normal at the corner.
"""

from __future__ import annotations

import numpy as np

from agents.geometry.loops import roll

__all__ = ["corner_jacobians", "corner_scaled_jacobian", "sine_of", "scaled_jacobian", "scaled_jacobian_3d", "quality_summary"]


def _corner_vectors(points: np.ndarray, quads: np.ndarray):
    p = points[quads]  # (m, 4, d)
    e1 = roll(p, -1, axis=1) - p
    e2 = roll(p, 1, axis=1) - p
    return e1, e2


def corner_jacobians(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """``(m, 4)`` scaled Jacobian at each corner of 2D quads.

    Args:
        points: ``(n, 2)`` float coordinates.
        quads: ``(m, 4)`` int node ids, counter-clockwise.
    """
    e1, e2 = _corner_vectors(np.asarray(points, dtype=float)[:, :2], np.asarray(quads))
    return corner_scaled_jacobian(e1, e2)


def corner_scaled_jacobian(e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """Scaled Jacobian of 2D corners given their edge vectors ``(..., 2)``: e1 to the next node,
    e2 to the previous one; -1 where an edge has no length."""
    x1, y1, x2, y2 = e1[..., 0], e1[..., 1], e2[..., 0], e2[..., 1]
    return sine_of(x1 * y2 - y1 * x2, np.sqrt(x1 * x1 + y1 * y1), np.sqrt(x2 * x2 + y2 * y2))


def sine_of(cross: np.ndarray, len1: np.ndarray, len2: np.ndarray) -> np.ndarray:
    """``cross / (len1 * len2)``, -1 where a length is 0: a corner's scaled Jacobian from its
    cross product and its edges' lengths (which callers may share between corners; the lengths
    are ``sqrt(x * x + y * y)``, the same arithmetic as ``np.linalg.norm``)."""
    den = len1 * len2
    return np.divide(cross, den, out=np.full(np.broadcast(cross, den).shape, -1.0), where=den > 0)


def scaled_jacobian(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """``(m,)`` scaled Jacobian of 2D quads (minimum over the four corners)."""
    if len(quads) == 0:
        return np.zeros(0)
    return corner_jacobians(points, quads).min(axis=1)


def scaled_jacobian_3d(points: np.ndarray, quads: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(m,)`` scaled Jacobian of quads on a surface.

    Args:
        points: ``(n, 3)`` coordinates.
        quads: ``(m, 4)`` node ids, counter-clockwise seen from the normal's side.
        normals: ``(n, 3)`` unit surface normal at each node, or ``(m, 4, 3)`` per corner.
    """
    if len(quads) == 0:
        return np.zeros(0)
    points = np.asarray(points, dtype=float)
    e1, e2 = _corner_vectors(points, np.asarray(quads))
    nrm = np.asarray(normals, dtype=float)
    if nrm.ndim == 2:
        nrm = nrm[quads]
    # np.cross and np.linalg.norm by components: the same arithmetic (bit for bit, tested), a
    # third of the time on the small arrays of the 3D repair, which calls this most
    ax, ay, az = e1[..., 0], e1[..., 1], e1[..., 2]
    bx, by, bz = e2[..., 0], e2[..., 1], e2[..., 2]
    c = np.empty_like(e1)
    np.subtract(ay * bz, az * by, out=c[..., 0])
    np.subtract(az * bx, ax * bz, out=c[..., 1])
    np.subtract(ax * by, ay * bx, out=c[..., 2])
    crs = np.einsum("mkd,mkd->mk", c, nrm)
    den = np.sqrt(ax * ax + ay * ay + az * az) * np.sqrt(bx * bx + by * by + bz * bz)
    with np.errstate(invalid="ignore", divide="ignore"):
        sj = np.where(den > 0, crs / np.where(den > 0, den, 1.0), -1.0)
    return sj.min(axis=1)


def quality_summary(sj: np.ndarray) -> dict[str, float]:
    """Min, mean, variance and the share below 0.3 of scaled-Jacobian values."""
    sj = np.asarray(sj, dtype=float)
    if len(sj) == 0:
        return {"min": float("nan"), "mean": float("nan"), "var": float("nan"), "below_0.3": 0.0}
    return {
        "min": float(sj.min()),
        "mean": float(sj.mean()),
        "var": float(sj.var()),
        "below_0.3": float(np.mean(sj < 0.3)),
    }


def irregular_share(quads: np.ndarray) -> float:
    """Share of interior nodes whose valence (number of distinct mesh edges at the node) is not
    4; a node is interior when no open boundary edge (an edge of one quad only) touches it.

    Args:
        quads: ``(M, 4)`` int node ids (any numbering; unused ids are ignored).

    Returns:
        The share in [0, 1]; 0.0 for a mesh without interior nodes.
    """
    q = np.asarray(quads, dtype=np.int64).reshape(-1, 4)
    if len(q) == 0:
        return 0.0
    e = np.sort(np.stack([q, np.roll(q, -1, axis=1)], axis=-1).reshape(-1, 2), axis=1)
    edges, use = np.unique(e, axis=0, return_counts=True)
    valence = np.bincount(edges.ravel(), minlength=int(q.max()) + 1)
    interior = np.setdiff1d(np.unique(q), edges[use == 1].ravel())
    if len(interior) == 0:
        return 0.0
    return float(np.mean(valence[interior] != 4))
