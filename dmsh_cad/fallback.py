"""The fallback mesher: an all-quad mesh of any planar region with an even boundary node total.

The method (a coarse mesh at twice the size, refined by templates):

1. Every loop is split into *coarse edges* of two fine boundary edges (three for one edge of a
   loop with an odd node count), with the coarse vertices placed on the sharpest corners.
   Loops of fewer than six nodes first get a ring of 1-to-3 transition quads so the ring's
   inner loop has three times as many nodes.
2. The coarse region is triangulated (constrained Delaunay, refined to a size field grown from
   the boundary spacing) and pairs of triangles are merged into good quads, greedily and then
   along augmenting paths; the coarse mesh is then cleaned up topologically
   (:mod:`dmsh_cad.cleanup`: every coarse node of valence other than 4 and every triangle left
   becomes an irregular node once refined). (Or, in the optional *nested* variant, meshed
   all-quad by this same mesher one level down.)
3. Each coarse edge gets a segment count: 2, or 3 along dual paths that pair the odd boundary
   edges, so that every coarse element has an even fine node total. The paths are shortest
   paths in which a turn inside a quad costs extra, since a quad whose odd edges are adjacent
   has no structured patch and is split into two triangles.
4. Every coarse element is refined by a template: a quad into an ``n x m`` structured patch, a
   triangle into three structured patches around its centre. Nodes on a coarse edge are
   created once and shared by both sides, so the result is conforming by construction.
5. The interior is untangled and smoothed with the boundary nodes fixed.

The given boundary nodes are kept exactly; nothing else is assumed of the region.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np
import shapely

from agents.geometry.cdt import triangulate_region
from agents.geometry.loops import interior_angles
from agents.geometry.quality import scaled_jacobian
from agents.geometry.smoothing import smooth

from .cleanup import clean_up_elements, ideal_valence, least_valence
from .errors import MeshingError
from .repair import repair_patches

__all__ = ["mesh_region"]


# ------------------------------------------------------------------------------------------
# step 1: transition rings for tiny loops and the coarse partition of each loop
# ------------------------------------------------------------------------------------------
def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _ring_1to3(
    pts: list, loop: np.ndarray, region: shapely.Polygon, quads: list, taken: list
) -> np.ndarray:
    """Add a ring of 1-to-3 transition quads inside ``loop``; return the ring's inner loop.

    ``taken`` holds the polygons of rings already built (the new ring must stay clear of them);
    the new ring's polygon is appended to it.
    """
    P = np.array([pts[i] for i in loop])
    n = len(loop)
    nxt = np.roll(P, -1, axis=0)
    prv = np.roll(P, 1, axis=0)
    t1 = (nxt - P) / np.linalg.norm(nxt - P, axis=1)[:, None]
    t0 = (P - prv) / np.linalg.norm(P - prv, axis=1)[:, None]
    # the region is on the left of every loop (outer CCW, holes CW)
    n0 = np.column_stack([-t0[:, 1], t0[:, 0]])
    n1 = np.column_stack([-t1[:, 1], t1[:, 0]])
    bis = n0 + n1
    bis /= np.maximum(np.linalg.norm(bis, axis=1), 1e-12)[:, None]
    half = 0.5 * (np.pi - np.arccos(np.clip((n0 * n1).sum(1), -1, 1)))
    lmin = np.minimum(np.linalg.norm(nxt - P, axis=1), np.linalg.norm(P - prv, axis=1))
    d = 0.3 * lmin / np.maximum(np.sin(np.maximum(half, 0.2)), 0.2)
    # leave room for the rings of the other loops: at most a third of the clearance to them
    others = [shapely.LinearRing(r.coords) for r in [region.exterior, *region.interiors]]
    own = shapely.LinearRing(P)
    others = [o for o in others if not o.equals(own)]
    if others:
        clear = shapely.distance(shapely.points(P), shapely.union_all(others))
        d = np.minimum(d, clear / 3.0)
    shapely.prepare(region)
    for _ in range(30):
        W = P + d[:, None] * bis
        ring_ok = np.all(_cross(nxt - P, W - P) > 0) and np.all(_cross(np.roll(W, -1, axis=0) - W, P - W) < 0)
        band = shapely.Polygon(np.vstack([P, P[:1]]), [np.vstack([W, W[:1]])]).buffer(0)
        if (
            ring_ok
            and shapely.LinearRing(W).is_simple
            and region.contains(shapely.LineString(np.vstack([W, W[:1]])))
            and not any(band.intersects(t) for t in taken)
        ):
            taken.append(band)
            break
        d *= 0.6
    else:
        raise MeshingError("could not fit a transition ring inside a small loop")
    base = len(pts)
    pts.extend(W)
    w = np.arange(base, base + n)
    new_loop = []
    for i in range(n):
        j = (i + 1) % n
        A, B, D, C = P[i], P[j], W[i], W[j]
        e = [D + (C - D) * k / 3.0 for k in (1, 2)]
        f = [0.5 * (A + (B - A) * k / 3.0) + 0.5 * e[k - 1] for k in (1, 2)]
        ids = list(range(len(pts), len(pts) + 4))
        pts.extend([e[0], e[1], f[0], f[1]])
        e1, e2, f1, f2 = ids
        a, b, dd, c = loop[i], loop[j], w[i], w[j]
        quads.extend([[a, b, f2, f1], [a, f1, e1, dd], [f1, f2, e2, e1], [f2, b, c, e2]])
        new_loop.extend([dd, e1, e2])
    return np.array(new_loop, dtype=np.int64)


def _partition(
    loop_pts: np.ndarray,
    penalty: float = 0.4,
    bonus: np.ndarray | None = None,
    parity: int | None = None,
) -> list[tuple[int, int]] | None:
    """Split a closed loop of n >= 6 nodes into coarse edges ``(start, count)``, count 2 or 3.

    Coarse vertices should sit on corners: a dynamic programme maximises the total
    ``(theta - pi)**2`` of the coarse vertices minus ``penalty`` per 3-edge (each one costs a
    parity path through the interior). The number of 3-edges has the parity of n. ``parity``
    (0 or 1), where given, fixes the parity of the number of coarse edges (None where no such
    split exists).
    """
    n = len(loop_pts)
    score = _corner_score(loop_pts, bonus)
    best_total, best_segs = -np.inf, None
    # the sharpest corner is a coarse vertex, and so, one way or the other, is a neighbour
    s0 = int(np.argmax(score))
    for start in (s0, (s0 + 1) % n):
        sc = np.roll(score, -start)
        dp = np.full((n + 1, 2), -np.inf)  # dp[i, p]: best split of nodes 0..i into p (mod 2) edges
        back = np.zeros((n + 1, 2), dtype=np.int64)
        dp[0, 0] = 0.0
        for i in range(2, n + 1):
            gain = sc[i % n]
            for step, cost in ((2, 0.0), (3, penalty)):
                if i - step < 0:
                    continue
                for p in (0, 1):
                    v = dp[i - step, 1 - p] - cost + gain
                    if v > dp[i, p]:
                        dp[i, p], back[i, p] = v, step
        ends = (0, 1) if parity is None else (parity,)
        p_end = max(ends, key=lambda p: dp[n, p])
        if dp[n, p_end] > best_total:
            segs, i, p = [], n, p_end
            while i > 0:
                step = int(back[i, p])
                segs.append(((start + i - step) % n, step))
                i, p = i - step, 1 - p
            best_total, best_segs = dp[n, p_end], segs[::-1]
    if best_segs is None:
        return None
    if len(best_segs) < 3:  # a coarse loop needs three vertices: plain alternation
        if parity is not None:
            return None
        best_segs = [(0, 3)] * (n % 2) + [((3 * (n % 2) + 2 * k) % n, 2) for k in range(n // 2 - n % 2)]
    return best_segs


def _corner_score(loop_pts: np.ndarray, bonus: np.ndarray | None = None) -> np.ndarray:
    """How much each node wants to be a coarse vertex: ``(theta - pi)**2`` plus ``bonus``."""
    score = (interior_angles(loop_pts) - np.pi) ** 2
    return score if bonus is None else score + bonus


def _segs_score(loop_pts: np.ndarray, segs, bonus: np.ndarray, penalty: float = 0.4) -> float:
    """The objective :func:`_partition` maximises, for the split ``segs``."""
    score = _corner_score(loop_pts, bonus)
    return float(sum(score[s] for s, _ in segs) - penalty * sum(c == 3 for _, c in segs))


def _even_coarse_total(P: np.ndarray, work, segs_all, bonus):
    """Make the total number of coarse edges even (a nested coarse mesh needs it) by
    re-splitting the one loop where that costs least; raise where no loop can."""
    if sum(len(sg) for sg in segs_all) % 2 == 0:
        return segs_all
    best, best_loss = None, np.inf
    for li, (lp, sg, b) in enumerate(zip(work, segs_all, bonus)):
        alt = _partition(P[lp], bonus=b, parity=1 - len(sg) % 2)
        if alt is None:
            continue
        loss = _segs_score(P[lp], sg, b) - _segs_score(P[lp], alt, b)
        if loss < best_loss:
            best, best_loss = (li, alt), loss
    if best is None:
        raise MeshingError("no coarse split with an even total")
    out = list(segs_all)
    out[best[0]] = best[1]
    return out

def _bad_chords(P: np.ndarray, work, segs_all) -> list[tuple[int, int, int]]:
    """Coarse boundary edges ``(loop, start, count)`` whose chord meets another chord (other
    than at a shared end) or a fine boundary edge of another stretch."""
    chords, meta, ends = [], [], []
    for li, (lp, segs) in enumerate(zip(work, segs_all)):
        for start, c in segs:
            a, b = int(lp[start]), int(lp[(start + c) % len(lp)])
            chords.append((P[a], P[b]))
            meta.append((li, start, c))
            ends.append({a, b})
    fine, fine_owner = [], []
    for k, (li, start, c) in enumerate(meta):
        lp = work[li]
        for j in range(c):
            fine.append((P[lp[(start + j) % len(lp)]], P[lp[(start + j + 1) % len(lp)]]))
            fine_owner.append(k)
    cg = shapely.linestrings(np.array(chords))
    fg = shapely.linestrings(np.array(fine))
    fine_owner = np.array(fine_owner)
    bad = set()
    i, j = shapely.STRtree(cg).query(cg, predicate="intersects")
    for a, b in zip(i, j):
        if a < b:
            shared = ends[a] & ends[b]
            if not shared or not shapely.intersection(cg[a], cg[b]).equals(
                shapely.Point(P[next(iter(shared))])
            ):
                bad.update((a, b))
    i, j = shapely.STRtree(fg).query(cg, predicate="intersects")
    for a, f in zip(i, j):
        owner = fine_owner[f]
        if owner == a:
            continue
        # touching at a coarse vertex both share is fine; anything more is a crossing
        inter = shapely.intersection(cg[a], fg[f])
        shared = ends[a] & ends[owner]
        if inter.geom_type == "Point" and any(inter.equals(shapely.Point(P[v])) for v in shared):
            continue
        bad.add(a)
    return [meta[k] for k in sorted(bad)]


# ------------------------------------------------------------------------------------------
# step 2: recombination of triangles into quads
# ------------------------------------------------------------------------------------------
def _recombine(
    P: np.ndarray,
    tris: np.ndarray,
    fixed_edges: set,
    min_quality: float,
    augment: bool = True,
    least: np.ndarray | None = None,
):
    """Merge adjacent triangle pairs into convex quads: greedily, the best quality first, then
    (``augment``) along augmenting paths (:func:`_augment`) so that few triangles are left over
    (each left over triangle becomes a 3-valent node once refined). With ``least`` (the least
    valence of each node, :func:`dmsh_cad.cleanup.least_valence`), a pair is not merged where
    that leaves a node fewer elements than ``least - 1``: a refined element's corner at a
    boundary node spans the fine angle there, wider than the coarse one."""
    n_at = np.bincount(np.asarray(tris).ravel(), minlength=len(P))
    owner: dict[tuple[int, int], int] = {}
    for k, t in enumerate(tris):
        for i in range(3):
            owner[(t[i], t[(i + 1) % 3])] = k
    cands = []
    for (a, b), k in owner.items():
        if a > b or (a, b) in fixed_edges:
            continue
        if least is not None and (n_at[a] < least[a] or n_at[b] < least[b]):
            continue  # one element fewer at a or b would be too few
        k2 = owner.get((b, a))
        if k2 is None:
            continue
        t1, t2 = tris[k], tris[k2]
        c = [x for x in t1 if x != a and x != b][0]
        d = [x for x in t2 if x != a and x != b][0]
        # t1 = (a, b, c) ccw; t2 = (b, a, d) ccw  -> quad (a, d, b, c)
        q = np.array([a, d, b, c])
        sj = scaled_jacobian(P, q[None])[0]
        if sj >= min_quality:
            cands.append((-sj, k, k2, tuple(q)))
    cands.sort()
    mate = np.full(len(tris), -1, dtype=np.int64)
    pair_quad: dict[tuple[int, int], tuple] = {}
    nbrs: list[list[int]] = [[] for _ in tris]
    for _, k, k2, q in cands:
        pair_quad[(k, k2)] = pair_quad[(k2, k)] = q
        nbrs[k].append(k2)
        nbrs[k2].append(k)
        if mate[k] < 0 and mate[k2] < 0:
            mate[k], mate[k2] = k2, k
    if augment and AUGMENT_DEPTH:
        _augment(mate, nbrs, AUGMENT_DEPTH)
    quads = [list(pair_quad[(k, int(mate[k]))]) for k in range(len(tris)) if k < mate[k]]
    return quads, [list(t) for k, t in enumerate(tris) if mate[k] < 0]


#: longest alternating path (in matched pairs passed through) searched from a left-over triangle
AUGMENT_DEPTH = 8


def _augment(mate: np.ndarray, nbrs: list[list[int]], depth: int) -> None:
    """Grow the matching ``mate`` (triangle -> partner or -1) in place along augmenting paths:
    from a free triangle through matched pairs to another free triangle, every pair rematched
    one step along. Breadth first, each triangle entered once per search (blossoms are not
    handled, so some paths are missed), at most ``depth`` matched pairs long."""
    for root in range(len(mate)):
        if mate[root] >= 0:
            continue
        parent = {root: -1}
        frontier, found = [root], -1
        for _ in range(depth + 1):
            nxt = []
            for u in frontier:
                for t in nbrs[u]:
                    if t in parent:
                        continue
                    parent[t] = u
                    if mate[t] < 0:
                        found = t
                        break
                    m = int(mate[t])
                    if m in parent:
                        continue
                    parent[m] = t
                    nxt.append(m)
                if found >= 0:
                    break
            if found >= 0 or not nxt:
                break
            frontier = nxt
        if found < 0:
            continue
        t = found
        while t >= 0:  # rematch: t with its parent u, then u's old mate's chain further back
            u = parent[t]
            prev = parent[u]
            mate[t], mate[u] = u, t
            t = prev


# ------------------------------------------------------------------------------------------
# step 3: parity paths
# ------------------------------------------------------------------------------------------
def _ekey(a: int, b: int) -> tuple[int, int]:
    return (a, b) if a < b else (b, a)


def _fix_parity(elems: list[list[int]], count: dict, P: np.ndarray, turn: float = 2.0) -> None:
    """Toggle interior edge counts 2 <-> 3 along dual paths that pair the odd elements.

    A path is a shortest one (centroid distances, quads 1.5x triangles) in which leaving a quad
    unbalanced (opposite sides unequal: it then has to be split into two triangles) costs
    ``turn`` times the step more: paths go straight through quads where they can.
    """
    edge_elems: dict[tuple[int, int], list[int]] = {}
    for k, e in enumerate(elems):
        for i in range(len(e)):
            edge_elems.setdefault(_ekey(e[i], e[(i + 1) % len(e)]), []).append(k)

    elem_keys = [[_ekey(e[i], e[(i + 1) % len(e)]) for i in range(len(e))] for e in elems]
    keys = elem_keys.__getitem__

    def odd(k):
        return sum(count[key] for key in keys(k)) % 2 == 1

    def bent(k, toggled):
        """Would quad k be unbalanced with the counts of ``toggled`` edges flipped?"""
        if len(elems[k]) != 4:
            return False
        c = [5 - count[key] if key in toggled else count[key] for key in keys(k)]
        return c[0] != c[2] or c[1] != c[3]

    cent = [tuple(c) for c in np.array([P[e].mean(axis=0) for e in elems]).tolist()]
    todo = {k for k in range(len(elems)) if odd(k)}
    while todo:
        src = todo.pop()
        # states: (element, the edge the path entered it by; None at the source)
        start = (src, None)
        dist = {start: 0.0}
        prev: dict = {}
        heap = [(0.0, 0, start)]
        tick = 1
        found = None
        while heap:
            dk, _, state = heapq.heappop(heap)
            if state[0] == "end":
                found = state
                break
            if dk > dist.get(state, np.inf):
                continue
            k, ein = state
            if k in todo and ein is not None:
                # end the path here, paying for leaving the target unbalanced
                end = ("end", k)
                nd = dk + (turn if bent(k, {ein}) else 0.0)
                if nd < dist.get(end, np.inf):
                    dist[end], prev[end] = nd, state
                    heapq.heappush(heap, (nd, tick, end))
                    tick += 1
            for key in keys(k):
                if key == ein:
                    continue
                for k2 in edge_elems[key]:
                    if k2 == k:
                        continue
                    step = math.dist(cent[k2], cent[k]) * (1.0 if len(elems[k2]) == 3 else 1.5)
                    toggled = {key} if ein is None else {key, ein}
                    nd = dk + step * (1.0 + (turn if bent(k, toggled) else 0.0))
                    nxt = (k2, key)
                    if nd < dist.get(nxt, np.inf):
                        dist[nxt], prev[nxt] = nd, state
                        heapq.heappush(heap, (nd, tick, nxt))
                        tick += 1
        if found is None:
            raise MeshingError("parity defect with no partner: a loop with an odd node count is isolated")
        todo.discard(found[1])
        state = prev[found]
        while state[1] is not None:
            count[state[1]] = 5 - count[state[1]]  # 2 <-> 3
            state = prev[state]


def _split_bent_quads(elems: list[list[int]], count: dict) -> list[list[int]]:
    """Split quads whose odd edges are adjacent (no structured patch fits them)."""
    out = []
    for e in elems:
        if len(e) == 4:
            c = [count[_ekey(e[i], e[(i + 1) % 4])] for i in range(4)]
            if c[0] != c[2] or c[1] != c[3]:
                # odd edges i and i+1 adjacent at corner e[i+1]; cut the opposite diagonal
                i = next(i for i in range(4) if c[i] % 2 and c[(i + 1) % 4] % 2)
                a, b, cc, d = (e[(i + j) % 4] for j in range(4))  # odd edges a-b, b-cc
                count[_ekey(a, cc)] = 2
                out.extend([[a, b, cc], [a, cc, d]])
                continue
        out.append(e)
    return out


# ------------------------------------------------------------------------------------------
# step 4: templates
# ------------------------------------------------------------------------------------------
class _Builder:
    def __init__(self, pts: list, edge_nodes: dict, count: dict):
        self.pts = pts
        self.edge_nodes = edge_nodes  # (a,b) sorted -> fine ids from a to b
        self.count = count
        self.quads: list[list[int]] = []

    def side(self, a: int, b: int) -> list[int]:
        key = _ekey(a, b)
        ids = self.edge_nodes.get(key)
        if ids is None:
            n = self.count[key]
            pa, pb = self.pts[key[0]], self.pts[key[1]]
            ids = [key[0]]
            for k in range(1, n):
                ids.append(len(self.pts))
                self.pts.append(pa + (pb - pa) * k / n)
            ids.append(key[1])
            self.edge_nodes[key] = ids
        return ids if key[0] == a else ids[::-1]

    def line(self, a: int, b: int, n: int) -> list[int]:
        """A new private segment of n parts from node a to node b."""
        pa, pb = self.pts[a], self.pts[b]
        ids = [a]
        for k in range(1, n):
            ids.append(len(self.pts))
            self.pts.append(pa + (pb - pa) * k / n)
        return ids + [b]

    def patch(self, bottom, right, top, left) -> None:
        """Structured patch by transfinite interpolation.

        bottom: c0 -> c1 (nx+1 ids), right: c1 -> c2 (ny+1), top: c3 -> c2 (nx+1),
        left: c0 -> c3 (ny+1); corners counter-clockwise c0, c1, c2, c3.
        """
        nx, ny = len(bottom) - 1, len(right) - 1
        X = lambda i: self.pts[i]  # noqa: E731
        grid = np.empty((nx + 1, ny + 1), dtype=np.int64)
        grid[:, 0] = bottom
        grid[:, ny] = top
        grid[0, :] = left
        grid[nx, :] = right
        c0, c1, c2, c3 = X(bottom[0]), X(bottom[-1]), X(top[-1]), X(top[0])
        for i in range(1, nx):
            u = i / nx
            for j in range(1, ny):
                v = j / ny
                p = (
                    (1 - v) * X(bottom[i]) + v * X(top[i]) + (1 - u) * X(left[j]) + u * X(right[j])
                    - ((1 - u) * (1 - v) * c0 + u * (1 - v) * c1 + u * v * c2 + (1 - u) * v * c3)
                )
                grid[i, j] = len(self.pts)
                self.pts.append(p)
        for i in range(nx):
            for j in range(ny):
                self.quads.append([grid[i, j], grid[i + 1, j], grid[i + 1, j + 1], grid[i, j + 1]])

    def quad(self, e: list[int]) -> None:
        a, b, c, d = e
        self.patch(self.side(a, b), self.side(b, c), self.side(d, c), self.side(a, d))

    def triangle(self, e: list[int]) -> None:
        A, B, C = e
        nAB, nBC, nCA = (self.count[_ekey(x, y)] for x, y in ((A, B), (B, C), (C, A)))
        S = (nAB + nBC + nCA) // 2
        sAB, sBC, sCA = S - nAB, S - nBC, S - nCA
        if min(sAB, sBC, sCA) < 1:
            raise MeshingError(f"no template for a triangle with sides {nAB}, {nBC}, {nCA}")
        ab, bc, ca = self.side(A, B), self.side(B, C), self.side(C, A)
        O = len(self.pts)
        self.pts.append((self.pts[A] + self.pts[B] + self.pts[C]) / 3.0)
        pab, pbc, pca = ab[sCA], bc[sAB], ca[sBC]
        o_ab = self.line(pab, O, sAB)
        o_bc = self.line(pbc, O, sBC)
        o_ca = self.line(pca, O, sCA)
        # patch at A: corners A, pab, O, pca (and likewise at B and C)
        self.patch(ab[: sCA + 1], o_ab, o_ca, ca[::-1][: sAB + 1])
        self.patch(bc[: sAB + 1], o_bc, o_ab, ab[::-1][: sBC + 1])
        self.patch(ca[: sBC + 1], o_ca, o_bc, bc[::-1][: sCA + 1])


# ------------------------------------------------------------------------------------------
# the driver
# ------------------------------------------------------------------------------------------
def _size_field(C: np.ndarray, loops: Sequence[np.ndarray], grading: float = 0.25):
    """Target coarse edge length inside the region, from the coarse boundary spacing h_v.

    The inverse-distance-weighted mean of h_v (weights 1/d^2), so that every stretch of boundary
    is met by elements of its own size, capped by ``min_v(h_v + grading * |x - v|)`` so that a
    fine feature is not swamped by a coarse neighbour.
    """
    vs, hs = [], []
    for lp in loops:
        Q = C[lp]
        le = np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1)
        hs.append(0.5 * (le + np.roll(le, 1)))
        vs.append(Q)
    V = np.concatenate(vs)
    H = np.concatenate(hs)
    hmax = float(np.max(H)) * 1.5

    def size(x: np.ndarray) -> np.ndarray:
        out = np.empty(len(x))
        for s in range(0, len(x), 512):
            d = np.linalg.norm(x[s : s + 512, None, :] - V[None], axis=-1)
            w = 1.0 / np.maximum(d, 1e-12 * hmax) ** 2
            idw = (w * H[None]).sum(axis=1) / w.sum(axis=1)
            cap = (H[None] + 4 * grading * d).min(axis=1)
            out[s : s + 512] = np.minimum(np.minimum(idw, cap), hmax)
        return out

    return size


def mapped_grid(points: np.ndarray, loop: np.ndarray, corner_tol: float = np.deg2rad(35.0)):
    """A structured (transfinite) grid when the loop has four corners and opposite sides with
    equal node counts, as the faces of boxes and the sides of cylinders do; else None."""
    ang = interior_angles(points[loop])
    corners = np.flatnonzero(np.abs(ang - np.pi) > corner_tol)
    if len(corners) != 4 or np.any(ang[corners] > np.pi):
        return None
    n = len(loop)
    sides = [[int(loop[(corners[k] + j) % n]) for j in range(((corners[(k + 1) % 4] - corners[k]) % n) + 1)] for k in range(4)]
    c = [len(sd) - 1 for sd in sides]
    if c[0] != c[2] or c[1] != c[3]:
        return None
    b = _Builder([p for p in points], {}, {})
    b.patch(sides[0], sides[1], sides[2][::-1], sides[3][::-1])
    P, Q = np.array(b.pts), np.array(b.quads, dtype=np.int64)
    if scaled_jacobian(P, Q).min() <= 0.2:
        fixed = np.zeros(len(P), dtype=bool)
        fixed[: len(points)] = True
        P = smooth(P, Q, fixed)
        if scaled_jacobian(P, Q).min() <= 0.2:
            return None
    return P, Q


#: a loop needs this many nodes for the region to get a nested coarse level (its coarse loop
#: then has at least half as many, and needs no transition ring)
NEST_MIN_LOOP = 12
#: and the region this many boundary nodes in all
NEST_MIN_TOTAL = 48
#: a nested mesh whose minimum scaled Jacobian reaches this is taken as it is; below it the flat
#: mesh is made too and the one with the better minimum kept
NEST_ACCEPT = 0.6
#: ... unless the nested one's minimum is at least this share of the flat one's
NEST_KEEP = 0.85
#: a nested coarse mesh below this minimum is not refined (the fine one would be as poor)
NEST_COARSE_MIN = 0.25


#: the plain variant's quads under this scaled Jacobian are remeshed in patches (see
#: :func:`mesh_region`'s ``repair``)
REPAIR_BELOW = 0.5


def mesh_region(
    points: np.ndarray,
    loops: Sequence[np.ndarray],
    *,
    smooth_iterations: int = 12,
    nest: int = 0,
    cascade: bool = True,
    repair: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """All-quad mesh of a planar region whose boundary node total is even.

    Tries a short cascade of variants and returns the first whose minimum scaled Jacobian
    reaches 0.2, else the best valid one: the plain method (its coarse mesh cleaned up, where
    :data:`CLEAN_COARSE`); the plain method as it was without the clean-up (only where the
    cleaned one's minimum stays under the repair threshold; the higher minimum is kept);
    without recombination (all triangles refined); with a 1-to-3 transition ring inside every
    loop (which triples a boundary that is coarse for its shape); the ring without
    recombination.

    With ``nest`` > 0 a *nested* variant goes first where every loop has at least
    :data:`NEST_MIN_LOOP` nodes and the region :data:`NEST_MIN_TOTAL`: the coarse region is
    meshed all-quad by this function (``nest - 1`` levels further down, no cascade) instead of
    triangulated, and every coarse quad refined; irregular nodes are then about a quarter as
    dense. It is kept when its minimum reaches :data:`NEST_ACCEPT` or :data:`NEST_KEEP` times
    the plain variant's. Off by default: on the corpus parts' faces its minimum is often well
    below the plain one's (acute corners between long and short edges, holes of 12-16 nodes) and
    on curved faces its planar minimum does not foretell the 3D one (see the 2026-12-16 note).

    Args:
        points: ``(n, 2)`` float64 boundary node coordinates.
        loops: index arrays into ``points``: the outer loop counter-clockwise first, then the
            holes clockwise. Every loop is simple; the loops do not touch.
        smooth_iterations: smoothing sweeps after refinement.
        nest: levels of nested coarse meshes to try (0: none).
        cascade: try the variants after the first (False: the first or a MeshingError).
        repair: where the plain variant has quads under :data:`REPAIR_BELOW` (or 0.9 of what
            the corners allow), remesh the patches around them first
            (:func:`dmsh_cad.repair.repair_patches`, by this function without repair); the
            cascade goes on only where the minimum is still short.

    Returns:
        ``(points, quads)``: ``(n + k, 2)`` coordinates whose first n rows are the input nodes,
        unchanged, and ``(m, 4)`` int64 counter-clockwise quads.

    Raises:
        MeshingError: the node total is odd or no variant gave a valid mesh.
    """
    points = np.asarray(points, dtype=float)
    loops = [np.asarray(lp, dtype=np.int64) for lp in loops]
    if sum(len(lp) for lp in loops) % 2:
        raise MeshingError("the boundary node total is odd")
    if len(loops) == 1 and (direct := _single_loop(points, loops[0])) is not None:
        return direct
    cap = _corner_cap(points, loops)
    good_enough, repair_below = min(0.2, 0.8 * cap), min(REPAIR_BELOW, 0.9 * cap)
    unclean_below = min(UNCLEAN_BELOW, 0.9 * cap)
    best, best_q, errors, nested_q, flat_q = None, -np.inf, [], -np.inf, -np.inf
    first = "clean" if CLEAN_COARSE else "greedy"
    variants = [(False, first, 0)]
    if cascade:
        if first == "clean":
            variants.append((False, "greedy", 0))
        variants += [(False, None, 0), (True, first, 0), (True, None, 0)]
    sizes = [len(lp) for lp in loops]
    if nest > 0 and min(sizes) >= NEST_MIN_LOOP and sum(sizes) >= NEST_MIN_TOTAL:
        variants.insert(0, (False, "greedy", nest))
    for ring_all, recombine, level in variants:
        if ring_all and best_q > 0.05:
            break  # the rings help boundaries too coarse for their shape, not merely uneven ones
        if recombine == "greedy" and not level and first == "clean" and flat_q >= unclean_below:
            continue  # the cleaned coarse mesh is good: no need of the uncleaned one
        if recombine != "greedy" and not level and flat_q >= good_enough:
            break
        try:
            P, Q = _attempt(points, loops, ring_all, recombine, smooth_iterations, level)
        except MeshingError as exc:
            errors.append(str(exc))
            continue
        q = float(scaled_jacobian(P, Q).min())
        if repair and q < repair_below and not (level or ring_all) and recombine:
            P, Q, q = _repaired(points, P, Q, q, repair_below, smooth_iterations)
        if level:
            nested_q = q
        else:
            flat_q = max(flat_q, q)
        if not level and best is not None and nested_q >= NEST_KEEP * q:
            break  # the flat mesh is not enough better to give up the nested one's structure
        # the uncleaned mesh must beat the cleaned one by a margin (its structure is worth it),
        # unless the cleaned one is poor
        margin = UNCLEAN_MARGIN if recombine == "greedy" and not level and best_q >= good_enough else 0.0
        if q > best_q + margin:
            best, best_q = (P, Q), q
        if level and q >= NEST_ACCEPT:
            break  # nested and good: the flat mesh could only beat its minimum, at its structure's cost
    if best is None or best_q <= 0:
        raise MeshingError(
            "no variant gave a valid mesh" + (f" ({errors[-1]})" if errors else " (inverted quads)")
        )
    return best


#: node rings of the repair's patches, tried in turn while poor quads remain
REPAIR_RINGS = (2, 4, 6)


def _repaired(points, P, Q, q: float, target: float, smooth_iterations: int):
    """``(P, Q, min)`` of the mesh with the patches around its quads under ``target``
    remeshed, where that raises its minimum; else the mesh as it was."""

    def patch_mesher(p, lps):
        # the plain variant, with and without the coarse clean-up (whose structure matters
        # little on a small patch), the better minimum; not the rest of the cascade
        lps = [np.asarray(lp, dtype=np.int64) for lp in lps]
        if len(lps) == 1 and (direct := _single_loop(p, lps[0])) is not None:
            return direct
        best, best_q = None, -np.inf
        for recombine in ("clean", "greedy") if CLEAN_COARSE else ("greedy",):
            try:
                PP, PQ = _attempt(p, lps, False, recombine, smooth_iterations)
            except MeshingError:
                continue
            if (pq := float(scaled_jacobian(PP, PQ).min())) > best_q:
                best, best_q = (PP, PQ), pq
        if best is None:
            raise MeshingError("no variant meshed the patch")
        return best

    for rings in REPAIR_RINGS:  # wider patches where the narrow ones left poor quads
        RP, RQ = repair_patches(P, Q, len(points), target, patch_mesher, rings=rings)
        rq = float(scaled_jacobian(RP, RQ).min())
        if rq > q:
            P, Q, q = RP, RQ, rq
        if q >= target:
            break
    return P, Q, q


def _corner_cap(points: np.ndarray, loops) -> float:
    """The best minimum the corners allow: a convex corner of angle theta caps the quality of
    the quad covering it at sin(theta)."""
    ang = np.concatenate([interior_angles(points[lp]) for lp in loops])
    return float(np.sin(np.clip(ang, 1e-3, np.pi / 2)).min())


def _single_loop(points: np.ndarray, loop: np.ndarray):
    """A loop that needs no coarse level: one convex quad, a mapped grid or an O-grid (else None)."""
    if len(loop) == 4 and scaled_jacobian(points, loop[None])[0] > 0.3:
        return points.copy(), loop[None].copy()
    if (mapped := mapped_grid(points, loop)) is not None:
        return mapped
    from .templates import ogrid

    return ogrid(points, loop)


def _append_interior(pts: list, coarse_ids, CP: np.ndarray) -> np.ndarray:
    """Append the coarse mesh's interior nodes (``CP`` past its boundary) to ``pts``; return
    the fine id of every coarse node."""
    n_c = len(coarse_ids)
    fid = np.concatenate([np.array(coarse_ids), np.arange(len(pts), len(pts) + len(CP) - n_c)])
    pts.extend(CP[n_c:])
    return fid


def _coarse_elements(pts: list, work, C, cl_idx, coarse_ids, bnd_nodes: dict, recombine: str | None, nested: int, smooth_iterations: int) -> list[list[int]]:
    """The coarse mesh of the coarse region ``C`` / ``cl_idx`` (coarse vertex k is fine node
    ``coarse_ids[k]``) as elements in fine ids, its interior nodes appended to ``pts``: the
    triangulation (recombined into quads where ``recombine``), or with ``nested`` an all-quad
    mesh by :func:`mesh_region` one level down."""
    if nested:
        # the coarse level is itself an all-quad mesh of the coarse boundary (this mesher, one
        # level down): its irregular nodes are a quarter as dense once refined
        CP, CQ = mesh_region(C, cl_idx, smooth_iterations=smooth_iterations, nest=nested - 1, cascade=False)
        if scaled_jacobian(CP, CQ).min() < min(NEST_COARSE_MIN, 0.9 * _corner_cap(C, cl_idx)):
            raise MeshingError("the nested coarse mesh is poor")
        return [list(q) for q in _append_interior(pts, coarse_ids, CP)[CQ]]
    size = _size_field(C, cl_idx)
    P = np.array(pts)
    fine_region = shapely.Polygon(P[work[0]], [P[h] for h in work[1:]])
    fine_bnd = shapely.MultiLineString([np.vstack([P[lp], P[lp[:1]]]) for lp in work])
    shapely.prepare(fine_region)
    shapely.prepare(fine_bnd)

    def accept(p: np.ndarray) -> bool:
        h = float(size(p[None])[0])
        pt = shapely.Point(p)
        return bool(fine_region.contains(pt)) and fine_bnd.distance(pt) > 0.4 * h

    CP, tris = triangulate_region(C, cl_idx, size=size, accept=accept)
    n0 = len(pts)
    tris_f = _append_interior(pts, coarse_ids, CP)[tris]
    if not recombine:
        return [list(t) for t in tris_f]
    clean = recombine == "clean"
    P0 = np.array(pts)
    least = least_valence(P0, work, len(P0)) if clean else None
    cq, ct = _recombine(P0, tris_f, set(bnd_nodes), min_quality=0.55, augment=clean, least=least)
    if not clean:
        return cq + ct
    return _cleaned(P0, pts, cq + ct, n0, work, bnd_nodes, least)


#: topological clean-up of the recombined coarse mesh (:mod:`dmsh_cad.cleanup`)
CLEAN_COARSE = True
#: the mesh without the clean-up replaces the cleaned one only where its minimum is higher by
#: this much (or the cleaned one's minimum is under 0.2): the clean-up roughly thirds the
#: irregular nodes, worth a few hundredths of the minimum
UNCLEAN_MARGIN = 0.1
#: ... and is only tried where the cleaned one's minimum (repaired) is under this
UNCLEAN_BELOW = 0.4


def _cleaned(P0: np.ndarray, pts: list, elems: list[list[int]], n0: int, work, bnd_nodes: dict, least: np.ndarray) -> list[list[int]]:
    """The coarse elements after the topological clean-up (coarse vertices fixed; their ideal
    and least valence by the fine loops' angles ``work``, since a refined element's corner at
    a coarse vertex spans the fine angle there), the coarse interior nodes it removed dropped
    from the tail of ``pts`` (every node from ``n0`` on is a coarse interior node). An
    element's corner at a coarse vertex is judged along the fine boundary edge there
    (``bnd_nodes``: the fine nodes of each coarse boundary edge). ``P0`` is ``pts`` as an
    array, ``least`` the least valences the recombination used."""
    ideal = ideal_valence(P0, work, len(pts))
    fixed = np.zeros(len(pts), dtype=bool)
    fixed[:n0] = True
    toward = {}
    for ids in bnd_nodes.values():
        toward[(ids[0], ids[-1])], toward[(ids[-1], ids[0])] = ids[1], ids[-2]
    P, elems, alive = clean_up_elements(P0, elems, fixed, ideal, least, toward)
    alive[:n0] = True
    new_id = np.cumsum(alive) - 1
    pts[n0:] = list(P[n0:][alive[n0:]])
    return [[int(new_id[v]) for v in e] for e in elems]


def _attempt(points, loops, ring_all: bool, recombine: str | None, smooth_iterations: int, nested: int = 0):
    region = shapely.Polygon(points[loops[0]], [points[h] for h in loops[1:]])
    pts: list[np.ndarray] = [p for p in points]
    quads: list[list[int]] = []
    work, taken = [], []
    for lp in loops:
        ring = ring_all or len(lp) < 6
        work.append(_ring_1to3(pts, lp, region, quads, taken) if ring else lp)
    P = np.array(pts)

    # coarse vertices and the fine nodes of each coarse boundary edge; a chord that crosses
    # another chord or another loop's boundary has its middle nodes made coarse vertices
    bonus = [np.zeros(len(lp)) for lp in work]
    for _fix in range(6):
        segs_all = [_partition(P[lp], bonus=b) for lp, b in zip(work, bonus)]
        if nested:
            segs_all = _even_coarse_total(P, work, segs_all, bonus)
        bad = _bad_chords(P, work, segs_all)
        if not bad:
            break
        for li, start, c in bad:
            for j in range(1, c):
                bonus[li][(start + j) % len(work[li])] += 10.0
    else:
        raise MeshingError("the coarse boundary is not a valid region (boundary too coarse here)")
    coarse_ids: list[int] = []
    coarse_loops = []
    bnd_nodes: dict[tuple[int, int], list[int]] = {}
    count: dict[tuple[int, int], int] = {}
    for lp, segs in zip(work, segs_all):
        cl = []
        for start, c in segs:
            ids = [int(lp[(start + j) % len(lp)]) for j in range(c + 1)]
            key = _ekey(ids[0], ids[-1])
            bnd_nodes[key] = ids if ids[0] == key[0] else ids[::-1]
            count[key] = c
            cl.append(ids[0])
        coarse_loops.append(cl)
        coarse_ids.extend(cl)
    # coarse region in its own numbering
    cid = {f: k for k, f in enumerate(coarse_ids)}
    C = P[coarse_ids]
    cl_idx = [np.array([cid[f] for f in cl]) for cl in coarse_loops]
    elems = _coarse_elements(pts, work, C, cl_idx, coarse_ids, bnd_nodes, recombine, nested, smooth_iterations)
    P = np.array(pts)
    for e in elems:
        for i in range(len(e)):
            count.setdefault(_ekey(e[i], e[(i + 1) % len(e)]), 2)
    _fix_parity(elems, count, P)
    elems = _split_bent_quads(elems, count)
    b = _Builder(pts, dict(bnd_nodes), count)
    for e in elems:
        if len(e) == 4:
            b.quad(e)
        else:
            b.triangle(e)
    quads.extend(b.quads)
    P = np.array(b.pts)
    Q = np.array(quads, dtype=np.int64)
    fixed = np.zeros(len(P), dtype=bool)
    fixed[: len(points)] = True
    P = smooth(P, Q, fixed, iterations=smooth_iterations)
    return P, Q
