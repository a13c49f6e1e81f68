"""Local remeshing of the worst quads of a planar all-quad mesh.

A mesh whose minimum is set by a few poor quads (a coarse triangle recombined badly, a
pinched transition) is mended where it is poor rather than meshed again everywhere by a
variant that costs structure across the whole region (the fallback's all-triangles variant
leaves about half the interior nodes irregular). The quads within a few node rings of the
poor ones form *patches*; each patch's boundary is a set of loops of mesh edges, whose node
total is even (a union of quads has ``4k - 2i`` boundary edges), so any all-quad region
mesher takes it with its boundary nodes kept. A patch's new mesh replaces the old one where
its minimum is higher; everything outside the patches is left as it was.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from agents.geometry.loops import signed_area
from agents.geometry.quality import scaled_jacobian

from .errors import MeshingError
from .unionfind import UnionFind

__all__ = ["repair_patches", "patch_loops"]

#: node rings of quads around each poor quad that its patch takes
PATCH_RINGS = 2
#: a patch larger than this share of the mesh is not remeshed (it would be the whole region)
PATCH_MAX_SHARE = 0.5

RegionMesher = Callable[[np.ndarray, Sequence[np.ndarray]], tuple[np.ndarray, np.ndarray]]


def _grow(Q: np.ndarray, seed: np.ndarray, rings: int) -> np.ndarray:
    """``(M,)`` bool: the quads ``seed`` and those within ``rings`` node rings of them."""
    inside = np.zeros(len(Q), dtype=bool)
    inside[seed] = True
    for _ in range(rings):
        nodes = np.zeros(int(Q.max()) + 1, dtype=bool)
        nodes[Q[inside].ravel()] = True
        inside = nodes[Q].any(axis=1)
    return inside


def _components(Q: np.ndarray, sel: np.ndarray) -> list[np.ndarray]:
    """The selected quads grouped by shared nodes (union-find): per group its quad indices."""
    idx = np.flatnonzero(sel)
    sets = UnionFind(len(idx))
    first: dict[int, int] = {}
    for k, q in enumerate(Q[idx]):
        for n in q.tolist():
            if n in first:
                sets.union(k, first[n])
            else:
                first[n] = k
    roots = np.array([sets.find(k) for k in range(len(idx))])
    return [idx[roots == r] for r in np.unique(roots)]


def patch_loops(P: np.ndarray, quads: np.ndarray) -> list[np.ndarray] | None:
    """The boundary loops of a patch of counter-clockwise quads, outer (counter-clockwise)
    first, then its holes (clockwise); None where the patch is not one region bounded by
    simple loops (a node where the boundary pinches, or two outer loops)."""
    directed = {(int(a), int(b)) for q in quads for a, b in zip(q, np.roll(q, -1))}
    nxt: dict[int, int] = {}
    for a, b in directed:
        if (b, a) not in directed:
            if a in nxt:
                return None  # the boundary passes twice through a
            nxt[a] = b
    loops, seen = [], set()
    for s in nxt:
        if s in seen:
            continue
        lp, cur = [], s
        while cur not in seen:
            seen.add(cur)
            lp.append(cur)
            cur = nxt[cur]
        if cur != s:
            return None
        loops.append(np.array(lp, dtype=np.int64))
    area = [signed_area(P[lp]) for lp in loops]
    outer = [k for k, a in enumerate(area) if a > 0]
    if len(outer) != 1:
        return None
    return [loops[outer[0]]] + [lp for k, lp in enumerate(loops) if k != outer[0]]


def repair_patches(
    P: np.ndarray,
    Q: np.ndarray,
    n_fixed: int,
    target: float,
    mesher: RegionMesher,
    rings: int = PATCH_RINGS,
) -> tuple[np.ndarray, np.ndarray]:
    """Remesh the patches around the quads under ``target`` (see the module).

    Args:
        P: ``(N, 2)`` nodes, the first ``n_fixed`` the region's boundary (kept, in order).
        Q: ``(M, 4)`` counter-clockwise quads.
        target: the scaled Jacobian under which a quad is poor.
        mesher: an all-quad region mesher ``(points, loops) -> (points, quads)`` keeping the
            given points first (a :class:`MeshingError` leaves the patch as it was).
        rings: node rings of quads a patch takes around its poor quads.

    Returns:
        ``(P, Q)``: the mesh with every patch whose new minimum is higher replaced (nodes
        ``n_fixed`` on renumbered, unused ones dropped); the input itself where none is.
    """
    sj = scaled_jacobian(P, Q)
    bad = np.flatnonzero(sj < target)
    if not len(bad):
        return P, Q
    keep = np.ones(len(Q), dtype=bool)
    new_pts, new_quads = [], []
    nxt = len(P)
    for comp in _components(Q, _grow(Q, bad, rings)):
        if len(comp) > PATCH_MAX_SHARE * len(Q):
            continue
        loops = patch_loops(P, Q[comp])
        if loops is None:
            continue
        nodes = np.concatenate(loops)
        local = np.split(np.arange(len(nodes)), np.cumsum([len(lp) for lp in loops])[:-1])
        try:
            RP, RQ = mesher(P[nodes], local)
        except MeshingError:
            continue
        if float(scaled_jacobian(RP, RQ).min()) <= float(sj[comp].min()):
            continue
        ids = np.concatenate([nodes, np.arange(nxt, nxt + len(RP) - len(nodes))])
        nxt += len(RP) - len(nodes)
        keep[comp] = False
        new_pts.append(RP[len(nodes):])
        new_quads.append(ids[RQ])
    if not new_quads:
        return P, Q
    allP = np.concatenate([P, *new_pts])
    allQ = np.concatenate([Q[keep], *new_quads])
    used = np.zeros(len(allP), dtype=bool)
    used[:n_fixed] = True
    used[allQ.ravel()] = True
    renum = np.cumsum(used) - 1
    return allP[used], renum[allQ]
