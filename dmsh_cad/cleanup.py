"""Topological clean-up of a planar mesh of quads (and triangles): fewer irregular nodes.

A node is *irregular* when its valence (number of mesh edges at it) differs from its ideal: 4
inside the region; on the boundary ``1 + round(angle / 90 deg)`` (at least 2), so that a node
on a straight boundary (3 edges in the region) is regular in the assembled mesh once the
neighbouring region adds its own. A triangle counts as one irregular node too (the fallback
refines it into three quads around a 3-valent centre). Four local operations:

- **doublet removal**: an interior node with two edges is removed, its two quads merged;
- **edge rotation**: the edge between two quads is turned to the other diagonal of their
  hexagon (two ways): its end nodes lose an edge, two nodes of the hexagon gain one;
- **diagonal collapse**: a quad is collapsed along a diagonal, its two opposite nodes merged
  (valences ``v + w - 2``) and the two other nodes losing an edge: a quad with two opposite
  3-valent nodes leaves one regular node;
- **triangle strip**: two triangles joined by a strip of up to :data:`STRIP_QUADS` quads are
  replaced by quads: the strip's union (a polygon of ``2k + 4`` sides) re-divided by
  diagonals, the best of its :func:`quadrangulations`.

An operation is taken when it lowers the number of irregular nodes (ties: the sum of squared
valence deviations), leaves no node under its least valence (3 inside; on the boundary enough
elements that none has a corner wider than :data:`MAX_CORNER`), and, after a few Jacobi sweeps
of the free nodes around it, every element there is at least the lower of its quality before
and :data:`KEEP_ABOVE` (a new element: the lower of the old elements' minimum and
:data:`KEEP_ABOVE`). Boundary nodes never move, are never removed and keep their order; the
result is conforming by construction (every operation replaces a union of elements by elements
with the same boundary). This is the classical clean-up of quad meshes (Canann, Muthukrishnan
and Phillips, "Topological improvement procedures for quadrilateral finite element meshes",
1998), greedily and with a quality guard. The fallback applies it to its coarse mesh
(:func:`clean_up_elements`), where each irregular coarse node is one irregular node of the
refined mesh; on an already refined mesh (:func:`clean_up`) the irregular nodes stand apart,
and single operations rarely lower their count.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from agents.geometry.loops import interior_angles

__all__ = ["clean_up", "clean_up_elements", "ideal_valence", "least_valence", "quadrangulations"]

#: an operation may lower the local minimum scaled Jacobian to this (never under the old minimum)
KEEP_ABOVE = 0.6
#: passes over the irregular nodes (each pass visits every irregular node once)
PASSES = 4


def ideal_valence(points: np.ndarray, loops: Sequence[np.ndarray], n: int) -> np.ndarray:
    """``(n,)`` ideal valence of every node: 4 inside, by the interior angle on the loops."""
    ideal = np.full(n, 4, dtype=np.int64)
    for lp in loops:
        ang = interior_angles(np.asarray(points)[lp])
        ideal[lp] = np.maximum(2, 1 + np.rint(ang / (math.pi / 2)).astype(np.int64))
    return ideal


def least_valence(points: np.ndarray, loops: Sequence[np.ndarray], n: int) -> np.ndarray:
    """``(n,)`` fewest edges a node may keep: 3 inside; on the loops one more than the
    elements needed for no element corner to exceed :data:`MAX_CORNER` there."""
    least = np.full(n, 3, dtype=np.int64)
    for lp in loops:
        ang = interior_angles(np.asarray(points)[lp])
        least[lp] = 1 + np.maximum(1, np.ceil(ang / MAX_CORNER - 1e-9)).astype(np.int64)
    return least


#: widest element corner an operation may leave at a boundary node (sin 150 deg = 0.5)
MAX_CORNER = math.radians(150.0)


def element_quality(
    P: np.ndarray, elems: Sequence[Sequence[int]], toward: dict | None = None, heads: np.ndarray | None = None
) -> np.ndarray:
    """Per element the smallest corner sine (the cross product of its two edges over their
    lengths): a quad's scaled Jacobian; a triangle's over that of an equilateral one (1 for
    equilateral). Negative when inverted.

    ``toward`` maps an edge ``(v, u)`` of a coarse element along the boundary to the first
    fine node ``w`` from ``v`` towards ``u``: the corner at ``v`` is then measured along
    ``v -> w``, as the refined element will have it; ``heads`` (optional) marks the nodes
    ``v`` that start a key of ``toward``."""
    if len(elems) <= SMALL:
        return np.array([_quality_one(P, e, toward, heads) for e in elems], dtype=float)
    out = np.full(len(elems), np.inf)
    for m, scale in ((4, 1.0), (3, math.sqrt(3) / 2)):
        idx = [k for k, e in enumerate(elems) if len(e) == m]
        if not idx:
            continue
        E = np.array([elems[k] for k in idx], dtype=np.int64)
        a, nxt, prv = E.ravel(), np.roll(E, -1, axis=1).ravel(), np.roll(E, 1, axis=1).ravel()
        if toward:
            at = range(len(a)) if heads is None else np.flatnonzero(heads[a]).tolist()
            for i in at:
                v = int(a[i])
                nxt[i] = toward.get((v, int(nxt[i])), nxt[i])
                prv[i] = toward.get((v, int(prv[i])), prv[i])
        e1, e2 = P[nxt] - P[a], P[prv] - P[a]
        cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        sine = cross / np.maximum(np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1), 1e-300)
        out[idx] = sine.reshape(-1, m).min(axis=1) / scale
    return out


#: element lists up to this long are judged one element at a time (numpy's overhead dominates)
SMALL = 64


def _quality_one(P: np.ndarray, e: Sequence[int], toward: dict | None, heads: np.ndarray | None) -> float:
    """:func:`element_quality` of one element, in plain floats (the same arithmetic)."""
    m = len(e)
    xy = P[e].tolist()
    best = math.inf
    for i in range(m):
        j, h = (i + 1) % m, i - 1
        (ax, ay), (nx, ny), (px, py) = xy[i], xy[j], xy[h]
        if toward and (heads is None or heads[e[i]]):
            v = e[i]
            w = toward.get((v, e[j]))
            if w is not None:
                nx, ny = P[w].tolist()
            w = toward.get((v, e[h]))
            if w is not None:
                px, py = P[w].tolist()
        e1x, e1y, e2x, e2y = nx - ax, ny - ay, px - ax, py - ay
        cross = e1x * e2y - e1y * e2x
        sine = cross / max(math.sqrt(e1x * e1x + e1y * e1y) * math.sqrt(e2x * e2x + e2y * e2y), 1e-300)
        if sine < best:
            best = sine
    return best / (1.0 if m == 4 else _TRIANGLE)


_TRIANGLE = math.sqrt(3) / 2


class _Mesh:
    """Mutable elements (quads, or triangles that no operation touches) with node -> element
    incidence; removed elements are ``None``."""

    def __init__(self, P: np.ndarray, elems, fixed: np.ndarray, ideal: np.ndarray, least: np.ndarray | None = None, toward: dict | None = None):
        self.P = np.array(P, dtype=float)
        self.quads: list[list[int] | None] = [list(map(int, q)) for q in elems]
        self.of: list[set[int]] = [set() for _ in range(len(P))]
        for k, q in enumerate(self.quads):
            for v in q:
                self.of[v].add(k)
        self.fixed = fixed
        self.ideal = ideal
        self.least = np.where(fixed, 2, 3) if least is None else least
        self.toward = toward
        self.heads = np.zeros(len(P), dtype=bool)
        if toward:
            self.heads[[v for v, _ in toward]] = True
        self.alive = np.ones(len(P), dtype=bool)
        self._nb: dict[int, frozenset[int]] = {}
        # every taken operation ticks the clock and stamps the nodes of the elements it
        # replaced and made; an attempt that failed at some time cannot succeed later unless a
        # node within its reach has been stamped since (:meth:`unchanged_since`)
        self.clock = 0
        self.stamp = [0] * len(P)
        self.failed: dict[tuple[str, int], int] = {}

    def unchanged_since(self, key: tuple[str, int], start, reach: int) -> bool:
        """Whether the attempt ``key`` failed before and no node within ``reach`` element
        steps of ``start`` has changed since (its outcome would be the same failure)."""
        when = self.failed.get(key)
        if when is None:
            return False
        seen, frontier = set(start), list(start)
        for _ in range(reach + 1):
            if any(self.stamp[v] > when for v in frontier):
                return False
            nxt = []
            for v in frontier:
                for k in self.of[v]:
                    for u in self.quads[k]:
                        if u not in seen:
                            seen.add(u)
                            nxt.append(u)
            frontier = nxt
        return True

    # -- topology ------------------------------------------------------------------------
    def nbrs(self, v: int) -> frozenset[int]:
        got = self._nb.get(v)
        if got is None:
            out = set()
            for k in self.of[v]:
                q = self.quads[k]
                i = q.index(v)
                out.add(q[(i + 1) % len(q)])
                out.add(q[i - 1])
            got = self._nb[v] = frozenset(out)
        return got

    def forget(self, nodes) -> None:
        """Drop the cached neighbours of ``nodes`` (their elements changed)."""
        for v in nodes:
            self._nb.pop(v, None)

    def val(self, v: int) -> int:
        return len(self.nbrs(v))

    def quad_from(self, k: int, v: int) -> list[int]:
        """Element ``k`` rotated to start at node ``v``."""
        q = self.quads[k]
        i = q.index(v)
        return q[i:] + q[:i]

    def edge_quads(self, a: int, b: int) -> list[int]:
        """The elements holding edge ``a-b``, the one with ``a -> b`` counter-clockwise first."""
        first, second = [], []
        for k in self.of[a] & self.of[b]:
            q = self.quad_from(k, a)
            if q[1] == b:
                first.append(k)
            elif q[-1] == b:
                second.append(k)
        return first + second

    # -- the energy ------------------------------------------------------------------------
    def cost(self, changes: dict[int, int]) -> tuple[int, int]:
        """(change of irregular count, change of squared deviation) for valence changes."""
        d_irr = d_sq = 0
        for v, dv in changes.items():
            if dv == 0:
                continue
            w = self.val(v)
            ideal = self.ideal[v]
            d_irr += int(w + dv != ideal) - int(w != ideal)
            d_sq += (w + dv - ideal) ** 2 - (w - ideal) ** 2
        return d_irr, d_sq

    def legal(self, changes: dict[int, int]) -> bool:
        """No node under its least valence (3 inside, by the angle on the boundary)."""
        return all(self.val(v) + dv >= self.least[v] for v, dv in changes.items() if dv < 0)

    # -- geometry guard ---------------------------------------------------------------------
    def local_quads(self, nodes) -> list[int]:
        ks = set()
        for v in nodes:
            ks |= self.of[v]
        return sorted(ks)

    def acceptable(self, elems, before: _Before, floor: float, moved: set[int]) -> bool:
        """Whether every element is at least the lower of :data:`KEEP_ABOVE` and its quality
        ``before`` or, for a new element, ``floor``. An element that was there before and has
        none of the ``moved`` nodes keeps its quality and passes."""
        if len(elems) > SMALL:
            q = element_quality(self.P, elems, self.toward, self.heads)
            need = np.array([min(before.quality(e) if tuple(e) in before else floor, KEEP_ABOVE) for e in elems])
            return bool(np.all(q >= need - 1e-12))
        # the new elements first: they fail most often, and the first failure decides
        for e in sorted(elems, key=lambda e: tuple(e) in before):
            if tuple(e) not in before:
                need = min(floor, KEEP_ABOVE)
            elif moved.isdisjoint(e):
                continue
            else:
                need = min(before.quality(e), KEEP_ABOVE)
            if not _quality_one(self.P, e, self.toward, self.heads) >= need - 1e-12:
                return False
        return True

    def relax(self, movable: list[int], before: _Before, floor: float, around):
        """Positions of ``movable`` (free nodes) after a few Jacobi sweeps to the mean of their
        neighbours, as ``(ids, positions)``; None where the elements at ``movable`` and
        ``around`` are then not :meth:`acceptable`."""
        ks = self.local_quads(set(movable) | set(around))
        elems = [self.quads[k] for k in ks]
        moved = set(movable)
        movable = np.asarray(movable, dtype=np.int64)
        nb = [np.fromiter(self.nbrs(int(v)), dtype=np.int64) for v in movable]
        flat = np.concatenate(nb)
        starts = np.cumsum([0] + [len(x) for x in nb[:-1]])
        counts = np.array([len(x) for x in nb], dtype=float)[:, None]
        old = self.P[movable].copy()
        for _ in range(RELAX_SWEEPS):
            self.P[movable] = np.add.reduceat(self.P[flat], starts, axis=0) / counts
        new = self.P[movable].copy()
        ok = self.acceptable(elems, before, floor, moved)
        self.P[movable] = old
        return (movable, new) if ok else None


class _Before:
    """The elements around an operation as they were before it: their node tuples, and their
    quality at the positions then, computed when asked."""

    def __init__(self, mesh: _Mesh, elems):
        self.mesh = mesh
        self.P = mesh.P.copy()
        self.tuples = set(map(tuple, elems))
        self._quality: dict[tuple, float] = {}

    def __contains__(self, key: tuple) -> bool:
        return key in self.tuples

    def quality(self, e) -> float:
        key = tuple(e)
        got = self._quality.get(key)
        if got is None:
            got = self._quality[key] = _quality_one(self.P, list(e), self.mesh.toward, self.mesh.heads)
        return got


#: Jacobi sweeps of the nodes around an operation before its quality is judged
RELAX_SWEEPS = 4


class _Undo:
    """Snapshot of the quads and positions an operation touches, to roll it back."""

    def __init__(self, mesh: _Mesh, ks, nodes):
        self.mesh = mesh
        self.quads = {k: mesh.quads[k] for k in ks}
        self.of = {v: set(mesh.of[v]) for v in nodes}
        self.pos = {v: mesh.P[v].copy() for v in nodes}
        self.alive = {v: mesh.alive[v] for v in nodes}

    def __call__(self):
        m = self.mesh
        for k, q in self.quads.items():
            m.quads[k] = q
        for v in self.of:
            m.of[v] = self.of[v]
            m.P[v] = self.pos[v]
            m.alive[v] = self.alive[v]


def _try(mesh: _Mesh, ks_before: list[int], nodes: set[int], apply, floor_keep: float) -> bool:
    """Apply a topological change, relax the free nodes around it, keep it if the guard holds."""
    ring = set()
    for v in nodes:
        ring |= mesh.nbrs(v)
    touched = nodes | ring
    around = mesh.local_quads(touched)
    undo = _Undo(mesh, around, touched)
    before = _Before(mesh, [mesh.quads[k] for k in around])
    old_min = min(before.quality(mesh.quads[k]) for k in ks_before)  # ks_before lies in around
    apply()
    mesh.forget(touched)
    live = [v for v in touched if mesh.alive[v]]
    movable = [v for v in live if not mesh.fixed[v]]
    floor = min(old_min, floor_keep)
    if movable:
        relaxed = mesh.relax(movable, before, floor, live)
    else:
        elems = [mesh.quads[k] for k in mesh.local_quads(live)]
        relaxed = () if mesh.acceptable(elems, before, floor, set()) else None  # nothing moved
    if relaxed is None:
        undo()
        mesh.forget(touched)
        return False
    if relaxed:
        ids, pos = relaxed
        mesh.P[ids] = pos
    mesh.clock += 1
    for v in set().union(*undo.quads.values(), *(mesh.quads[k] or () for k in around)):
        mesh.stamp[v] = mesh.clock
    return True


def _rotations(mesh: _Mesh, a: int, b: int):
    """The two rotations of edge ``a-b``: (valence changes, new quads, quads replaced)."""
    ks = mesh.edge_quads(a, b)
    if len(ks) != 2 or any(len(mesh.quads[k]) != 4 for k in ks):
        return []
    k1, k2 = ks
    _, _, c, d = mesh.quad_from(k1, a)
    _, _, e, f = mesh.quad_from(k2, b)
    if len({a, b, c, d, e, f}) != 6:
        return []
    out = []
    for (p, r), new in (((e, c), ([e, f, b, c], [c, d, a, e])), ((f, d), ([f, b, c, d], [d, a, e, f]))):
        if r in mesh.nbrs(p):
            continue
        out.append(({a: -1, b: -1, p: 1, r: 1}, new, (k1, k2)))
    return out


def _collapses(mesh: _Mesh, k: int):
    """The two diagonal collapses of quad ``k``: (valence changes, kept node, removed node, quad)."""
    q = mesh.quads[k]
    out = []
    if len(q) != 4:
        return out
    for i in (0, 1):
        a, b, c, d = q[i], q[i + 1], q[(i + 2) % 4], q[(i + 3) % 4]
        if mesh.fixed[a] and mesh.fixed[c]:
            continue
        if c in mesh.nbrs(a) or mesh.nbrs(a) & mesh.nbrs(c) != {b, d}:
            continue
        keep, gone = (a, c) if mesh.fixed[a] or not mesh.fixed[c] else (c, a)
        changes = {keep: mesh.val(gone) - 2, b: -1, d: -1}
        out.append((changes, keep, gone, k))
    return out


def _do_rotation(mesh: _Mesh, new, ks):
    """Replace the elements ``ks`` by the elements ``new`` (at most as many; the slots left
    over are emptied)."""

    def apply():
        for k in ks:
            for v in mesh.quads[k]:
                mesh.of[v].discard(k)
            mesh.quads[k] = None
        for k, q in zip(ks, new):
            mesh.quads[k] = list(q)
            for v in q:
                mesh.of[v].add(k)

    return apply


def _do_collapse(mesh: _Mesh, keep: int, gone: int, k: int):
    def apply():
        q = mesh.quads[k]
        for v in q:
            mesh.of[v].discard(k)
        mesh.quads[k] = None
        if not mesh.fixed[keep]:
            mesh.P[keep] = 0.5 * (mesh.P[keep] + mesh.P[gone])
        for j in list(mesh.of[gone]):
            mesh.quads[j] = [keep if v == gone else v for v in mesh.quads[j]]
            mesh.of[keep].add(j)
        mesh.of[gone] = set()
        mesh.alive[gone] = False

    return apply


def _do_doublet(mesh: _Mesh, n: int):
    k1, k2 = sorted(mesh.of[n])
    if len(mesh.quads[k1]) != 4 or len(mesh.quads[k2]) != 4:
        return None
    _, a, x, b = mesh.quad_from(k1, n)
    q2 = mesh.quad_from(k2, n)
    if q2[1] != b or q2[3] != a:
        return None
    y = q2[2]

    def apply():
        for k in (k1, k2):
            for v in mesh.quads[k]:
                mesh.of[v].discard(k)
        mesh.quads[k1], mesh.quads[k2] = [a, x, b, y], None
        for v in (a, x, b, y):
            mesh.of[v].add(k1)
        mesh.alive[n] = False

    return apply, (k1, k2), {a, x, b, y}


def _improve_at(mesh: _Mesh, v: int, floor_keep: float) -> bool:
    """Try the operations around node ``v``, best energy change first; True when one is taken."""
    if not mesh.alive[v] or mesh.unchanged_since(("v", v), (v,), NODE_REACH):
        return False
    if _improve_at_once(mesh, v, floor_keep):
        return True
    mesh.failed[("v", v)] = mesh.clock
    return False


#: element steps from a node within which an attempt at it reads the mesh
NODE_REACH = 5


def _improve_at_once(mesh: _Mesh, v: int, floor_keep: float) -> bool:
    """:func:`_improve_at` without the memory of failures."""
    if not mesh.fixed[v] and mesh.val(v) == 2:
        got = _do_doublet(mesh, v)
        if got is not None:
            apply, ks, nodes = got
            return _try(mesh, list(ks), nodes, apply, floor_keep)
    cands = []
    for k in mesh.of[v]:
        for changes, keep, gone, kk in _collapses(mesh, k):
            if mesh.legal(changes):
                cands.append((mesh.cost(changes), "c", (keep, gone, kk)))
        q = mesh.quads[k]
        i, m = q.index(v), len(q)
        for a, b in ((q[i], q[(i + 1) % m]), (q[(i + 1) % m], q[(i + 2) % m])):
            for changes, new, ks in _rotations(mesh, a, b):
                if mesh.legal(changes):
                    cands.append((mesh.cost(changes), "r", (new, ks)))
    cands.sort(key=lambda c: c[0])
    seen = set()
    for cost, kind, args in cands:
        if cost >= (0, 0):
            break
        key = (kind, repr(args))
        if key in seen:
            continue
        seen.add(key)
        if kind == "c":
            keep, gone, kk = args
            nodes = set(mesh.quads[kk])
            if _try(mesh, sorted(mesh.local_quads(nodes)), nodes, _do_collapse(mesh, keep, gone, kk), floor_keep):
                return True
        else:
            new, ks = args
            nodes = set(mesh.quads[ks[0]]) | set(mesh.quads[ks[1]])
            if _try(mesh, list(ks), nodes, _do_rotation(mesh, new, ks), floor_keep):
                return True
    return False


def quadrangulations(n: int) -> list[list[tuple[int, int, int, int]]]:
    """Every division of a convex ``n``-gon (``n`` even, vertices ``0..n-1``) into quads by
    diagonals, as lists of counter-clockwise vertex quadruples (3 for a hexagon, 12 for an
    octagon, 55 for a decagon)."""
    return [list(q) for q in _shared_quadrangulations(n)]


_DIVISIONS: dict[int, tuple] = {}


def _shared_quadrangulations(n: int) -> tuple:
    """:func:`quadrangulations`, memoised by the vertex count, as shared tuples."""
    if n not in _DIVISIONS:
        _DIVISIONS[n] = tuple(_quadrangulate(tuple(range(n))))
    return _DIVISIONS[n]


def _quadrangulate(V: tuple[int, ...]) -> list[tuple]:
    if len(V) == 2:
        return [()]
    if len(V) == 4:
        return [((V[0], V[1], V[2], V[3]),)]
    out = []
    n = len(V)
    # the quad on edge V0-V1 is (V0, V1, Vi, Vj); the pieces between must have even counts
    for i in range(2, n - 1):
        for j in range(i + 1, n):
            a, b, c = V[1 : i + 1], V[i : j + 1], V[j:] + V[:1]
            if len(a) % 2 or len(b) % 2 or len(c) % 2:
                continue
            for qa in _divisions_of(a):
                for qb in _divisions_of(b):
                    for qc in _divisions_of(c):
                        out.append(((V[0], V[1], V[i], V[j]),) + qa + qb + qc)
    return out


_QMEMO: dict[tuple, list] = {}


def _divisions_of(V: tuple) -> list:
    """The divisions of polygon ``V``: those of ``range(len(V))``, memoised by the vertex
    count, relabelled."""
    n = len(V)
    if n not in _QMEMO:
        _QMEMO[n] = _quadrangulate(tuple(range(n))) if n > 4 else (
            [()] if n == 2 else [((0, 1, 2, 3),)]
        )
    return [tuple(tuple(V[i] for i in q) for q in div) for div in _QMEMO[n]]


#: most quads a triangle-to-triangle strip passes through (its union has 2k + 4 sides)
STRIP_QUADS = 3
#: element steps from a triangle's nodes within which a strip attempt reads the mesh (the
#: strip and the other triangle, then the guard's rings around them)
TRIANGLE_REACH = STRIP_QUADS + 5


def _strips(mesh: _Mesh, t: int, depth: int) -> list[list[int]]:
    """Dual paths of elements from triangle ``t`` through at most ``depth`` quads to another
    triangle, shortest first (each element entered once)."""
    parent = {t: -1}
    frontier, found = [t], []
    for _ in range(depth + 1):
        nxt = []
        for k in frontier:
            q = mesh.quads[k]
            for i in range(len(q)):
                for k2 in mesh.edge_quads(q[i], q[(i + 1) % len(q)]):
                    if k2 == k or k2 in parent:
                        continue
                    parent[k2] = k
                    if len(mesh.quads[k2]) == 3:
                        path = [k2]
                        while parent[path[-1]] >= 0:
                            path.append(parent[path[-1]])
                        found.append(path[::-1])
                    else:
                        nxt.append(k2)
        frontier = nxt
        if not frontier:
            break
    return found


def _union_polygon(mesh: _Mesh, path: list[int]) -> list[int] | None:
    """Counter-clockwise boundary of the union of the elements of ``path`` (each sharing an
    edge with the next), or None where it is not a simple polygon."""
    poly = list(mesh.quads[path[0]])
    for k in path[1:]:
        q = mesh.quads[k]
        m = len(poly)
        for i in range(m):
            a, b = poly[i], poly[(i + 1) % m]
            if b in q and a in q and q[(q.index(b) + 1) % len(q)] == a:
                r = mesh.quad_from(k, a)  # a, ..., b counter-clockwise around the element
                poly = poly[: i + 1] + r[1:-1] + poly[i + 1 :]
                break
        else:
            return None
    return poly if len(set(poly)) == len(poly) else None


def _strip_options(mesh: _Mesh, path: list[int]):
    """The re-quadrangulations of a strip's union: (cost, new quads) where legal."""
    poly = _union_polygon(mesh, path)
    if poly is None or len(poly) % 2:
        return []
    old = {}
    for k1, k2 in zip(path, path[1:]):
        shared = set(mesh.quads[k1]) & set(mesh.quads[k2])
        for v in shared:
            old[v] = old.get(v, 0) + 1
    outside = {v: mesh.nbrs(v) for v in poly}
    n = len(poly)
    n_tri = sum(len(mesh.quads[k]) == 3 for k in path)
    out = []
    for div, diagonals in zip(_shared_quadrangulations(n), _shared_diagonals(n)):
        deg = [0] * n
        for a, b in diagonals:
            va, vb = poly[a], poly[b]
            if vb in outside[va] and not _is_old_edge(mesh, path, va, vb):
                break
            deg[a] += 1
            deg[b] += 1
        else:
            changes = {v: deg[i] - old.get(v, 0) for i, v in enumerate(poly)}
            if not mesh.legal(changes):
                continue
            d_irr, d_sq = mesh.cost(changes)
            out.append(((d_irr - n_tri, d_sq - n_tri), [[poly[i] for i in quad] for quad in div]))
    return out


