"""Cavity remeshing: fewer irregular nodes in a finished planar quad mesh, boundary fixed.

The local clean-up operations of :mod:`dmsh_cad.cleanup` (doublets, edge rotations, diagonal
collapses) fix irregular nodes that sit side by side; in a refined mesh they stand apart and a
single operation rarely lowers their count. This module takes the other classical route (the
cavity remeshing of Gmsh's quasi-structured pipeline, Reberol et al. 2021, with the
zero-singularity pattern only): around an irregular node, grow a *cavity* of quads ring by ring;
where the cavity is a disk, give every node of its boundary loop the number of cavity quads it
needs to end regular (``4`` quads in all inside the block; on the block's boundary the ideal of
its angle, :func:`dmsh_cad.cleanup.ideal_valence`), which types the loop as a submapping block
(+1 a corner of one quad, 0 a side node of two, -1 a reflex node of three,
:mod:`dmsh_cad.submap`). Where those types sum to 4 and the logical polygon closes and is
simple, the cavity is remeshed as that structured grid: every node of the cavity, its loop
included, is then regular, so each replacement lowers the irregular count by the irregular
nodes it held (at least the one it grew from). Where a cavity's boundary types sum to 3 or 5,
the patch of one irregular node in the middle (:func:`star_pattern`: three or five structured
sectors) is taken instead where the cavity held at least two irregular nodes. A replacement is
taken only where its minimum scaled Jacobian is at least the lower of the cavity's minimum
before and the block's (so the block's minimum never falls; :data:`KEEP_MIN` asks for the
cavity's own) and its mean at least the cavity's before less :data:`MEAN_SLACK`.

Boundary nodes (the first ``n_fixed``) never move and are never removed; every replacement puts
quads with the same boundary loop in place of the cavity's, so the mesh stays conforming and
all-quad by construction, and a structured grid of positive quads on that loop fills exactly the
cavity (no inverted quad is ever taken).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from itertools import chain

import numpy as np

from agents.geometry.loops import interior_angles
from agents.geometry.quality import scaled_jacobian
from agents.geometry.smoothing import angle_based_smooth, laplacian_smooth, smooth

from .cleanup import ideal_valence
from .errors import GeometryError, MeshingError
from .submap import submap

__all__ = ["regularize", "irregular_nodes", "star_pattern", "RINGS", "MEAN_SLACK"]

#: rings of quads a cavity grows to around its seed before the seed is given up
RINGS = 6
#: a seed whose own cavities all fail is tried with each irregular node this many neighbour
#: steps away or nearer (0: never), the cavity grown from both over :data:`PAIR_RINGS` rings
PAIR_DEPTH = 3
PAIR_RINGS = 2
#: passes over the irregular nodes (a replacement can make a later cavity feasible)
PASSES = 3
#: a replacement may lower its cavity's mean scaled Jacobian by this much
MEAN_SLACK = 0.05
#: a star patch whose Laplacian and angle-based sweeps leave a quad under this gets the full
#: smoothing (:func:`agents.geometry.smoothing.smooth`): on the FreeMesh-RL domains 0.85 leaves
#: 670 irregular nodes of the fallback's 1060, 0.5 leaves 719 and 0 (never) 756, at about 12%
#: more time than 0.5 (more patches pass the quality guard)
STAR_OPTIMIZE_BELOW = 0.85
#: where True a replacement's minimum must reach its cavity's minimum before; else only the
#: block's minimum before (a cavity away from the worst quad may then get worse, not under it)
KEEP_MIN = False


def _targets(points: np.ndarray, loops: Sequence[np.ndarray], n: int) -> np.ndarray:
    """``(n,)`` the number of quads each node needs to be regular: 4 inside the block; on a
    loop, its ideal valence less one (the two boundary edges hold one quad fewer than edges)."""
    return ideal_valence(points, loops, n) - np.isin(np.arange(n), np.concatenate(loops)).astype(np.int64)


def irregular_nodes(points: np.ndarray, quads: np.ndarray, loops: Sequence[np.ndarray]) -> np.ndarray:
    """Ids of the nodes of ``quads`` whose number of quads is not their target
    (:func:`regularize`'s measure: an interior node with other than four quads, a boundary node
    with other than the ideal of its angle)."""
    q = np.asarray(quads, dtype=np.int64)
    n = len(points)
    count = np.bincount(q.ravel(), minlength=n)
    want = _targets(np.asarray(points), loops, n)
    used = count > 0
    return np.nonzero(used & (count != want))[0]


class _Mesh:
    """Quads with a node -> quads map, kept up to date by :meth:`replace`."""

    def __init__(self, points: np.ndarray, quads: np.ndarray, want: np.ndarray):
        self.P = [np.asarray(p, dtype=np.float64) for p in points]
        self.quads: list[tuple | None] = [tuple(int(v) for v in q) for q in quads]
        self.at: list[set[int]] = [set() for _ in range(len(points))]
        for k, q in enumerate(self.quads):
            for v in q:
                self.at[v].add(k)
        self.want = list(int(w) for w in want)
        # per node: in use with other than its wanted number of quads (kept by replace)
        self.irr = [bool(a) and len(a) != w for a, w in zip(self.at, self.want)]

    def _half(self, k: int) -> tuple:
        a, b, c, d = self.quads[k]
        return (a, b), (b, c), (c, d), (d, a)

    def irregular(self, v: int) -> bool:
        return self.irr[v]

    def loop_of(self, cav: set[int]) -> list[int] | None:
        """The cavity's boundary loop (counter-clockwise, as the quads), or None where the cavity
        is not a disk (a pinch node or more than one loop)."""
        half = set(chain.from_iterable(map(self._half, cav)))
        nxt: dict[int, int] = {}
        for u, v in half:
            if (v, u) not in half:
                if u in nxt:
                    return None  # pinched: two boundary edges leave one node
                nxt[u] = v
        if not nxt:
            return None
        start = next(iter(nxt))
        loop = [start]
        v = nxt[start]
        while v != start:
            loop.append(v)
            if len(loop) > len(nxt):
                return None
            v = nxt[v]
        return loop if len(loop) == len(nxt) else None

    def replace(self, cav: set[int], loop: list[int], P2: np.ndarray, Q2: np.ndarray) -> None:
        inner = {v for k in cav for v in self.quads[k]} - set(loop)
        for k in cav:
            for v in self.quads[k]:
                self.at[v].discard(k)
            self.quads[k] = None
        m = len(loop)
        ids = list(loop)
        for p in P2[m:]:
            ids.append(len(self.P))
            self.P.append(np.asarray(p, dtype=np.float64))
            self.at.append(set())
            self.want.append(4)
        for v in inner:
            self.want[v] = 0  # gone: never a seed again
        for q in Q2:
            k = len(self.quads)
            quad = tuple(ids[int(j)] for j in q)
            self.quads.append(quad)
            for v in quad:
                self.at[v].add(k)
        self.irr.extend([False] * (len(self.P) - len(self.irr)))
        for v in set(ids) | inner:
            self.irr[v] = bool(self.at[v]) and len(self.at[v]) != self.want[v]


def star_pattern(points: np.ndarray, types: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The quad mesh of a ``v``-sided patch (``v`` = 3 or 5) with one interior node of valence
    ``v``: ``v`` structured sectors, one at each corner, meeting at the centre.

    ``points`` are the loop's nodes (counter-clockwise), ``types`` theirs: exactly ``v`` corners
    (+1) and side nodes (0). The separatrix from the centre to side ``j`` has ``L_j`` segments
    and side ``j`` (corner ``j`` to corner ``j + 1``) then ``s_j = L_(j-1) + L_(j+1)``
    segments; the patch exists where that system (invertible for odd ``v``) has a solution in
    positive integers. Sector ``j`` is an ``L_(j-1) x L_j`` grid; nodes are placed by
    transfinite interpolation of each sector's sides (the centre at the loop's mean, the
    separatrices straight), then smoothed with the loop fixed.

    Returns:
        ``(P, Q)``: the loop's nodes first and unchanged, then the new nodes; the quads,
        counter-clockwise.

    Raises:
        MeshingError: no such patch for these types and side lengths, or an inverted quad.
    """
    points = np.asarray(points, dtype=np.float64)
    types = np.asarray(types, dtype=np.int64)
    k = len(points)
    corners = np.nonzero(types == 1)[0]
    v = len(corners)
    if v not in (3, 5) or np.any((types != 0) & (types != 1)):
        raise MeshingError("a star patch needs 3 or 5 convex corners and side nodes only")
    s = np.diff(np.append(corners, corners[0] + k))
    M = np.zeros((v, v))
    for j in range(v):
        M[j, (j - 1) % v] += 1
        M[j, (j + 1) % v] += 1
    L = np.linalg.solve(M, s.astype(np.float64))
    Li = np.rint(L).astype(np.int64)
    if np.any(np.abs(L - Li) > 1e-9) or np.any(Li < 1):
        raise MeshingError(f"sides {s.tolist()} admit no star patch")
    P = list(points)
    centre = len(P)
    P.append(points.mean(axis=0))
    sep = []  # sep[j][t]: t = 0 at the hit on side j, L_j at the centre
    for j in range(v):
        a = Li[(j - 1) % v]
        hit = int((corners[j] + a) % k)
        ids = [hit]
        for t in range(1, Li[j]):
            ids.append(len(P))
            P.append(points[hit] + (P[centre] - points[hit]) * (t / Li[j]))
        ids.append(centre)
        sep.append(ids)
    quads = []
    for j in range(v):
        a, b = int(Li[(j - 1) % v]), int(Li[j])  # along side j, along separatrix j
        g = np.full((a + 1, b + 1), -1, dtype=np.int64)
        c0 = int(corners[j])
        for u in range(a + 1):
            g[u, 0] = (c0 + u) % k
            g[u, b] = sep[(j - 1) % v][u]
        for w in range(b + 1):
            g[0, w] = (c0 - w) % k
            g[a, w] = sep[j][w]
        for u in range(1, a):
            for w in range(1, b):
                x, y = u / a, w / b
                p = (
                    (1 - y) * P[g[u, 0]] + y * P[g[u, b]] + (1 - x) * P[g[0, w]] + x * P[g[a, w]]
                    - ((1 - x) * (1 - y) * P[g[0, 0]] + x * (1 - y) * P[g[a, 0]]
                       + x * y * P[g[a, b]] + (1 - x) * y * P[g[0, b]])
                )
                g[u, w] = len(P)
                P.append(p)
        for u in range(a):
            for w in range(b):
                quads.append((g[u, w], g[u + 1, w], g[u + 1, w + 1], g[u, w + 1]))
    P = np.array(P)
    Q = np.array(quads, dtype=np.int64)
    fixed = np.zeros(len(P), dtype=bool)
    fixed[:k] = True
    P = angle_based_smooth(laplacian_smooth(P, Q, fixed, iterations=4), Q, fixed, iterations=6)
    sj = scaled_jacobian(P, Q)
    if sj.min() < STAR_OPTIMIZE_BELOW:  # the node optimisation only where the sweeps leave bad quads
        P = smooth(P, Q, fixed)
        sj = scaled_jacobian(P, Q)
    if sj.min() <= 0:
        raise MeshingError(f"{int(np.sum(sj <= 0))} inverted quad(s) in the star patch")
    return P, Q


