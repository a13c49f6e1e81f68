"""Structured templates for common block shapes beyond the four-sided patch.

* :func:`ogrid` — a smooth closed loop without corners (a hole's bottom, a boss's cap, a
  spot face): an inner rectangle with ``ceil(n/4) x floor(n/4)``-ish cells and rings of quads
  from it to the boundary, the classic O-grid (Gmsh users build it by hand with transfinite
  volumes). An advancing front or a recombined triangulation leaves a boundary node covered by one
  quad whose corner is the whole interior angle there (157.5 degrees on a 16-gon: scaled
  Jacobian 0.38); the O-grid gives every boundary node two quads.
"""

from __future__ import annotations

import numpy as np

from agents.geometry.loops import interior_angles, signed_area
from agents.geometry.quality import scaled_jacobian
from agents.geometry.smoothing import smooth

__all__ = ["ogrid"]

#: the O-grid is only offered where it is good: below this minimum the other methods run
OGRID_ACCEPT = 0.5


def ogrid(points: np.ndarray, loop: np.ndarray, *, corner_tol: float = np.deg2rad(50.0), shrink: float = 0.6):
    """O-grid mesh of a single smooth loop, or ``None`` where the loop has a corner (a turn of
    more than ``corner_tol`` at a node), fewer than 8 nodes, or the result's minimum scaled
    Jacobian stays below :data:`OGRID_ACCEPT`.

    Args:
        points: ``(m, 2)`` nodes; ``loop`` indexes the boundary, counter-clockwise.
        shrink: the inner rectangle, on the loop's principal axes, is the loop's extent less a
            ring ``(1 - shrink)`` of its half width thick.

    Returns:
        ``(points, quads)`` with the input nodes first and unchanged.
    """
    loop = np.asarray(loop, dtype=np.int64)
    n = len(loop)
    if n < 8 or n % 2:
        return None
    B = points[loop]
    if not np.all(np.isfinite(B)) or signed_area(B) <= 0:
        return None
    ang = interior_angles(B)
    if np.any(np.abs(ang - np.pi) > corner_tol):
        return None
    # the inner rectangle follows the loop's principal axes; cells split in proportion
    c = _centroid(B)
    V = np.linalg.eigh(np.cov((B - c).T))[1]
    e1, e2 = V[:, 1], V[:, 0]
    if e1[0] * e2[1] - e1[1] * e2[0] < 0:  # a counter-clockwise rectangle
        e2 = -e2
    a = float(np.abs((B - c) @ e1).max())
    b = float(np.abs((B - c) @ e2).max())
    t = (1.0 - shrink) * b
    ia, ib = max(a - t, 0.3 * a), max(b - t, 0.3 * b)
    k1_0 = int(np.clip(round(0.5 * n * ia / (ia + ib)), 1, n // 2 - 1))
    trials = []
    for k1 in sorted({int(np.clip(k1_0 + d, 1, n // 2 - 1)) for d in (-1, 0, 1)}):
        rect = [c - ia * e1 - ib * e2, c + ia * e1 - ib * e2, c + ia * e1 + ib * e2, c - ia * e1 + ib * e2]
        s0 = int(np.argmin(np.linalg.norm(B - rect[0], axis=1)))
        for d in (-1, 0, 1):
            P, Q = _ogrid_once(points, np.roll(loop, -((s0 + d) % n)), k1, rect)
            P = _relax(P, Q, len(points))
            trials.append((float(scaled_jacobian(P, Q).min()), k1, d, (P, Q)))
    trials.sort(key=lambda r: -r[0])
    best = None
    # the full smoothing is what costs: only a template that relaxes untangled is worth it
    for _, _, _, (P, Q) in [t[:4] for t in trials[:1] if t[0] > 0.05]:
        fixed = np.zeros(len(P), dtype=bool)
        fixed[: len(points)] = True
        P = smooth(P, Q, fixed)
        q = float(scaled_jacobian(P, Q).min())
        if best is None or q > best[0]:
            best = (q, (P, Q))
    if best is None or best[0] < OGRID_ACCEPT:
        return None
    return best[1]


def _relax(P, Q, n_fixed, iterations=20):
    """Plain (unguarded) Laplacian sweeps of the template's inner nodes."""
    e = np.concatenate([Q[:, [0, 1]], Q[:, [1, 2]], Q[:, [2, 3]], Q[:, [3, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    deg = np.bincount(e.ravel(), minlength=len(P)).astype(float)
    P = P.copy()
    for _ in range(iterations):
        acc = np.zeros_like(P)
        np.add.at(acc, e[:, 0], P[e[:, 1]])
        np.add.at(acc, e[:, 1], P[e[:, 0]])
        P[n_fixed:] = acc[n_fixed:] / np.maximum(deg[n_fixed:], 1)[:, None]
    return P


def _centroid(B):
    """Area centroid of a polygon (taken about its first vertex: exact far from the origin)."""
    o = B[0]
    x, y = B[:, 0] - o[0], B[:, 1] - o[1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    A = cr.sum() / 2
    return o + np.array([((x + xn) * cr).sum(), ((y + yn) * cr).sum()]) / (6 * A)


def _ogrid_once(points, loop, k1, C):
    """The O-grid (unsmoothed) with ``k1`` cells along the inner rectangle ``C``'s first side,
    boundary node 0 facing its first corner."""
    n = len(loop)
    k2 = n // 2 - k1
    B = points[loop]
    # the inner rectangle's perimeter, node i facing boundary node i
    # spaced along each side as the boundary nodes facing it are along theirs
    seg = np.linalg.norm(np.roll(B, -1, axis=0) - B, axis=1)
    starts = [0, k1, k1 + k2, 2 * k1 + k2, n]
    inner = []
    for k in range(4):
        a, b = C[k], C[(k + 1) % 4]
        run = np.r_[0.0, np.cumsum(seg[starts[k] : starts[k + 1]])]
        frac = run[:-1] / run[-1]
        inner.append(a + (b - a) * frac[:, None])
    inner = np.concatenate(inner)
    h = float(np.linalg.norm(np.diff(np.r_[B, B[:1]], axis=0), axis=1).mean())
    t = float(np.linalg.norm(B - inner, axis=1).mean())
    layers = int(np.clip(round(t / max(h, 1e-300)), 1, 12))
    pts = [points]
    nid = len(points)
    rings = [loop]
    for k in range(1, layers + 1):
        ring = B + (inner - B) * (k / layers)
        pts.append(ring)
        rings.append(np.arange(nid, nid + n))
        nid += n
    quads = []
    for a, b in zip(rings[:-1], rings[1:]):
        for i in range(n):
            j = (i + 1) % n
            quads.append([a[i], a[j], b[j], b[i]])
    # the inner rectangle: transfinite from its four sides (ids of the last ring)
    r = rings[-1]
    bottom = r[0 : k1 + 1]
    right = r[k1 : k1 + k2 + 1]
    top = r[k1 + k2 : 2 * k1 + k2 + 1][::-1]
    left = np.r_[r[0], r[n - 1 : 2 * k1 + k2 - 1 : -1]]
    P = np.concatenate(pts)
    grid = np.empty((k1 + 1, k2 + 1), dtype=np.int64)
    grid[:, 0], grid[:, k2], grid[0, :], grid[k1, :] = bottom, top, left, right
    extra = []
    c0, c1, c2, c3 = P[bottom[0]], P[bottom[-1]], P[top[-1]], P[top[0]]
    for i in range(1, k1):
        u = i / k1
        for j in range(1, k2):
            v = j / k2
            p = (
                (1 - v) * P[bottom[i]] + v * P[top[i]] + (1 - u) * P[left[j]] + u * P[right[j]]
                - ((1 - u) * (1 - v) * c0 + u * (1 - v) * c1 + u * v * c2 + (1 - u) * v * c3)
            )
            grid[i, j] = nid
            nid += 1
            extra.append(p)
    if extra:
        P = np.concatenate([P, np.array(extra)])
    for i in range(k1):
        for j in range(k2):
            quads.append([grid[i, j], grid[i + 1, j], grid[i + 1, j + 1], grid[i, j + 1]])
    return P, np.array(quads, dtype=np.int64)
