"""The mesh container: a frozen all-quad surface (or planar) mesh."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from os import PathLike
from typing import Any

import numpy as np

from agents.geometry.quality import (
    irregular_share,
    quality_summary,
    scaled_jacobian,
    scaled_jacobian_3d,
)

from .errors import MeshingError

__all__ = ["QuadMesh"]


@dataclass(frozen=True, eq=False)
class QuadMesh:
    """An all-quadrilateral mesh.

    Node order of each quad, counter-clockwise seen from the side the normal points to::

        3---2
        |   |
        0---1

    Attributes:
        points: ``(N, 3)`` float64 node coordinates (``z = 0`` for planar meshes).
        quads: ``(M, 4)`` int64 node ids, counter-clockwise.
        face_ids: ``(M,)`` int64 CAD face (or planar region) of each quad.
        normals: optional ``(M, 4, 3)`` unit outward surface normal at each quad corner (a node
            on a sharp CAD edge has one normal per face); None means the mesh is planar with
            normal +z.
        info: free-form report: ``info["blocks"]`` has one dict per meshed region with its
            ``"method"``, ``"steps"`` and ``"seconds"``; stage timings and the like.
        face_names: the CAD's own name of a face id (read-only; a face without one has no
            entry, and the writers call it ``face_<id>``). Faces with the same name are one
            group in the files (:mod:`dmsh_cad.groups`).
        body_names: each named body of the CAD (a STEP product, a build123d ``label``, a
            CadQuery assembly part) -> the sorted ids of its faces (read-only); bodies with the
            same name are one entry.
        high_order: optional ``(M, 4)`` (quad8) or ``(M, 5)`` (quad9) node ids of each quad's
            second-order nodes: ``high_order[:, k]`` in the middle of the edge from corner k to
            corner k + 1, column 4 the centre (:mod:`dmsh_cad.order2`); None for first order.
    """

    points: np.ndarray
    quads: np.ndarray
    face_ids: np.ndarray | None = None
    normals: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)
    face_names: Mapping[int, str] = field(default_factory=dict)
    body_names: Mapping[str, tuple[int, ...]] = field(default_factory=dict)
    high_order: np.ndarray | None = None

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] not in (2, 3):
            raise MeshingError(f"points must be (N, 2) or (N, 3), got {pts.shape}")
        if pts.shape[1] == 2:
            pts = np.column_stack([pts, np.zeros(len(pts))])
        quads = np.asarray(self.quads, dtype=np.int64).reshape(-1, 4)
        if len(quads) and (quads.min() < 0 or quads.max() >= len(pts)):
            raise MeshingError("quads refer to nodes that do not exist")
        fids = (
            np.zeros(len(quads), dtype=np.int64)
            if self.face_ids is None
            else np.asarray(self.face_ids, dtype=np.int64).reshape(-1)
        )
        if len(fids) != len(quads):
            raise MeshingError("face_ids must have one entry per quad")
        nrm = None if self.normals is None else np.asarray(self.normals, dtype=np.float64)
        if nrm is not None and nrm.shape != (len(quads), 4, 3):
            raise MeshingError("normals must be (M, 4, 3): one per quad corner")
        high = None if self.high_order is None else np.asarray(self.high_order, dtype=np.int64)
        if high is not None:
            if high.ndim != 2 or high.shape[0] != len(quads) or high.shape[1] not in (4, 5):
                raise MeshingError(f"high_order must be (M, 4) or (M, 5) for {len(quads)} quads, got {high.shape}")
            if len(high) and (high.min() < 0 or high.max() >= len(pts)):
                raise MeshingError("high_order refers to nodes that do not exist")
        for name, val in (("points", pts), ("quads", quads), ("face_ids", fids), ("normals", nrm), ("high_order", high)):
            if val is not None:
                val.setflags(write=False)
            object.__setattr__(self, name, val)
        object.__setattr__(self, "face_names", _checked_face_names(self.face_names))
        object.__setattr__(self, "body_names", _checked_body_names(self.body_names))

    # -- derived connectivity ---------------------------------------------------------------
    @cached_property
    def edges(self) -> np.ndarray:
        """``(E, 2)`` unique undirected edges, sorted node ids."""
        return np.unique(np.sort(self._half_edges, axis=1), axis=0)

    @cached_property
    def _half_edges(self) -> np.ndarray:
        return np.stack([self.quads, np.roll(self.quads, -1, axis=1)], axis=-1).reshape(-1, 2)

    @cached_property
    def edge_use(self) -> np.ndarray:
        """``(E,)`` number of quads using each of :attr:`edges`."""
        e = np.sort(self._half_edges, axis=1)
        _, counts = np.unique(e, axis=0, return_counts=True)
        return counts

    @property
    def boundary_edges(self) -> np.ndarray:
        """``(B, 2)`` edges used by one quad only."""
        return self.edges[self.edge_use == 1]

    @property
    def order(self) -> int:
        """1 for 4-node quads, 2 for quad8 and quad9 (:attr:`high_order`)."""
        return 1 if self.high_order is None else 2

    @property
    def cell_type(self) -> str:
        """``"quad"``, ``"quad8"`` or ``"quad9"``: meshio's (and VTK's) name of the elements."""
        return "quad" if self.high_order is None else f"quad{4 + self.high_order.shape[1]}"

    @property
    def elements(self) -> np.ndarray:
        """``(M, 4)``, ``(M, 8)`` or ``(M, 9)`` node ids of each element: the corners, then the
        second-order nodes (Gmsh's, VTK's and Abaqus's order)."""
        return self.quads if self.high_order is None else np.hstack([self.quads, self.high_order])

    @property
    def is_planar(self) -> bool:
        return self.normals is None and bool(np.all(self.points[:, 2] == 0))

    def face_quality(self) -> dict[int, dict[str, float]]:
        """:meth:`quality` per face id."""
        sj = self.scaled_jacobian()
        out = {}
        for f in np.unique(self.face_ids):
            s = quality_summary(sj[self.face_ids == f])
            s["quads"] = int((self.face_ids == f).sum())
            out[int(f)] = s
        return out

    def faces_named(self, name: str) -> tuple[int, ...]:
        """Sorted ids of the faces the CAD called ``name``: the faces with that name of their
        own and the faces of the bodies with that name (empty where there are none)."""
        faces = {f for f, n in self.face_names.items() if n == name}
        faces.update(self.body_names.get(name, ()))
        return tuple(sorted(faces))

    # -- quality ----------------------------------------------------------------------------
    def scaled_jacobian(self) -> np.ndarray:
        """``(M,)`` scaled Jacobian of each quad (3D: along the surface normal at each corner;
        without normals, along each quad's own normal). A second-order quad's is its smallest
        at the 3 x 3 Gauss points (:func:`dmsh_cad.order2.gauss_scaled_jacobian`)."""
        if self.high_order is not None:
            from .order2 import gauss_scaled_jacobian

            return gauss_scaled_jacobian(self.points, self.elements, self.normals)
        if self.normals is not None:
            return scaled_jacobian_3d(self.points, self.quads, self.normals)
        if np.all(self.points[:, 2] == 0):
            return scaled_jacobian(self.points[:, :2], self.quads)
        # a surface mesh read from a file has no CAD normals: each quad's own normal (the cross
        # product of its diagonals) stands in at its four corners
        p = self.points[self.quads]
        n = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
        n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
        return scaled_jacobian_3d(self.points, self.quads, np.repeat(n[:, None], 4, axis=1))

    def quality(self) -> dict[str, float]:
        """Scaled-Jacobian summary: ``min``, ``mean``, ``var``, ``below_0.3`` (share), ``quads``,
        and the structure: ``irregular``, the share of interior nodes (nodes not on an open
        boundary) whose valence is not 4."""
        out = quality_summary(self.scaled_jacobian())
        out["quads"] = int(len(self.quads))
        out["irregular"] = irregular_share(self.quads)
        return out

    def validate(self, *, closed: bool = False, tol: float | None = None) -> QuadMesh:
        """Check the mesh and return it; raise :class:`MeshingError` saying what is wrong.

        Checks: at least one quad, no repeated node in a quad, every edge in at most two quads
        (exactly two when ``closed``), no inverted quad (scaled Jacobian > 0), and no two
        distinct nodes of one connected piece closer than ``tol`` (default 1e-9 of the
        bounding-box diagonal; touching bodies of an assembly may share positions). A
        second-order mesh: each edge's mid node shared by the quads on both sides and by no
        other edge (:func:`dmsh_cad.order2.check_high_order`), no fold at a Gauss point.

        A mesh made with ``on_error="skip"`` lacks its skipped faces
        (``info["skipped_faces"]``): with ``closed`` the edges along their boundaries
        (``info["skipped_edges"]``) are open as they must be, and are not counted as a crack;
        any other open edge is, and the message says how many open edges the skipped faces
        explain.
        """
        if len(self.quads) == 0:
            raise MeshingError("the mesh has no quads")
        s = np.sort(self.quads, axis=1)
        if np.any(s[:, 1:] == s[:, :-1]):
            raise MeshingError("a quad repeats a node")
        over = self.edge_use > 2
        if over.any():
            # allowed only along the non-manifold edges of the CAD model the mesh came from
            allowed = np.sort(np.asarray(self.info.get("nonmanifold_edges", []), dtype=np.int64).reshape(-1, 2), axis=1)
            extra = self.edges[over]
            if len(allowed):
                known = {tuple(r) for r in allowed.tolist()}
                extra = np.array([r for r in extra.tolist() if tuple(r) not in known]).reshape(-1, 2)
            if len(extra):
                raise MeshingError(f"{len(extra)} edges are shared by more than two quads")
        if closed and np.any(self.edge_use == 1):
            open_edges = self.edges[self.edge_use == 1]
            skipped = np.sort(np.asarray(self.info.get("skipped_edges", []), dtype=np.int64).reshape(-1, 2), axis=1)
            known = {tuple(r) for r in skipped.tolist()}
            cracks = [r for r in open_edges.tolist() if tuple(r) not in known]
            if cracks:
                faces = [s["face"] for s in self.info.get("skipped_faces", [])]
                why = (
                    f" ({len(open_edges) - len(cracks)} more border the skipped faces {faces})"
                    if len(cracks) < len(open_edges) else ""
                )
                raise MeshingError(f"{len(cracks)} open edges on a closed shell{why}")
        if self.high_order is not None:
            from .order2 import check_high_order

            check_high_order(self)
        sj = self.scaled_jacobian()
        if sj.min() <= 0:
            raise MeshingError(f"{int((sj <= 0).sum())} inverted quads (min scaled Jacobian {sj.min():.3g})")
        used, pairs, tol = self._close_pairs(tol)
        if len(pairs):
            # separate bodies of an assembly may touch: only nodes of one connected piece count
            from scipy.sparse import coo_matrix
            from scipy.sparse.csgraph import connected_components

            e = self.edges
            g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(self.points),) * 2)
            _, comp = connected_components(g, directed=False)
            same = comp[used[pairs[:, 0]]] == comp[used[pairs[:, 1]]]
            if np.any(same):
                raise MeshingError(f"{int(same.sum())} pairs of distinct nodes closer than {tol:.3g}")
        return self

    def _close_pairs(self, tol: float | None) -> tuple[np.ndarray, np.ndarray, float]:
        """The used nodes, the pairs (indices into them) closer than ``tol`` (default 1e-9 of
        the bounding-box diagonal), and the tolerance."""
        from scipy.spatial import cKDTree

        used = np.unique(self.quads)
        p = self.points[used]
        tol = 1e-9 * float(np.linalg.norm(np.ptp(p, axis=0))) if tol is None else tol
        pairs = np.array(sorted(cKDTree(p).query_pairs(tol)), dtype=np.int64).reshape(-1, 2)
        return used, pairs, tol

    def coincident_nodes(self, tol: float | None = None) -> int:
        """How many nodes lie within ``tol`` (default 1e-9 of the bounding-box diagonal) of
        another node: the interface of touching bodies meshed once per body and left apart
        (``fragment=True`` in :func:`dmsh_cad.mesh_step` shares it instead). Touching faces whose
        nodes do not coincide are not counted."""
        _, pairs, _ = self._close_pairs(tol)
        return int(len(np.unique(pairs)))

    # -- transforms and output --------------------------------------------------------------
    def scaled(self, factor: float) -> QuadMesh:
        """A copy with coordinates multiplied by ``factor``."""
        return QuadMesh(
            self.points * factor, self.quads, self.face_ids, self.normals, dict(self.info),
            self.face_names, self.body_names, self.high_order,
        )

    def to_pyvista(self):
        """A ``pyvista.PolyData`` of the quads, with cell arrays ``scaled_jacobian`` and
        ``face_id`` (needs pyvista: :func:`dmsh_cad.viz.to_pyvista`)."""
        from .viz import to_pyvista

        return to_pyvista(self)

    def to_meshio(self):
        """A ``meshio.Mesh`` of the quads, with the cell data the files carry (``face_id``,
        ``scaled_jacobian``, Gmsh's physical and geometrical tags)."""
        from .io import _to_meshio

        return _to_meshio(self)

    def _repr_png_(self) -> bytes | None:
        """What a Jupyter notebook shows: an off-screen 800x600 PyVista picture coloured by
        quality, or ``None`` (the text repr) where no picture can be rendered."""
        try:
            from .viz import png_bytes

            return png_bytes(self)
        except Exception:  # a missing pyvista or GL must not break a notebook cell
            return None

    def write(self, path: str | PathLike, **kwargs: Any) -> None:
        """Write through meshio, format by suffix, atomically (see :func:`dmsh_cad.io.write`)."""
        from .io import write

        write(self, path, **kwargs)


