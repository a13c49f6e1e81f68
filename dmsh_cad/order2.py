"""Second-order quads: quad8 (serendipity) and quad9 (Lagrange) from a first-order mesh.

:func:`elevate` adds a node in the middle of every mesh edge, and for quad9 one in the middle
of every quad, each evaluated on the CAD by :mod:`occ_bridge` (not interpolated): a node of an
edge along a CAD edge is the point of that edge's curve nearest the edge's midpoint, any other
the point of its face's surface nearest it (a seam stays on its surface). A mid-edge node has
one id, shared by the quads on both sides.

Node order, as Gmsh, VTK, meshio and Abaqus number them (``mids[k]`` on the edge from corner
``k`` to corner ``k + 1``)::

    3---6---2
    |       |
    7   8   5
    |       |
    0---4---1

The quality of a curved quad is its scaled Jacobian at the 3 x 3 Gauss points
(:func:`gauss_scaled_jacobian`): the Jacobian of the element's own map there, along the
surface normal (the corners' normals interpolated).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .errors import MeshingError, OptionError

if TYPE_CHECKING:
    from occ_bridge.model import BRepModel

    from .mesh import QuadMesh

__all__ = ["elevate", "gauss_scaled_jacobian", "check_high_order", "GAUSS_POINTS", "check_order", "candidate_edges"]

#: the 3 x 3 Gauss-Legendre points of the reference square [-1, 1]^2
_G = np.sqrt(3.0 / 5.0)
GAUSS_POINTS = np.array([(x, y) for y in (-_G, 0.0, _G) for x in (-_G, 0.0, _G)])
_XI = np.array([-1, 1, 1, -1, 0, 1, 0, -1, 0], dtype=float)  # reference coordinates of nodes
_ETA = np.array([-1, -1, 1, 1, -1, 0, 1, 0, 0], dtype=float)


def check_order(order, serendipity) -> None:
    """OptionError unless ``order`` is 1 or 2 and ``serendipity`` a bool (True with order 2)."""
    if isinstance(order, bool) or order not in (1, 2):
        raise OptionError(f"order must be 1 or 2, got {order!r}")
    if not isinstance(serendipity, bool):
        raise OptionError(f"serendipity must be True or False, got {serendipity!r}")
    if serendipity and order != 2:
        raise OptionError("serendipity=True asks for quad8: it needs order=2")


def _lagrange_1d(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The quadratic Lagrange basis on nodes -1, 1, 0 (corner, corner, middle) and its
    derivative at ``x``: ``(3, k)`` each."""
    n = np.array([0.5 * x * (x - 1), 0.5 * x * (x + 1), 1 - x * x])
    d = np.array([x - 0.5, x + 0.5, -2 * x])
    return n, d