_DIAGONALS: dict[int, tuple] = {}


def _shared_diagonals(n: int) -> tuple:
    """Per division of :func:`_shared_quadrangulations` its diagonals ``(a, b)``, ``a < b``
    (the edges that are not sides of the polygon)."""
    if n not in _DIAGONALS:
        _DIAGONALS[n] = tuple(
            tuple(sorted({(min(q[i], q[(i + 1) % 4]), max(q[i], q[(i + 1) % 4])) for q in div for i in range(4)
                          if (q[(i + 1) % 4] - q[i]) % n not in (1, n - 1)}))
            for div in _shared_quadrangulations(n)
        )
    return _DIAGONALS[n]


def _is_old_edge(mesh: _Mesh, path: list[int], a: int, b: int) -> bool:
    """Whether ``a-b`` is an edge shared by two elements of ``path`` (it may be reused)."""
    ks = mesh.edge_quads(a, b)
    return len(ks) == 2 and all(k in path for k in ks)


def _merge_triangles(mesh: _Mesh, t: int, floor_keep: float) -> bool:
    """Remove triangle ``t`` and another one by re-quadrangulating a strip between them."""
    key = ("t", t)
    if mesh.unchanged_since(key, mesh.quads[t], TRIANGLE_REACH):
        return False
    if _merge_triangles_once(mesh, t, floor_keep):
        return True
    mesh.failed[key] = mesh.clock
    return False


