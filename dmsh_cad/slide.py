"""Smoothing across face edges: nodes inside CAD edges slide along their curves, and the face
nodes beside them move on their surfaces, where that makes the quads around them better.

The edge sampling (:mod:`dmsh_cad.sampling`) places the nodes of a CAD edge by its size field,
before any face is meshed, and every face's mesh keeps them: the quads along CAD edges are
worse than the others (nist_ctc01: mean scaled Jacobian 0.916 there, 0.944 inside). This pass,
on the assembled mesh (:func:`dmsh_cad.assemble.assemble`), moves

* each node inside a CAD edge by its curve parameter, the point evaluated on the curve by OCC
  (so on the surfaces of the faces on both sides), its normal per face from the surface at the
  pcurve's UV; it stays between its two neighbours along the curve, and the segments to them
  within :data:`SEGMENT_SLACK` of their sampled lengths (the sizes asked for still hold);
* each face node that shares a quad with such a node (:data:`SLIDE_INTERIOR`) by its UV (found
  once by :func:`occ_bridge.project_to_face`), each try a point of its face's surface evaluated
  there (:func:`occ_bridge.surface_points_normals`) with the surface's normal.

A compass search per node (nodes that share no quad searched together, one vectorised
evaluation for all of them) judges a position by the scaled Jacobian of the node's quads on all
its faces (:func:`agents.geometry.quality.scaled_jacobian_3d`): a move is taken only where
their minimum does not fall and ``min + MEAN_WEIGHT * mean`` rises, and, unless their minimum
is below :data:`TRADE_BELOW`, their mean does not fall; so the mesh's minimum never falls. The
quads, their ids and their faces stay as they are.

Fixed: CAD vertices (and so poles), nodes on seams and degenerate edges, and any node this pass
cannot place for sure: its CAD edge not found within :data:`ON_CAD`, its normals not those of
its surface at its UV, its neighbours along the curve not bracketing it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

import occ_bridge as ob
from agents.geometry.quality import scaled_jacobian_3d
from agents.geometry.smoothing import independent_groups, node_quads

from .io import mesh_entities
from .mesh import QuadMesh
from .order2 import candidate_edges

__all__ = ["slid", "SLIDE_SWEEPS", "SLIDE_INTERIOR"]

#: passes over the nodes (0: the pass is off; :func:`dmsh_cad.surface.mesh_model` skips it)
SLIDE_SWEEPS = 2
#: move the face nodes that share a quad with a sliding node too
SLIDE_INTERIOR = True
#: a node within this share of the bounding diagonal of a curve or surface lies on it
ON_CAD = 1e-9
#: stored and surface normals of a node agree where their dot product is above this
NORMAL_MATCH = 0.999
#: tries of the compass search per node and pass; the step halves after each one that fails
TRIALS = 6
#: first step along a curve: this share of the way to the neighbour on that side
CURVE_STEP = 0.25
#: first step on a surface: this share of the node's mean distance to its quads' other corners
FACE_STEP = 0.2
#: a segment along a CAD edge stays within this share of the length the sampling gave it
#: (longer or shorter, as a factor): the sizes asked for hold (a size field's grading), and the
#: slide fixes the quads beside the edge rather than the spacing along it
SEGMENT_SLACK = 0.25
#: search at first only the nodes of quads below this scaled Jacobian (then the nodes that
#: share a quad with one that moved)
SEARCH_BELOW = 0.98
#: a node whose quads' minimum is below this may trade some of their mean for it (the objective
#: still rises); elsewhere their mean must not fall either: without this rule the pass bought a
#: minimum of 0.85 -> 0.93 on a plane with a whole cylinder's 0.985 -> 0.95 (a box with a
#: hole: the mean fell), with it the means rise everywhere and the poor minima as before
TRADE_BELOW = 0.7
#: weight of the mean in the objective ``min + MEAN_WEIGHT * mean`` (as the planar polish):
#: the mean breaks the ties of the minimum toward better quads overall
MEAN_WEIGHT = 0.2
#: a move must raise the objective by more than this
GAIN = 1e-6


@dataclass
class _Ring:
    """The quads around a group of nodes no two of which share a quad, as incidences (a quad
    corner at one of the nodes), grouped by node: quad ``q``, corner ``corner``, node ``owner``
    (its index in the group), and per (node, face) pair ``pair_of`` the pair's row."""

    q: np.ndarray
    corner: np.ndarray
    owner: np.ndarray
    starts: np.ndarray
    counts: np.ndarray
    pair_owner: np.ndarray
    pair_face: np.ndarray
    pair_of: np.ndarray
    corners: np.ndarray  # (L, 4, 3) the quads' points as they are
    normals: np.ndarray  # (L, 4, 3) their corner normals as they are

    @classmethod
    def around(cls, group, pts, nrm, quads, fids, ptr, idx) -> _Ring:
        counts = ptr[group + 1] - ptr[group]
        starts = np.cumsum(counts) - counts
        owner = np.repeat(np.arange(len(group)), counts)
        pos = ptr[group][owner] + np.arange(int(counts.sum())) - starts[owner]
        q = idx[pos]
        corner = np.argmax(quads[q] == group[owner][:, None], axis=1)
        pairs, pair_of = np.unique(np.column_stack([owner, fids[q]]), axis=0, return_inverse=True)
        return cls(q, corner, owner, starts, counts, pairs[:, 0], pairs[:, 1], pair_of.reshape(-1),
                   pts[quads[q]], nrm[q])

    def pair_normals(self) -> np.ndarray:
        """``(P, 3)`` each pair's normal as stored (at its first incidence)."""
        first = np.zeros(len(self.pair_owner), dtype=np.int64)
        first[self.pair_of[::-1]] = np.arange(len(self.pair_of))[::-1]
        return self.normals[first, self.corner[first]]

    def quality(self, x: np.ndarray, pair_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(min, mean)`` ``(G,)`` of each node's quads, node g at ``x[g]`` with the normal
        ``pair_n[p]`` on each of its faces."""
        p = self.corners.copy()
        n = self.normals.copy()
        r = np.arange(len(self.q))
        p[r, self.corner] = x[self.owner]
        n[r, self.corner] = pair_n[self.pair_of]
        sj = scaled_jacobian_3d(p.reshape(-1, 3), np.arange(4 * len(r)).reshape(-1, 4), n)
        return np.minimum.reduceat(sj, self.starts), np.add.reduceat(sj, self.starts) / self.counts

    def write(self, moved: np.ndarray, group: np.ndarray, x: np.ndarray, pair_n: np.ndarray, pts, nrm) -> None:
        """Put the moved nodes' points and normals into ``pts`` and ``nrm``."""
        pts[group[moved]] = x[moved]
        hit = moved[self.owner]
        nrm[self.q[hit], self.corner[hit]] = pair_n[self.pair_of[hit]]


@dataclass
class _Curves:
    """The nodes that slide along curves: node id, CAD edge, curve parameter, and per side
    (lower, upper parameter) the neighbour's index in these arrays (-1: a fixed neighbour, whose
    parameter is ``bound``), its node id and the segment's length as the sampling made it."""

    node: np.ndarray
    edge: np.ndarray
    t: np.ndarray
    ref: np.ndarray  # (K, 2)
    bound: np.ndarray  # (K, 2)
    neighbour: np.ndarray  # (K, 2) the neighbours' node ids
    length: np.ndarray  # (K, 2) the lengths of the segments to them, as sampled

    def brackets(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lo = np.where(self.ref[k, 0] >= 0, self.t[self.ref[k, 0]], self.bound[k, 0])
        hi = np.where(self.ref[k, 1] >= 0, self.t[self.ref[k, 1]], self.bound[k, 1])
        return lo, hi


def _vertex_lookup(model: ob.BRepModel, tol: float):
    """``xyz (k, 3) -> (k,)``: the CAD vertex each point coincides with (within ``tol``), -1
    for none."""
    from scipy.spatial import cKDTree

    tree = cKDTree(model.vertices) if len(model.vertices) else None

    def vertex_of(xyz: np.ndarray) -> np.ndarray:
        xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
        if tree is None or not len(xyz):
            return np.full(len(xyz), -1, dtype=np.int64)
        d, i = tree.query(xyz, distance_upper_bound=tol)
        return np.where(np.isfinite(d), i, -1).astype(np.int64)

    return vertex_of


def _curve_nodes(mesh: QuadMesh, model: ob.BRepModel, entities, ptr, idx, tol: float) -> _Curves:
    """The nodes inside CAD edges that may slide, each on the CAD edge it lies on (of the edges
    its faces share: the nearest, within ``tol``), with its neighbours along the curve."""
    pts, nrm, quads, fids = mesh.points, mesh.normals, mesh.quads, mesh.face_ids
    candidates = candidate_edges(model)
    vertex_of = _vertex_lookup(model, tol)
    on: dict[int, tuple[int, float]] = {}  # node -> (edge, parameter)
    neighbours: dict[int, tuple[int, int]] = {}
    for chain, faces in zip(entities.curve_nodes, entities.curve_faces):
        inner = chain[1:-1]
        if not len(inner):
            continue
        best = np.full(len(inner), np.inf)
        edge = np.full(len(inner), -1, dtype=np.int64)
        t = np.zeros(len(inner))
        for ce in candidates(tuple(faces)):
            tc, d = ob.edge_parameters(model, ce, pts[inner])
            better = d < best
            best[better], edge[better], t[better] = d[better], ce, tc[better]
        for k, v in enumerate(inner.tolist()):
            if best[k] <= tol:
                on[v] = (int(edge[k]), float(t[k]))
                neighbours[v] = (int(chain[k]), int(chain[k + 2]))
    nodes = np.array(sorted(on), dtype=np.int64)
    vertex = dict(zip(nodes.tolist(), vertex_of(pts[nodes]).tolist()))
    keep = {v for v in nodes.tolist() if vertex[v] < 0 and not model.edges[on[v][0]].seam}
    # each face's normals at the node as stored must be its surface's at the pcurve's UV
    checks: dict[tuple[int, int], list[tuple[int, int, int]]] = {}  # (edge, face) -> (node, q, corner)
    for v in sorted(keep):
        e = on[v][0]
        q = idx[ptr[v] : ptr[v + 1]]
        if not set(fids[q].tolist()) <= set(model.edges[e].faces):
            keep.discard(v)
            continue
        for qq, c in zip(q.tolist(), np.argmax(quads[q] == v, axis=1).tolist()):
            checks.setdefault((e, int(fids[qq])), []).append((v, qq, c))
    for (e, f), rows in checks.items():
        v, q, c = np.array(rows).T
        try:
            uv = ob.edge_uv(model, e, f, np.array([on[w][1] for w in v.tolist()]))
        except Exception as exc:  # no pcurve of the edge on the face (OCP's Standard_Failure)
            if not type(exc).__module__.startswith("OCP"):
                raise
            keep.difference_update(v.tolist())
            continue
        agree = np.einsum("kd,kd->k", nrm[q, c], ob.surface_normals(model, f, uv)) > NORMAL_MATCH
        keep.difference_update(v[~agree].tolist())
    # the neighbours along the curve: a node on the same curve (sliding or not), or a vertex at
    # one or both (a closed curve) of the curve's ends, or a fixed node on the curve
    sides: dict[int, list[list[tuple[float, int]]]] = {}  # node -> per side [(parameter, node)]
    for v in sorted(keep):
        e, t = on[v]
        t0, t1 = model.edges[e].t_range
        ends = model.edges[e].vertices
        sides[v] = []
        for w in neighbours[v]:
            if w in on and on[w][0] == e and vertex[w] < 0:
                sides[v].append([(on[w][1], w)])
                continue
            vw = int(vertex_of(pts[w])[0])
            if vw >= 0 and vw in ends:
                sides[v].append([(t0, w)] * int(ends[0] == vw) + [(t1, w)] * int(ends[1] == vw))
            else:
                tw, dw = ob.edge_parameters(model, e, pts[w][None])
                sides[v].append([(float(tw[0]), w)] if dw[0] <= tol else [])
    # the bracket: the neighbours' parameters on either side of the node's own (a sliding
    # neighbour's as it moves); a node without one is fixed, which can change its neighbours'
    # brackets (from sliding to fixed), so this runs until nothing more is fixed
    while True:
        order = sorted(keep)
        index = {v: i for i, v in enumerate(order)}
        ref = np.full((len(order), 2), -1, dtype=np.int64)
        bound = np.zeros((len(order), 2))
        nb = np.zeros((len(order), 2), dtype=np.int64)
        drop = []
        for i, v in enumerate(order):
            t = on[v][1]
            a_side, b_side = sides[v]
            pick = [(a, b) for a in a_side for b in b_side if min(a[0], b[0]) < t < max(a[0], b[0])]
            if not pick:
                drop.append(v)
                continue
            a, b = min(pick, key=lambda ab: abs(ab[0][0] - ab[1][0]))
            lo, hi = (a, b) if a[0] < b[0] else (b, a)
            bound[i] = lo[0], hi[0]
            nb[i] = lo[1], hi[1]
            ref[i] = index.get(lo[1], -1), index.get(hi[1], -1)
        if not drop:
            break
        keep.difference_update(drop)
    node = np.array(order, dtype=np.int64)
    return _Curves(
        node,
        np.array([on[v][0] for v in order], dtype=np.int64),
        np.array([on[v][1] for v in order], dtype=float),
        ref,
        bound,
        nb,
        np.linalg.norm(pts[nb] - pts[node][:, None], axis=2),
    )


def _objective(mn: np.ndarray, mean: np.ndarray) -> np.ndarray:
    return mn + MEAN_WEIGHT * mean


def _compass(ring: _Ring, x: np.ndarray, state: np.ndarray, step: np.ndarray, propose, place, allowed=None):
    """A compass search for a group of nodes that share no quad, all at once.

    Args:
        ring: the group's quads (:class:`_Ring`).
        x: ``(G, 3)`` the nodes' points; ``state``: ``(G, ...)`` their parameters (curve
            parameter or UV), ``step`` ``(G,)`` their first steps.
        propose: ``(state, step) -> (G, C, ...)`` the tries around each node.
        place: ``(G, C, ...) -> ((G, C, 3) points, (P, C, 3) normals per (node, face) pair)``.
        allowed: ``(G, C, 3) points -> (G, C)`` bool, the tries that may be taken (None: all).

    Returns:
        ``(moved, x, state, pair_n)``: which nodes moved, and where to (the pair normals
        ``(P, 3)`` there). A try is taken where the minimum of the node's quads does not fall
        and the objective rises (the best such try of each node); the step halves where none is.
    """
    pair_n = ring.pair_normals()
    mn, mean = ring.quality(x, pair_n)
    f = _objective(mn, mean)
    x, state, pair_n = x.copy(), state.copy(), pair_n.copy()
    trade = mn < TRADE_BELOW
    moved = np.zeros(len(x), dtype=bool)
    for _ in range(TRIALS):
        cand = propose(state, step)
        cx, cn = place(cand)
        may = np.ones(cand.shape[:2], dtype=bool) if allowed is None else allowed(cx)
        best_f = np.full(len(x), -np.inf)
        best_c = np.full(len(x), -1)
        best_m, best_mean = mn.copy(), mean.copy()
        for c in range(cand.shape[1]):
            m_c, mean_c = ring.quality(cx[:, c], cn[:, c])
            f_c = _objective(m_c, mean_c)
            ok = may[:, c] & (m_c >= mn) & (f_c > f + GAIN) & (f_c > best_f)
            ok &= trade | (mean_c >= mean)
            best_f = np.where(ok, f_c, best_f)
            best_c = np.where(ok, c, best_c)
            best_m = np.where(ok, m_c, best_m)
            best_mean = np.where(ok, mean_c, best_mean)
        up = best_c >= 0
        r = np.flatnonzero(up)
        mean[r] = best_mean[r]
        x[r], state[r] = cx[r, best_c[r]], cand[r, best_c[r]]
        rows = np.flatnonzero(up[ring.pair_owner])
        pair_n[rows] = cn[rows, best_c[ring.pair_owner[rows]]]
        f[r], mn[r] = best_f[r], best_m[r]
        moved |= up
        step = np.where(up, step, 0.5 * step)
    return moved, x, state, pair_n


def _search_curves(model, curves: _Curves, k: np.ndarray, ring: _Ring, pts, nrm) -> np.ndarray:
    """The compass search along their curves of sliders ``k`` (sharing no quad): each try a
    step toward one neighbour, a share of the way to it in parameter; the moves are written
    into ``curves.t``, ``pts`` and ``nrm``. Returns which nodes moved."""
    group = curves.node[k]
    lo, hi = curves.brackets(k)
    edges = curves.edge[k]
    by_edge = [(e, np.flatnonzero(edges == e)) for e in np.unique(edges).tolist()]
    pe = edges[ring.pair_owner]
    stored = ring.pair_normals()
    by_pair = []  # (edge, face, pairs) on faces that are not planes (a plane's normal is one)
    for e, f in np.unique(np.column_stack([pe, ring.pair_face]), axis=0).tolist():
        if model.faces[f].surface != "plane":
            by_pair.append((e, f, np.flatnonzero((pe == e) & (ring.pair_face == f))))

    def propose(t, step):
        return np.stack([t + step * (hi - t), t - step * (t - lo)], axis=1)

    def place(cand):
        x = np.empty((*cand.shape, 3))
        for e, sel in by_edge:
            x[sel] = ob.edge_points(model, e, cand[sel].reshape(-1)).reshape(len(sel), -1, 3)
        n = np.repeat(stored[:, None], cand.shape[1], axis=1)
        for e, f, sel in by_pair:
            uv = ob.edge_uv(model, e, f, cand[ring.pair_owner[sel]].reshape(-1))
            n[sel] = ob.surface_normals(model, f, uv).reshape(len(sel), -1, 3)
        return x, n

    ends = pts[curves.neighbour[k]]  # (G, 2, 3): the neighbours do not move meanwhile
    short, long = curves.length[k] / (1 + SEGMENT_SLACK), curves.length[k] * (1 + SEGMENT_SLACK)

    def allowed(cx):
        d = np.linalg.norm(cx[:, :, None] - ends[:, None], axis=3)  # (G, C, 2)
        return np.all((d >= short[:, None]) & (d <= long[:, None]), axis=2)

    moved, x, t, pair_n = _compass(ring, pts[group], curves.t[k], np.full(len(k), CURVE_STEP), propose, place, allowed)
    curves.t[k] = t
    ring.write(moved, group, x, pair_n, pts, nrm)
    return moved


@dataclass
class _Faces:
    """The face nodes that move on their surfaces: node id, face, UV."""

    node: np.ndarray
    face: np.ndarray
    uv: np.ndarray


def _face_nodes(mesh: QuadMesh, model, entities, near: np.ndarray, ptr, idx, tol: float) -> _Faces:
    """The nodes inside faces among ``near`` that may move: not CAD vertices, not on a seam, on
    their face's surface (within ``tol``) with the normals stored for them."""
    pts, nrm, quads, fids = mesh.points, mesh.normals, mesh.quads, mesh.face_ids
    cand = near[entities.node_dim[near] == 2]
    cand = cand[_vertex_lookup(model, tol)(pts[cand]) < 0]
    face = entities.node_entity[cand]
    uv = np.zeros((len(cand), 2))
    keep = np.zeros(len(cand), dtype=bool)
    for f in np.unique(face).tolist():
        sel = np.flatnonzero(face == f)
        xyz, uv[sel] = ob.project_to_face(model, f, pts[cand[sel]])
        ok = np.linalg.norm(xyz - pts[cand[sel]], axis=1) <= tol
        for ei in {ei for w in model.faces[f].wires for ei, _ in w if model.edges[ei].seam}:
            ok &= ob.project_to_edge(model, ei, pts[cand[sel]])[1] > tol  # a seam's nodes stay
        n = ob.surface_normals(model, f, uv[sel])
        for j in np.flatnonzero(ok).tolist():
            v = int(cand[sel[j]])
            q = idx[ptr[v] : ptr[v + 1]]
            corner = np.argmax(quads[q] == v, axis=1)
            ok[j] = bool(np.all(fids[q] == f)) and bool(np.all(nrm[q, corner] @ n[j] > NORMAL_MATCH))
        keep[sel] = ok
    return _Faces(cand[keep], face[keep], uv[keep])


#: the compass of the search on a surface: +-u, +-v
_UV_DIRS = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


def _search_faces(model, faces: _Faces, k: np.ndarray, ring: _Ring, pts, nrm) -> np.ndarray:
    """The compass search in UV of face nodes ``k`` (sharing no quad): each try a point of the
    surface, a step along u or v (in UV from a step in 3D by the surface's metric at the node);
    the moves are written into ``faces.uv``, ``pts`` and ``nrm``. Returns which nodes moved."""
    group = faces.node[k]
    x = pts[group]
    # the step: a share of the node's mean distance to the other corners of its quads
    others = np.linalg.norm(ring.corners - x[ring.owner][:, None], axis=2).sum(axis=1) / 3.0
    h = FACE_STEP * np.add.reduceat(others, ring.starts) / ring.counts
    fk = faces.face[k]
    by_face = [(f, np.flatnonzero(fk == f)) for f in np.unique(fk).tolist()]
    scale = np.ones((len(k), 2))  # UV per unit length along u and v
    for f, sel in by_face:
        g = ob.surface_metric(model, f, faces.uv[k][sel])
        scale[sel] = 1.0 / np.sqrt(np.maximum(np.stack([g[:, 0, 0], g[:, 1, 1]], axis=1), 1e-300))

    def propose(uv, step):
        return uv[:, None] + (step[:, None] * scale)[:, None] * _UV_DIRS[None]

    def place(cand):
        x = np.empty((*cand.shape[:2], 3))
        n = np.empty_like(x)
        for f, sel in by_face:
            xyz, nf = ob.surface_points_normals(model, f, cand[sel].reshape(-1, 2))
            x[sel], n[sel] = xyz.reshape(len(sel), -1, 3), nf.reshape(len(sel), -1, 3)
        return x, n  # one (node, face) pair per node, in the nodes' order

    moved, x, uv, pair_n = _compass(ring, x, faces.uv[k], h, propose, place)
    faces.uv[k] = uv
    ring.write(moved, group, x, pair_n, pts, nrm)
    return moved


def _groups(nodes: np.ndarray, quads: np.ndarray, ptr: np.ndarray, idx: np.ndarray) -> list[np.ndarray]:
    """Indices into ``nodes`` in groups of nodes no two of which share a quad."""
    slot = {v: i for i, v in enumerate(nodes.tolist())}
    return [np.array([slot[v] for v in g.tolist()], dtype=np.int64) for g in independent_groups(nodes, quads, ptr, idx)]


def slid(mesh: QuadMesh, model: ob.BRepModel, sweeps: int | None = None, interior: bool | None = None) -> QuadMesh:
    """``mesh`` (first order, from ``model``) with the nodes inside its CAD edges slid along
    their curves and, with ``interior`` (default :data:`SLIDE_INTERIOR`), the face nodes beside
    them moved on their surfaces, over ``sweeps`` passes (default :data:`SLIDE_SWEEPS`); the
    same quads, face ids and names. ``info["slide"]`` says how many nodes could move and did
    (``curve_nodes``, ``curve_moved``, ``face_nodes``, ``face_moved``), the minimum and mean
    scaled Jacobian before and after (``min``, ``mean``; ``edge_mean``: of the quads with a
    node on a CAD edge or vertex; ``below``: the share under 0.3), and the ``seconds`` it took. A mesh without normals, of
    second order, or with ``sweeps`` 0 comes back as it is.
    """
    sweeps = SLIDE_SWEEPS if sweeps is None else sweeps
    interior = SLIDE_INTERIOR if interior is None else interior
    t0 = time.perf_counter()
    if mesh.normals is None or mesh.high_order is not None or sweeps <= 0 or not len(mesh.quads):
        return mesh
    quads, fids = mesh.quads, mesh.face_ids
    tol = ON_CAD * model.diagonal
    ptr, idx = node_quads(len(mesh.points), quads)
    entities = mesh_entities(mesh)
    curves = _curve_nodes(mesh, model, entities, ptr, idx, tol)
    if interior and len(curves.node):
        near = np.unique(quads[idx[np.concatenate([np.arange(ptr[v], ptr[v + 1]) for v in curves.node])]])
        faces = _face_nodes(mesh, model, entities, near, ptr, idx, tol)
    else:
        faces = _Faces(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, 2)))
    pts, nrm = np.array(mesh.points), np.array(mesh.normals)
    sj0 = mesh.scaled_jacobian()
    cgroups = _groups(curves.node, quads, ptr, idx)
    fgroups = _groups(faces.node, quads, ptr, idx)
    moved_c = np.zeros(len(curves.node), dtype=bool)
    moved_f = np.zeros(len(faces.node), dtype=bool)
    # the nodes to search: at first those with a quad below SEARCH_BELOW
    active = np.zeros(len(pts), dtype=bool)
    active[quads[sj0 < SEARCH_BELOW]] = True
    for _ in range(sweeps):
        now = np.zeros(len(pts), dtype=bool)
        for nodes, groups, search, ever in ((curves.node, cgroups, _search_curves, moved_c), (faces.node, fgroups, _search_faces, moved_f)):
            for g in groups:
                g = g[active[nodes[g]]]
                if len(g):
                    ring = _Ring.around(nodes[g], pts, nrm, quads, fids, ptr, idx)
                    m = search(model, curves if search is _search_curves else faces, g, ring, pts, nrm)
                    ever[g[m]] = True
                    now[nodes[g[m]]] = True
        if not now.any():
            break
        # next: the nodes that share a quad with one that moved
        active = np.zeros(len(pts), dtype=bool)
        active[quads[now[quads].any(axis=1)]] = True
    out = QuadMesh(pts, quads, fids, nrm, dict(mesh.info), mesh.face_names, mesh.body_names)
    sj = out.scaled_jacobian()
    at_edge = (entities.node_dim[quads] < 2).any(axis=1)  # quads with a node on a CAD edge or vertex
    out.info["slide"] = {
        "curve_nodes": int(len(curves.node)),
        "curve_moved": int(moved_c.sum()),
        "face_nodes": int(len(faces.node)),
        "face_moved": int(moved_f.sum()),
        "min": [float(sj0.min()), float(sj.min())],
        "mean": [float(sj0.mean()), float(sj.mean())],
        "edge_mean": [float(sj0[at_edge].mean()), float(sj[at_edge].mean())] if at_edge.any() else [],
        "below": [float(np.mean(sj0 < 0.3)), float(np.mean(sj < 0.3))],
        "seconds": time.perf_counter() - t0,
    }
    return out