def shape_derivatives(nodes: int, pts: np.ndarray = GAUSS_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``(dN/dxi, dN/deta)``, each ``(G, nodes)``: the derivatives of the 8- or 9-node shape
    functions at the reference points ``pts`` ``(G, 2)``."""
    xi, eta = pts[:, 0], pts[:, 1]
    if nodes == 9:
        nx, dx = _lagrange_1d(xi)
        ny, dy = _lagrange_1d(eta)
        # 1D index of each node's xi and eta: -1 -> 0, 1 -> 1, 0 -> 2
        ix = np.where(_XI == -1, 0, np.where(_XI == 1, 1, 2))
        iy = np.where(_ETA == -1, 0, np.where(_ETA == 1, 1, 2))
        return (dx[ix] * ny[iy]).T, (nx[ix] * dy[iy]).T
    if nodes != 8:
        raise ValueError(f"second-order quads have 8 or 9 nodes, not {nodes}")
    a, b = _XI[:8, None], _ETA[:8, None]
    x, y = xi[None], eta[None]
    corner = np.abs(a) + np.abs(b) == 2
    dxi = np.where(
        corner, 0.25 * a * (1 + b * y) * (2 * a * x + b * y),
        np.where(a == 0, -x * (1 + b * y), 0.5 * a * (1 - y * y)),
    )
    deta = np.where(
        corner, 0.25 * b * (1 + a * x) * (a * x + 2 * b * y),
        np.where(a == 0, 0.5 * b * (1 - x * x), -y * (1 + a * x)),
    )
    return dxi.T, deta.T


def gauss_scaled_jacobian(points: np.ndarray, elements: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
    """``(M,)`` the smallest scaled Jacobian of each 8- or 9-node quad over the 3 x 3 Gauss
    points: ``((X_xi x X_eta) . n) / (|X_xi| |X_eta|)``, with ``n`` the corner ``normals``
    ``(M, 4, 3)`` interpolated bilinearly (None: ``+z`` where the mesh is planar, else each
    quad's own normal, the cross product of its diagonals)."""
    p = np.asarray(points, dtype=float)[elements]  # (M, n, 3)
    dxi, deta = shape_derivatives(elements.shape[1])
    a = np.einsum("gn,mnd->mgd", dxi, p)
    b = np.einsum("gn,mnd->mgd", deta, p)
    if normals is not None:
        xi, eta = GAUSS_POINTS[:, 0], GAUSS_POINTS[:, 1]
        w = 0.25 * np.array([(1 - xi) * (1 - eta), (1 + xi) * (1 - eta), (1 + xi) * (1 + eta), (1 - xi) * (1 + eta)])
        n = np.einsum("cg,mcd->mgd", w, np.asarray(normals, dtype=float))
    elif np.all(p[..., 2] == 0):
        n = np.broadcast_to(np.array([0.0, 0.0, 1.0]), a.shape)
    else:
        d = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
        n = np.broadcast_to(d[:, None, :], a.shape)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    det = np.einsum("mgd,mgd->mg", np.cross(a, b), n)
    scale = np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)
    return (det / np.maximum(scale, 1e-300)).min(axis=1)


def _mesh_edges(quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(edges, side)``: the ``(E, 2)`` sorted unique edges of the quads and, per quad side
    ``k`` (corner k to k + 1), the index of its edge, ``(M, 4)``."""
    half = np.stack([quads, np.roll(quads, -1, axis=1)], axis=-1).reshape(-1, 2)
    edges, inv = np.unique(np.sort(half, axis=1), axis=0, return_inverse=True)
    return edges, inv.reshape(-1, 4)


def elevate(mesh: QuadMesh, model: BRepModel, *, serendipity: bool = False) -> QuadMesh:
    """``mesh`` (first order, from ``model``) as quad9, or quad8 with ``serendipity``: the same
    corners and quads, the new nodes appended to ``points`` and their ids in
    :attr:`QuadMesh.high_order`. ``info["order"]`` says what was made and how far the new
    nodes moved from the straight midpoints (``"max_offset"``, relative to their edge).

    Raises:
        MeshingError: a second-order quad that folds (a scaled Jacobian <= 0 at a Gauss point),
            naming how many and on which faces.
    """
    import occ_bridge as ob

    if mesh.high_order is not None:
        raise OptionError("the mesh is second-order already")
    pts, quads, fids = mesh.points, mesh.quads, mesh.face_ids
    edges, side = _mesh_edges(quads)
    half_face = np.repeat(fids, 4)
    sides = side.reshape(-1)
    fmin = np.full(len(edges), np.iinfo(np.int64).max)
    fmax = np.full(len(edges), np.iinfo(np.int64).min)
    np.minimum.at(fmin, sides, half_face)
    np.maximum.at(fmax, sides, half_face)
    use = np.bincount(sides, minlength=len(edges))
    mid = 0.5 * (pts[edges[:, 0]] + pts[edges[:, 1]])
    new = np.empty_like(mid)
    on_curve = (use != 2) | (fmin != fmax)
    # the edges inside a face: the nearest point of its surface
    inner = np.flatnonzero(~on_curve)
    for f in np.unique(fmin[inner]).tolist():
        sel = inner[fmin[inner] == f]
        new[sel] = ob.project_to_face(model, f, mid[sel])[0]
    # the edges along CAD edges: the nearest point of the CAD edges their faces share
    feature = np.flatnonzero(on_curve)
    faces_of: dict[int, set[int]] = {}
    pairs = np.unique(np.column_stack([sides, half_face])[on_curve[sides]], axis=0)
    for e, f in pairs.tolist():
        faces_of.setdefault(e, set()).add(f)
    candidates = candidate_edges(model)
    groups: dict[tuple[int, ...], list[int]] = {}
    for e in feature.tolist():
        groups.setdefault(tuple(sorted(faces_of[e])), []).append(e)
    for fs, es in groups.items():
        es = np.array(es)
        cand = candidates(fs)
        if not cand:  # no CAD edge known between these faces: the first face's surface
            new[es] = ob.project_to_face(model, fs[0], mid[es])[0]
            continue
        best = np.full(len(es), np.inf)
        for ce in cand:
            xyz, d = ob.project_to_edge(model, ce, mid[es])
            better = d < best
            new[es[better]], best[better] = xyz[better], d[better]
    length = np.linalg.norm(pts[edges[:, 1]] - pts[edges[:, 0]], axis=1)
    offset = np.linalg.norm(new - mid, axis=1) / np.maximum(length, 1e-300)
    base = len(pts)
    high = base + side  # (M, 4): mid-edge node ids
    all_pts = [pts, new]
    if not serendipity:
        corners = pts[quads].sum(axis=1)
        guess = 0.5 * new[side].sum(axis=1) - 0.25 * corners  # the serendipity centre
        centre = np.empty((len(quads), 3))
        for f in np.unique(fids).tolist():
            sel = np.flatnonzero(fids == f)
            centre[sel] = ob.project_to_face(model, f, guess[sel])[0]
        high = np.column_stack([high, base + len(new) + np.arange(len(quads))])
        all_pts.append(centre)
    from .mesh import QuadMesh

    info = dict(mesh.info)
    info["order"] = {
        "order": 2,
        "element": "quad8" if serendipity else "quad9",
        "mid_edge_nodes": int(len(new)),
        "on_cad_edges": int(len(feature)),
        "max_offset": float(offset.max(initial=0.0)),
    }
    out = QuadMesh(
        np.concatenate(all_pts), quads, fids, mesh.normals, info, mesh.face_names, mesh.body_names, high_order=high
    )
    sj = out.scaled_jacobian()
    if sj.min() <= 0:
        bad = np.unique(fids[sj <= 0])
        raise MeshingError(
            f"{int((sj <= 0).sum())} second-order quads fold (a scaled Jacobian <= 0 at a Gauss point) "
            f"on faces {', '.join(map(str, bad[:8].tolist()))}{' ...' if len(bad) > 8 else ''}: a finer size bends them less"
        )
    return out


def candidate_edges(model: BRepModel):
    """``faces -> CAD edges``: the non-degenerate edges that bound every one of ``faces`` (for
    one face: all of its edges, so that a free edge finds its own)."""
    by_face: dict[int, set[int]] = {}
    for e in model.edges:
        if not e.degenerate:
            for f in e.faces:
                by_face.setdefault(f, set()).add(e.index)

    def candidates(faces: tuple[int, ...]) -> list[int]:
        sets = [by_face.get(f, set()) for f in faces]
        common = set.intersection(*sets) if sets else set()
        if not common and len(faces) > 1:  # faces meeting at a non-manifold edge or a gap
            common = set.union(*sets)
        return sorted(common)

    return candidates


def check_high_order(mesh: QuadMesh) -> None:
    """MeshingError unless the second-order nodes are conforming: each mesh edge has one mid
    node, the same for the quads on both sides and no other edge's, no mid or centre node is
    a corner, and each quad9 centre belongs to its quad alone."""
    high = mesh.high_order
    edges, side = _mesh_edges(mesh.quads)
    mids = high[:, :4]
    per_edge = np.full(len(edges), -1, dtype=np.int64)
    per_edge[side.reshape(-1)] = mids.reshape(-1)
    if np.any(per_edge[side] != mids):
        raise MeshingError("the quads on two sides of an edge have different mid-edge nodes")
    if len(np.unique(per_edge)) != len(edges):
        raise MeshingError("a mid-edge node is shared by two different edges")
    corners = np.unique(mesh.quads)
    if np.isin(high, corners).any():
        raise MeshingError("a second-order node is also a corner")
    if high.shape[1] == 5:
        c = high[:, 4]
        if len(np.unique(c)) != len(c) or np.isin(c, per_edge).any():
            raise MeshingError("a quad9 centre node is shared")
