"""Smoothing and untangling of planar quad meshes with fixed nodes.

Every smoother moves only free nodes, never lets a quad invert (a move that would is undone
node by node), and returns a new array; the input is not modified.
"""

from __future__ import annotations

import numpy as np

from .quality import scaled_jacobian

__all__ = [
    "node_quads",
    "edge_neighbours",
    "laplacian_smooth",
    "angle_based_smooth",
    "optimize_nodes",
    "untangle",
    "smooth",
]


def node_quads(n_nodes: int, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CSR map node -> incident quads: ``quads_of[i] = idx[ptr[i]:ptr[i+1]]``."""
    flat = quads.ravel()
    order = np.argsort(flat, kind="stable")
    ptr = np.zeros(n_nodes + 1, dtype=np.int64)
    np.add.at(ptr, flat + 1, 1)
    return np.cumsum(ptr), order // 4


def edge_neighbours(quads: np.ndarray) -> np.ndarray:
    """``(e, 2)`` unique undirected edges of a quad mesh (both directions not repeated)."""
    e = np.stack([quads, np.roll(quads, -1, axis=1)], axis=-1).reshape(-1, 2)
    return np.unique(np.sort(e, axis=1), axis=0)


def _guarded(old: np.ndarray, new: np.ndarray, quads: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """Accept ``new`` positions except for nodes of quads that fell below their floor."""
    out = new.copy()
    for _ in range(8):
        sj = scaled_jacobian(out, quads)
        bad = sj < floor
        if not np.any(bad):
            break
        nodes = np.unique(quads[bad])
        moved = np.any(out[nodes] != old[nodes], axis=1)
        if not np.any(moved):
            break
        out[nodes[moved]] = old[nodes[moved]]
    return out


def _floor(points, quads):
    # a quad may get worse, but must never go below min(its value, small positive)
    return np.minimum(scaled_jacobian(points, quads), 0.05) - 1e-12


def laplacian_smooth(
    points: np.ndarray,
    quads: np.ndarray,
    fixed: np.ndarray,
    iterations: int = 10,
    relax: float = 0.5,
) -> np.ndarray:
    """Constrained Laplacian smoothing: each free node moves toward its edge neighbours' mean.

    Args:
        points: ``(n, 2)`` coordinates.
        quads: ``(m, 4)`` counter-clockwise node ids.
        fixed: ``(n,)`` bool, nodes that must not move (the boundary).
        iterations: sweeps.
        relax: step factor gamma in ``v += gamma * (mean(neighbours) - v)``.
    """
    pts = np.array(points, dtype=float)
    edges = edge_neighbours(quads)
    n = len(pts)
    deg = np.bincount(edges.ravel(), minlength=n).astype(float)
    free = ~np.asarray(fixed, dtype=bool) & (deg > 0)
    floor = _floor(pts, quads)
    for _ in range(iterations):
        acc = np.zeros_like(pts)
        np.add.at(acc, edges[:, 0], pts[edges[:, 1]])
        np.add.at(acc, edges[:, 1], pts[edges[:, 0]])
        target = acc / np.maximum(deg, 1)[:, None]
        new = pts.copy()
        new[free] += relax * (target[free] - pts[free])
        pts = _guarded(pts, new, quads, floor)
    return pts


def _rings(n: int, quads: np.ndarray, free: np.ndarray):
    """Triples (node, nbr, nbr_prev, nbr_next) of the ordered edge-neighbour ring of free nodes."""
    nxt = {}
    for q in quads:
        for k in range(4):
            i, a, b = q[k], q[(k + 1) % 4], q[(k + 3) % 4]
            if free[i]:
                nxt.setdefault(i, {})[a] = b  # going CCW around i: a then b
    rows = []
    for i, chain in nxt.items():
        start = next(iter(chain))
        ring = [start]
        while True:
            nb = chain.get(ring[-1])
            if nb is None or nb == start or len(ring) > len(chain):
                break
            ring.append(nb)
        if len(ring) != len(chain) or chain.get(ring[-1]) != start:
            continue  # open star (should not happen for free nodes): skip
        k = len(ring)
        for j in range(k):
            rows.append((i, ring[j], ring[j - 1], ring[(j + 1) % k]))
    return np.array(rows, dtype=np.int64).reshape(-1, 4)


def angle_based_smooth(
    points: np.ndarray, quads: np.ndarray, fixed: np.ndarray, iterations: int = 10
) -> np.ndarray:
    """Angle-based smoothing (Zhou & Shimada, 2000).

    For a free node N and each edge neighbour N_j, the vector N_j -> N is rotated about N_j so
    that it bisects the angle between N_j's neighbours N_{j-1} and N_{j+1} in N's ring; N moves to
    the mean of the rotated points. Moves that would invert a quad are undone.
    """
    pts = np.array(points, dtype=float)
    n = len(pts)
    free = ~np.asarray(fixed, dtype=bool)
    rows = _rings(n, quads, free)
    if len(rows) == 0:
        return pts
    floor = _floor(pts, quads)
    node, nb, prv, nx = rows.T
    cnt = np.bincount(node, minlength=n).astype(float)
    movable = cnt > 0
    for _ in range(iterations):
        v = pts[node] - pts[nb]
        a1 = pts[prv] - pts[nb]
        a2 = pts[nx] - pts[nb]
        ang_v = np.arctan2(v[:, 1], v[:, 0])
        t1 = np.mod(np.arctan2(a1[:, 1], a1[:, 0]) - ang_v, 2 * np.pi)  # ccw from v to prev
        t2 = np.mod(ang_v - np.arctan2(a2[:, 1], a2[:, 0]), 2 * np.pi)  # ccw from next to v
        beta = 0.5 * (t1 - t2)
        # rotation that moves v toward the bisector of the wedge between next and prev
        c, s = np.cos(beta), np.sin(beta)
        rv = np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]])
        cand = pts[nb] + rv
        acc = np.zeros_like(pts)
        np.add.at(acc, node, cand)
        new = pts.copy()
        new[movable] = acc[movable] / cnt[movable, None]
        pts = _guarded(pts, new, quads, floor)
    return pts


def _ring_quality(pts: np.ndarray, ring: np.ndarray, i: int, cands: np.ndarray) -> np.ndarray:
    """``(c,)`` min corner scaled Jacobian of the quads ``ring`` with node i at each candidate."""
    P = np.broadcast_to(pts[ring], (len(cands),) + ring.shape + (2,)).copy()
    mask = ring == i
    P[:, mask] = cands[:, None, :]
    nxt = P[:, :, [1, 2, 3, 0]]
    prv = P[:, :, [3, 0, 1, 2]]
    e1 = nxt - P
    e2 = prv - P
    crs = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
    den = np.sqrt((e1 * e1).sum(-1) * (e2 * e2).sum(-1))
    sj = np.where(den > 0, crs / np.where(den > 0, den, 1.0), -1.0)
    sj = sj.reshape(len(cands), -1)
    # the worst corner decides; the mean breaks near-ties toward better quads overall
    return sj.min(axis=1) + 0.2 * sj.mean(axis=1)


_DIRS = np.array([[np.cos(t), np.sin(t)] for t in np.linspace(0, 2 * np.pi, 8, endpoint=False)])


def optimize_nodes(
    points: np.ndarray,
    quads: np.ndarray,
    fixed: np.ndarray,
    nodes: np.ndarray | None = None,
    sweeps: int = 3,
    below: float = 0.5,
) -> np.ndarray:
    """Move free nodes one by one to maximise the minimum scaled Jacobian of their quads.

    A compass search (8 directions, step shrinking from a third of the local edge length) from
    the best of the current position, the neighbours' mean and the parallelogram completions.
    Works on inverted elements too, so it also untangles.

    Args:
        nodes: which nodes to visit (default: every free node of a quad below ``below``).
        sweeps: passes over the nodes (stops early when nothing moves).
    """
    pts = np.array(points, dtype=float)
    fixed = np.asarray(fixed, dtype=bool)
    ptr, idx = node_quads(len(pts), quads)
    for _ in range(sweeps):
        if nodes is None:
            sj = scaled_jacobian(pts, quads)
            visit = np.unique(quads[sj < below])
        else:
            visit = np.asarray(nodes)
        visit = visit[~fixed[visit]]
        if len(visit) == 0:
            break
        improved = False
        for i in visit:
            qs = idx[ptr[i] : ptr[i + 1]]
            if len(qs) == 0:
                continue
            ring = quads[qs]
            k = np.argmax(ring == i, axis=1)
            r = np.arange(len(qs))
            a = ring[r, (k + 1) % 4]
            d = ring[r, (k + 2) % 4]
            b = ring[r, (k + 3) % 4]
            starts = np.array(
                [pts[i], 0.5 * (pts[a] + pts[b]).mean(axis=0), (pts[a] + pts[b] - pts[d]).mean(axis=0)]
            )
            vals = _ring_quality(pts, ring, i, starts)
            j = int(np.argmax(vals))
            best, best_p = float(vals[j]), starts[j]
            scale = float(np.mean(np.linalg.norm(pts[a] - pts[i], axis=1)))
            h = scale / 3.0
            for _step in range(40):
                if h <= 5e-3 * scale:
                    break
                cands = best_p + h * _DIRS
                vals = _ring_quality(pts, ring, i, cands)
                j = int(np.argmax(vals))
                if vals[j] > best + 1e-6:
                    best, best_p = float(vals[j]), cands[j]
                else:
                    h *= 0.5
            if np.any(best_p != pts[i]):
                pts[i] = best_p
                improved = True
        if not improved:
            break
    return pts


def untangle(points: np.ndarray, quads: np.ndarray, fixed: np.ndarray, sweeps: int = 10) -> np.ndarray:
    """Remove inverted quads by optimising the free nodes of the inverted ones and their rings."""
    pts = np.array(points, dtype=float)
    for _ in range(sweeps):
        sj = scaled_jacobian(pts, quads)
        if sj.min() > 0:
            break
        nodes = np.unique(quads[sj <= 0])
        pts = optimize_nodes(pts, quads, fixed, nodes=nodes, sweeps=1)
    return pts


def smooth(
    points: np.ndarray, quads: np.ndarray, fixed: np.ndarray, iterations: int = 10
) -> np.ndarray:
    """The default pipeline: untangle, Laplacian, angle-based, then optimise the worst nodes."""
    pts = untangle(points, quads, fixed)
    pts = laplacian_smooth(pts, quads, fixed, iterations=iterations // 2 + 1)
    pts = angle_based_smooth(pts, quads, fixed, iterations=iterations)
    pts = untangle(pts, quads, fixed)
    return optimize_nodes(pts, quads, fixed, sweeps=3, below=0.7)