class _ReadOnlyDict(dict):
    """A dict that refuses changes, as the mesh's arrays do (and pickles, unlike a
    ``MappingProxyType``)."""

    def _refuse(self, *args: Any, **kwargs: Any) -> None:
        raise TypeError("the names of a QuadMesh are read-only")

    __setitem__ = __delitem__ = __ior__ = clear = pop = popitem = setdefault = update = _refuse

    def __reduce__(self):
        return (type(self), (dict(self),))


def _checked_face_names(names: Mapping[int, str]) -> Mapping[int, str]:
    """A read-only copy of face id -> name, ids sorted; MeshingError where it is not one."""
    try:
        items = sorted((_face_id(k), v) for k, v in dict(names).items())
    except (TypeError, ValueError) as exc:
        raise MeshingError(f"face_names must map face ids to names: {exc}") from None
    if any(not isinstance(v, str) or not v for _, v in items):
        raise MeshingError("face_names must map face ids to non-empty strings")
    return _ReadOnlyDict(items)


def _checked_body_names(names: Mapping[str, Any]) -> Mapping[str, tuple[int, ...]]:
    """A read-only copy of body name -> sorted face ids; MeshingError where it is not one."""
    try:
        out = {k: tuple(sorted({_face_id(f) for f in v})) for k, v in dict(names).items()}
    except (TypeError, ValueError) as exc:
        raise MeshingError(f"body_names must map names to face ids: {exc}") from None
    if any(not isinstance(k, str) or not k for k in out):
        raise MeshingError("body_names must have non-empty string keys")
    return _ReadOnlyDict(out)


def _face_id(k: Any) -> int:
    if isinstance(k, bool) or int(k) != k or k < 0:
        raise ValueError(f"{k!r} is not a face id")
    return int(k)