def _merge_triangles_once(mesh: _Mesh, t: int, floor_keep: float) -> bool:
    """:func:`_merge_triangles` without the memory of failures."""
    cands = []
    for path in _strips(mesh, t, STRIP_QUADS):
        for cost, new in _strip_options(mesh, path):
            if cost < (0, 0):
                cands.append((cost, len(path), new, path))
    cands.sort(key=lambda c: (c[0], c[1]))
    for _, _, new, path in cands[:8]:
        nodes = set().union(*(set(mesh.quads[k]) for k in path))
        if _try(mesh, list(path), nodes, _do_rotation(mesh, new, path), floor_keep):
            return True
    return False


def clean_up_elements(
    points: np.ndarray,
    elems: Sequence[Sequence[int]],
    fixed: np.ndarray,
    ideal: np.ndarray,
    least: np.ndarray | None = None,
    toward: dict | None = None,
) -> tuple[np.ndarray, list[list[int]], np.ndarray]:
    """The clean-up on a mesh of quads and triangles (the triangles are kept as they are and
    only bound the operations): ``(points, elements, alive)`` where ``alive`` marks the nodes
    still used; removed nodes keep their rows, so ids do not change."""
    mesh = _Mesh(np.asarray(points, dtype=float), elems, np.asarray(fixed, dtype=bool), np.asarray(ideal), least, toward)
    for _ in range(PASSES):
        todo = [v for v in range(len(mesh.P)) if mesh.alive[v] and mesh.of[v] and mesh.val(v) != mesh.ideal[v]]
        changed = False
        for v in todo:
            changed |= _improve_at(mesh, v, KEEP_ABOVE)
        for t in range(len(mesh.quads)):
            if mesh.quads[t] is not None and len(mesh.quads[t]) == 3:
                changed |= _merge_triangles(mesh, t, KEEP_ABOVE)
        if not changed:
            break
    return mesh.P, [q for q in mesh.quads if q is not None], mesh.alive


def clean_up(
    points: np.ndarray, quads: np.ndarray, n_fixed: int, loops: Sequence[np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """The quad mesh with fewer irregular nodes (see the module docstring).

    Args:
        points: ``(n, 2)`` node coordinates; the first ``n_fixed`` are the boundary nodes.
        quads: ``(m, 4)`` counter-clockwise quads.
        n_fixed: number of boundary nodes (kept, in place and in order).
        loops: the boundary loops as index arrays into the first ``n_fixed`` points (for the
            boundary nodes' ideal valence).

    Returns:
        ``(points, quads)``: the first ``n_fixed`` rows unchanged, the removed nodes dropped.
    """
    P = np.asarray(points, dtype=float)
    Q = np.asarray(quads, dtype=np.int64)
    if len(Q) == 0:
        return P.copy(), Q.copy()
    fixed = np.zeros(len(P), dtype=bool)
    fixed[:n_fixed] = True
    P2, elems, alive = clean_up_elements(
        P, Q, fixed, ideal_valence(P, loops, len(P)), least_valence(P, loops, len(P))
    )
    alive[:n_fixed] = True
    new_id = np.cumsum(alive) - 1
    return P2[alive], new_id[np.array(elems, dtype=np.int64)]
