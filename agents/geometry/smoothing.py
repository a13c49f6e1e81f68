"""Smoothing and untangling of planar quad meshes with fixed nodes.

Every smoother moves only free nodes, never lets a quad invert (a move that would is undone
node by node), and returns a new array; the input is not modified.
"""

from __future__ import annotations

import numpy as np

from .quality import corner_scaled_jacobian, scaled_jacobian, sine_of

__all__ = [
    "node_quads",
    "edge_neighbours",
    "laplacian_smooth",
    "angle_based_smooth",
    "optimize_nodes",
    "independent_groups",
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


_DIRS = np.array([[np.cos(t), np.sin(t)] for t in np.linspace(0, 2 * np.pi, 8, endpoint=False)])


class _Rings:
    """The quads around a group of nodes that share no quad, padded to one width.

    For node g and its r-th quad ``(g, a, d, b)`` counter-clockwise from g: ``A, D, B`` hold the
    other three corners; the corner at d does not depend on g's position and is kept apart.
    """

    def __init__(self, pts: np.ndarray, quads: np.ndarray, ptr: np.ndarray, idx: np.ndarray, group: np.ndarray):
        counts = ptr[group + 1] - ptr[group]
        width = int(counts.max())
        col = np.arange(width)
        self.valid = col[None, :] < counts[:, None]
        # padding repeats the node's first quad (it changes neither the minimum nor, masked, the mean)
        pos = ptr[group][:, None] + np.where(self.valid, col[None, :], 0)
        ring = quads[idx[pos]]  # (G, R, 4)
        k = np.argmax(ring == group[:, None, None], axis=2)
        take = lambda off: np.take_along_axis(ring, ((k + off) % 4)[..., None], axis=2)[..., 0]  # noqa: E731
        self.A, self.D, self.B = pts[take(1)], pts[take(2)], pts[take(3)]
        self.cd = corner_scaled_jacobian(self.B - self.D, self.A - self.D)  # (G, R)
        # what quality() needs of A, B and D, per (G, 1, R): coordinates, D - A, D - B, lengths
        A, B, D = self.A[:, None], self.B[:, None], self.D[:, None]
        self._ax, self._ay, self._bx, self._by = A[..., 0], A[..., 1], B[..., 0], B[..., 1]
        da, db = D - A, D - B
        self._dax, self._day, self._dbx, self._dby = da[..., 0], da[..., 1], db[..., 0], db[..., 1]
        self._lda = np.sqrt(self._dax * self._dax + self._day * self._day)
        self._ldb = np.sqrt(self._dbx * self._dbx + self._dby * self._dby)
        self.n = 4.0 * counts

    def quality(self, X: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """``(G, C)`` min corner scaled Jacobian of each node's quads, node g at ``X[g, c]``,
        plus 0.2 times their mean (the mean breaks near-ties toward better quads overall).
        With ``rows``, of those nodes of the group only (``X`` then ``(len(rows), C, 2)``): the
        same values, row by row."""
        sel = slice(None) if rows is None else rows
        # the three corners that move with x, from two vectors x -> A, x -> B and their lengths
        # (x - A is exactly -(A - x), so each length serves two corners)
        x, y = X[:, :, None, 0], X[:, :, None, 1]  # (G, C, 1)
        ax, ay = self._ax[sel] - x, self._ay[sel] - y
        bx, by = self._bx[sel] - x, self._by[sel] - y
        la, lb = np.sqrt(ax * ax + ay * ay), np.sqrt(bx * bx + by * by)
        ci = sine_of(ax * by - ay * bx, la, lb)
        ca = sine_of(self._dax[sel] * -ay - self._day[sel] * -ax, self._lda[sel], la)
        cb = sine_of(-bx * self._dby[sel] - -by * self._dbx[sel], lb, self._ldb[sel])
        cd = self.cd[sel][:, None]
        # the four corners' minimum and sum (in this order: numpy sums four values left to right)
        mn = np.minimum(np.minimum(np.minimum(ci, ca), cb), cd).min(axis=2)
        tot = column_sum((ci + ca + cb + cd) * self.valid[sel][:, None], axis=2)
        return mn + 0.2 * tot / self.n[sel][:, None]


def column_sum(a: np.ndarray, axis: int) -> np.ndarray:
    """``a.sum(axis)`` added strictly left to right, so that zeros padded at the end change
    nothing, bit for bit (numpy's pairwise sum regroups from eight terms on): a node's result
    does not depend on the widest ring of the group it is searched in, nor on which other
    blocks are optimised in the same call."""
    a = np.moveaxis(a, axis, 0)
    tot = a[0].copy()
    for col in a[1:]:
        tot += col
    return tot


def independent_groups(visit: np.ndarray, quads: np.ndarray, ptr: np.ndarray, idx: np.ndarray) -> list[np.ndarray]:
    """Split ``visit`` (in order) into groups of nodes no two of which share a quad (greedy colouring)."""
    colour: dict[int, int] = {}
    groups: list[list[int]] = []
    for i in visit:
        i = int(i)
        near = quads[idx[ptr[i] : ptr[i + 1]]].ravel()
        used = {colour[j] for j in near.tolist() if j in colour}
        c = 0
        while c in used:
            c += 1
        colour[i] = c
        if c == len(groups):
            groups.append([])
        groups[c].append(i)
    return [np.array(g, dtype=np.int64) for g in groups]


def _optimize_group(pts: np.ndarray, rings: _Rings, group: np.ndarray) -> bool:
    """Compass search for every node of ``group`` at once; moves them in ``pts``."""
    X0 = pts[group]
    w = rings.valid.sum(1)[:, None]  # each node's number of quads
    m = rings.valid[..., None]
    starts = np.stack(
        [
            X0,
            0.5 * column_sum((rings.A + rings.B) * m, 1) / w,  # the neighbours' mean
            column_sum((rings.A + rings.B - rings.D) * m, 1) / w,  # the parallelogram completions' mean
        ],
        axis=1,
    )
    vals = rings.quality(starts)
    j = np.argmax(vals, axis=1)
    r = np.arange(len(group))
    best, best_p = vals[r, j], starts[r, j]
    scale = column_sum(np.linalg.norm(rings.A - X0[:, None], axis=2) * rings.valid, 1) / w[:, 0]
    h = scale / 3.0
    best, best_p, h = best.copy(), best_p.copy(), h.copy()
    for _step in range(40):
        # only the nodes still searching are evaluated: a group's search ran as long as its
        # slowest node over all of its nodes (large groups: most steps for nodes long done)
        rows = np.flatnonzero(h > 5e-3 * scale)
        if not len(rows):
            break
        cands = best_p[rows, None, :] + h[rows, None, None] * _DIRS[None]
        vals = rings.quality(cands, rows)
        j = np.argmax(vals, axis=1)
        k = np.arange(len(rows))
        v = vals[k, j]
        up = v > best[rows] + 1e-6
        best[rows[up]] = v[up]
        best_p[rows[up]] = cands[k[up], j[up]]
        h[rows[~up]] = 0.5 * h[rows[~up]]
    moved = np.any(best_p != X0, axis=1)
    pts[group[moved]] = best_p[moved]
    return bool(moved.any())


def optimize_nodes(
    points: np.ndarray,
    quads: np.ndarray,
    fixed: np.ndarray,
    nodes: np.ndarray | None = None,
    sweeps: int = 3,
    below: float = 0.5,
) -> np.ndarray:
    """Move free nodes to maximise the minimum scaled Jacobian of their quads.

    A compass search per node (8 directions, step shrinking from a third of the local edge
    length) from the best of the current position, the neighbours' mean and the parallelogram
    completions. Nodes that share no quad are searched together (one vectorised search per
    group of a greedy colouring), which is a Gauss-Seidel sweep in the colouring's order.
    Works on inverted elements too, so it also untangles.

    Args:
        nodes: which nodes to visit (default: every free node of a quad below ``below``).
        sweeps: passes over the nodes (stops early when nothing moves).
    """
    pts = np.array(points, dtype=float)
    fixed = np.asarray(fixed, dtype=bool)
    quads = np.asarray(quads, dtype=np.int64)
    ptr, idx = node_quads(len(pts), quads)
    for _ in range(sweeps):
        if nodes is None:
            sj = scaled_jacobian(pts, quads)
            visit = np.unique(quads[sj < below])
        else:
            visit = np.asarray(nodes, dtype=np.int64)
        visit = visit[~fixed[visit]]
        visit = visit[ptr[visit + 1] > ptr[visit]]
        if len(visit) == 0:
            break
        improved = False
        for group in independent_groups(visit, quads, ptr, idx):
            improved |= _optimize_group(pts, _Rings(pts, quads, ptr, idx, group), group)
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