def _grow(mesh: _Mesh, cav: set[int]) -> set[int]:
    nodes = {v for k in cav for v in mesh.quads[k]}
    return set().union(*(mesh.at[v] for v in nodes))


def _fits(types: np.ndarray, total: int) -> bool:
    """The cheap part of a pattern's test, before any geometry: a submap's logical polygon
    closes; a star's corners are all convex and its separatrices whole."""
    if total == 4:
        d = np.mod(np.cumsum(types), 4)
        return bool(np.all(np.bincount(d, minlength=4)[:2] == np.bincount(d, minlength=4)[2:]))
    if np.any(types < 0):
        return False
    corners = np.flatnonzero(types == 1)
    sides = np.diff(np.append(corners, corners[0] + len(types)))
    # s_j = L_(j-1) + L_(j+1): 2 L_j = s_(j+1) - s_(j+3) + s_(j+5) - ... (v terms, v odd)
    v = len(sides)
    twice = [sum((-1) ** i * sides[(j + 1 + 2 * i) % v] for i in range(v)) for j in range(v)]
    return all(t > 0 and t % 2 == 0 for t in twice)


def _try_cavity(mesh: _Mesh, cav: set[int], block_min: float) -> bool:
    """Remesh the cavity where a pattern fits and the quality guard holds (see the module's
    text); two ways to type its loop: every node made regular, else the loop's irregular
    nodes kept as they are (only the cavity's inside made regular)."""
    loop = mesh.loop_of(cav)
    if loop is None or len(loop) < 4:
        return False
    quads = mesh.quads
    inside = Counter(chain.from_iterable(quads[k] for k in cav))
    fixed_t = np.array([2 - (mesh.want[b] - (len(mesh.at[b]) - inside[b])) for b in loop])
    irr = mesh.irr
    irregular_loop = np.array([irr[b] for b in loop])
    irregular_all = sum(irr[v] for v in inside)
    ways = [(fixed_t, 0)]
    if irregular_loop.any():  # the second way, where its types differ from the first's
        kept_t = np.where(irregular_loop, [2 - inside[b] for b in loop], fixed_t)
        if not np.array_equal(kept_t, fixed_t):
            ways.append((kept_t, int(irregular_loop.sum())))
    old = None
    for types, kept in ways:
        if types.min() < -1 or types.max() > 1:
            continue
        total = int(types.sum())
        if total not in (3, 4, 5):
            continue
        # after: every node regular but the kept ones (a submap) and the star's centre
        if irregular_all - kept - (total != 4) < 1 or not _fits(types, total):
            continue
        if old is None:
            ids = sorted(cav)
            cq = np.array([mesh.quads[k] for k in ids], dtype=np.int64)
            uniq, local = np.unique(cq, return_inverse=True)
            old = scaled_jacobian(np.array([mesh.P[v] for v in uniq]), local.reshape(-1, 4))
            floor = float(old.min()) if KEEP_MIN else min(float(old.min()), block_min)
            pts = np.array([mesh.P[v] for v in loop])
            angles = interior_angles(pts)
        # the best a node of the loop can do: its angle shared equally by its quads in the cavity
        with np.errstate(invalid="ignore"):
            best = np.sin(angles / (2 - types))
        if float(best.min()) < floor:
            continue
        try:
            if total == 4:
                P2, Q2 = submap(pts, np.arange(len(loop)), types)
            else:
                P2, Q2 = star_pattern(pts, types)
        except (MeshingError, GeometryError, np.linalg.LinAlgError):
            continue  # no such pattern here (a lattice that overlaps, an inverted quad, ...)
        new = scaled_jacobian(P2, Q2)
        if float(new.min()) < floor or float(new.mean()) < float(old.mean()) - MEAN_SLACK:
            continue
        mesh.replace(cav, loop, P2, Q2)
        return True
    return False


def _near_irregular(mesh: _Mesh, s: int, depth: int) -> list[int]:
    """The irregular nodes within ``depth`` quad-neighbour steps of ``s``, nearest first."""
    seen = {s}
    frontier = [s]
    out = []
    for _ in range(depth):
        nxt = []
        for v in frontier:
            for k in mesh.at[v]:
                for u in mesh.quads[k]:
                    if u not in seen:
                        seen.add(u)
                        nxt.append(u)
                        if mesh.irregular(u):
                            out.append(u)
        frontier = nxt
    return out


def _try_pairs(mesh: _Mesh, s: int, block_min: float, depth: int) -> bool:
    """Cavities grown from ``s`` and one irregular node near it together (a dislocation and its
    partner: neither closes alone)."""
    for t in _near_irregular(mesh, s, depth):
        cav = set(mesh.at[s]) | set(mesh.at[t])
        for r in range(PAIR_RINGS):
            if r:
                cav = _grow(mesh, cav)
            if _try_cavity(mesh, cav, block_min):
                return True
        if not mesh.irregular(s):
            return False
    return False


def regularize(
    points: np.ndarray,
    quads: np.ndarray,
    loops: Sequence[np.ndarray],
    *,
    rings: int = RINGS,
    passes: int = PASSES,
    pairs: int = PAIR_DEPTH,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Fewer irregular nodes by cavity remeshing (see the module's text).

    Args:
        points: ``(n, 2)`` nodes; the nodes of ``loops`` (the block's boundary, outer loop
            counter-clockwise, holes clockwise) come first and stay where they are.
        quads: ``(m, 4)`` counter-clockwise quads.
        loops: the boundary loops, as the region mesher got them.

    Returns:
        ``(points, quads, removed)``: the boundary nodes first and unchanged, then the interior
        nodes still in use (old ones in their order, then new ones); the quads; and how many
        irregular nodes (:func:`irregular_nodes`) fewer there are. The input comes back as it
        was where no cavity could be taken.
    """
    points = np.asarray(points, dtype=np.float64)
    quads = np.asarray(quads, dtype=np.int64)
    if len(quads) == 0:
        return points, quads, 0
    nb = int(max(int(np.max(lp)) for lp in loops)) + 1 if len(loops) else 0
    want = _targets(points, loops, len(points))
    before = len(irregular_nodes(points, quads, loops))
    if before == 0:
        return points, quads, 0
    mesh = _Mesh(points, quads, want)
    block_min = float(scaled_jacobian(points, quads).min())
    took = 0
    # seed -> the quads its cavities reached (with a ring's margin) when they all failed: while
    # none of those is replaced, every cavity it grows is the same and fails the same way (a
    # replacement elsewhere adds no quad at their nodes)
    failed: dict[int, set[int]] = {}
    for _ in range(passes):
        taken = 0
        seeds = [v for v, bad in enumerate(mesh.irr) if bad]
        for s in seeds:
            if not mesh.irregular(s):
                continue
            if s in failed and all(mesh.quads[k] is not None for k in failed[s]):
                continue
            cav = set(mesh.at[s])
            for r in range(rings):
                if r:
                    bigger = _grow(mesh, cav)
                    if len(bigger) == len(cav):
                        break
                    cav = bigger
                if _try_cavity(mesh, cav, block_min):
                    taken += 1
                    failed.pop(s, None)
                    break
            else:
                if pairs and _try_pairs(mesh, s, block_min, pairs):
                    taken += 1
                    failed.pop(s, None)
                    continue
                failed[s] = _grow(mesh, cav)
        took += taken
        if not taken:
            break
    if not took:
        return points, quads, 0
    live = [q for q in mesh.quads if q is not None]
    Q = np.array(live, dtype=np.int64)
    used = np.zeros(len(mesh.P), dtype=bool)
    used[Q.ravel()] = True
    used[:nb] = True
    order = np.concatenate([np.arange(nb), np.nonzero(used[nb:])[0] + nb])
    remap = np.full(len(mesh.P), -1, dtype=np.int64)
    remap[order] = np.arange(len(order))
    P = np.array(mesh.P)[order]
    Q = remap[Q]
    after = len(irregular_nodes(P, Q, loops))
    return P, Q, before - after
