"""Reading and writing: meshes by suffix, 2D domains from JSON.

Most formats go through meshio. Two are written here, because meshio's writers give files their
clients cannot use: ``.msh`` (Gmsh 4.1 with an entity per CAD face, curve and point entities
for the nodes on CAD edges and vertices, a physical group per group of faces) and ``.inp``
(Abaqus / CalculiX shell elements, coordinates a solver's fields hold, an element and a node
set per group of faces). The groups are the CAD's names of faces and bodies, ``face_<i>`` for
a face without one (:mod:`dmsh_cad.groups`).

Every write goes to a temporary file in the target folder first and is renamed over the target
only when complete, so a failed write never leaves a half-written file behind.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Literal

import numpy as np

from .errors import GeometryError, OptionError
from .groups import FaceGroup, face_groups

if TYPE_CHECKING:
    from .mesh import QuadMesh

__all__ = [
    "write",
    "read",
    "read_domain",
    "SUFFIXES",
    "InpElement",
    "MeshEntities",
    "mesh_entities",
    "msh_physical_tags",
    "vtu_names",
]

#: suffix -> meshio file format
SUFFIXES = {
    ".vtu": "vtu",
    ".vtk": "vtk",
    ".msh": "gmsh",
    ".inp": "abaqus",
    ".obj": "obj",
    ".xdmf": "xdmf",
    ".ply": "ply",
    ".stl": None,  # triangles only: refused below
}


def _to_meshio(mesh: QuadMesh):
    import meshio

    fids = mesh.face_ids
    return meshio.Mesh(
        mesh.points,
        [(mesh.cell_type, mesh.elements)],
        cell_data={
            "face_id": [fids],
            "scaled_jacobian": [mesh.scaled_jacobian()],
            "gmsh:physical": [fids + 1],
            "gmsh:geometrical": [fids + 1],
        },
    )


def vtu_names(mesh: QuadMesh) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The CAD's names as a .vtu holds them: ``(name_id, field_data)``.

    ``name_id`` is ``(M,)`` int64, per quad the index of its face's name (-1: the face has
    none); ``field_data`` maps ``"name:<name>"`` to ``[index]`` and ``"body:<name>"`` to the
    sorted face ids of a named body (names made safe as ``"field"`` names,
    :mod:`dmsh_cad.groups`). Both empty-handed (all -1, ``{}``) for a mesh without names.
    """
    name_id = np.full(len(mesh.quads), -1, dtype=np.int64)
    field: dict[str, np.ndarray] = {}
    k = 0
    for g in face_groups(mesh, "field"):
        if g.kind == "named":
            name_id[np.isin(mesh.face_ids, g.faces)] = k
            field[f"name:{g.name}"] = np.array([k], dtype=np.int64)
            k += 1
        elif g.kind == "body":
            field[f"body:{g.name}"] = np.array(g.faces, dtype=np.int64)
    return name_id, field


def _add_vtu_field_data(path: str, field: dict[str, np.ndarray]) -> None:
    """Put ``field`` into the ``<FieldData>`` of the .vtu meshio wrote at ``path`` (meshio reads
    field data from a .vtu but does not write it): int64 arrays, in ASCII."""
    from xml.sax.saxutils import quoteattr

    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    at = text.find("<UnstructuredGrid>")
    if at < 0:
        raise GeometryError(f"cannot add names to {Path(path).name}: not the .vtu meshio writes")
    at += len("<UnstructuredGrid>")
    arrays = "".join(
        f'<DataArray type="Int64" Name={quoteattr(k)} NumberOfTuples="{len(v)}" format="ascii">'
        f"{' '.join(map(str, v.tolist()))}</DataArray>\n"
        for k, v in field.items()
    )
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(f"{text[:at]}\n<FieldData>\n{arrays}</FieldData>{text[at:]}")


def default_file_mode() -> int:
    """0666 less the process umask, as open() would give a new file."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write(mesh: QuadMesh, path: str | PathLike, **kwargs: Any) -> None:
    """Write ``mesh`` to ``path``; the suffix picks the format (see :data:`SUFFIXES`).

    Second-order meshes (:attr:`QuadMesh.high_order`) are written as such: quad8 or quad9
    cells (Gmsh types 16 and 10; VTK's quadratic and biquadratic quads), ``.inp`` elements
    S8R or S9R5 by default; ``.obj`` and ``.ply`` refuse them (a GeometryError) rather than
    drop their nodes.

    ``.msh`` is Gmsh 4.1 (ASCII): a surface entity (tag i + 1) per CAD face i, the nodes on
    CAD edges and vertices in curve and point entities (see :func:`mesh_entities`), and a
    physical group per group of faces (:mod:`dmsh_cad.groups`): ``face_<i>`` (tag i + 1) for a
    face without a name, one group for all the faces the CAD gave one name (tag: its lowest
    face + 1), and one per named body (tags after the faces'; its surfaces are in their face
    group too); it takes no options. ``.inp`` is an Abaqus / CalculiX mesh: shell elements
    (``element=``, one of :data:`InpElement` that fits the mesh's elements, default ``"S4"``,
    ``"S8R"`` for quad8, ``"S9R5"`` for quad9), coordinates as ``%.9e``, an
    ``*ELSET`` and an ``*NSET`` per group of faces, named as in the .msh but spelt as Abaqus
    names are. ``.vtu`` has ``face_id`` per quad and, where the CAD named faces or bodies,
    ``name_id`` and the names in its field data (:func:`vtu_names`). Other suffixes go through
    meshio, which takes ``kwargs`` (their cells carry ``face_id``, no names).

    Raises:
        GeometryError: unknown or unsupported suffix.
        OptionError: an ``element`` the ``.inp`` writer does not offer.
        TypeError: an option the format does not take.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    fmt = SUFFIXES.get(suffix)
    if fmt is None:
        raise GeometryError(
            f"cannot write {path.name!r}: supported suffixes are "
            + ", ".join(s for s, f in SUFFIXES.items() if f)
        )
    own = _WRITERS.get(fmt)
    if own is not None:
        options = own.check(mesh, **kwargs)  # before any file exists

        def dump(tmp: str) -> None:
            with open(tmp, "w", encoding="ascii", newline="\n") as f:
                own.write(mesh, f, **options)

    else:
        if fmt in ("obj", "ply") and mesh.order == 2:
            raise GeometryError(
                f"cannot write a second-order mesh ({mesh.cell_type}) as {suffix}: it holds first-order "
                "polygons only; use .msh, .inp, .vtu, .vtk or .xdmf"
            )
        m = _to_meshio(mesh)
        kwargs.setdefault("file_format", fmt)
        if fmt in ("obj", "ply"):
            m.cell_data = {}
        if fmt == "xdmf":
            kwargs.setdefault("data_format", "XML")  # no .h5 side file: one file, renamed atomically
        field: dict[str, np.ndarray] = {}
        if fmt == "vtu" and (mesh.face_names or mesh.body_names):
            name_id, field = vtu_names(mesh)
            m.cell_data["name_id"] = [name_id]

        def dump(tmp: str) -> None:
            m.write(tmp, **kwargs)
            if field:
                _add_vtu_field_data(tmp, field)

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = None
    try:  # from the temporary file's making on: an interrupt (SIGINT, a CLI's SIGTERM) removes it
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix, dir=path.parent)
        os.close(fd)
        dump(tmp)
        os.chmod(tmp, default_file_mode())  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        raise


# -- CAD entities recovered from the mesh ----------------------------------------------------
@dataclass(frozen=True)
class MeshEntities:
    """The nodes of a mesh sorted onto CAD vertices, edges and faces, as Gmsh files them.

    A *feature edge* is a mesh edge on a CAD edge: its quads lie on different faces, or it has
    one quad only (a free edge) or more than two (a non-manifold edge). Feature edges chain into
    curves; a curve ends at a node where the faces along it change or where other than two
    feature edges meet (a CAD vertex), and a closed chain with no such node gets its lowest node
    as its vertex. A node belongs to exactly one entity: a point, the inside of one curve, or the
    inside of a face (the face of the first quad that uses it).

    Attributes:
        point_nodes: ``(P,)`` int64 node of each point entity.
        curve_nodes: per curve, ``(k,)`` int64 nodes in order along it, both end nodes
            included (equal on a closed curve).
        curve_points: ``(C, 2)`` int64 point entity (index into ``point_nodes``) at the start
            and end of each curve.
        curve_faces: per curve, the sorted face ids it bounds (one for a free edge).
        node_dim: ``(N,)`` int64 dimension of the entity holding each node (0, 1 or 2).
        node_entity: ``(N,)`` int64 index of that entity: a point, a curve, or a face id.
    """

    point_nodes: np.ndarray
    curve_nodes: list[np.ndarray]
    curve_points: np.ndarray
    curve_faces: list[tuple[int, ...]]
    node_dim: np.ndarray
    node_entity: np.ndarray


def mesh_entities(mesh: QuadMesh) -> MeshEntities:
    """Sort the nodes of ``mesh`` onto points, curves and faces (see :class:`MeshEntities`).

    Found from the quads and their face ids alone: a seam edge of a periodic face, which has
    the same face on both sides, stays inside its face.
    """
    quads, fids = mesh.quads, mesh.face_ids
    n = len(mesh.points)
    half = np.stack([quads, np.roll(quads, -1, axis=1)], axis=-1).reshape(-1, 2)
    half_face = np.repeat(fids, 4)
    edges, inv, use = np.unique(np.sort(half, axis=1), axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    fmin = np.full(len(edges), np.iinfo(np.int64).max)
    fmax = np.full(len(edges), np.iinfo(np.int64).min)
    np.minimum.at(fmin, inv, half_face)
    np.maximum.at(fmax, inv, half_face)
    feature = (use != 2) | (fmin != fmax)
    fe = np.flatnonzero(feature)
    on = feature[inv]
    pairs = np.unique(np.column_stack([inv[on], half_face[on]]), axis=0)  # (edge, face), sorted
    sig: dict[int, tuple[int, ...]] = {}
    for e, f in pairs.tolist():
        sig[e] = (*sig.get(e, ()), f)

    at: dict[int, list[int]] = {}  # node -> its feature edges
    for e in fe.tolist():
        a, b = edges[e].tolist()
        at.setdefault(a, []).append(e)
        at.setdefault(b, []).append(e)
    corner = {v for v, es in at.items() if len(es) != 2 or sig[es[0]] != sig[es[1]]}

    point_of: dict[int, int] = {}
    edge_curve = np.full(len(edges), -1, dtype=np.int64)
    curve_nodes: list[np.ndarray] = []
    curve_faces: list[tuple[int, ...]] = []
    seen: set[int] = set()

    def walk(start: int, e: int) -> None:
        """One curve: from a corner along edge ``e`` to the next corner."""
        curve_faces.append(sig[e])
        chain, v = [start], start
        while True:
            seen.add(e)
            edge_curve[e] = len(curve_nodes)
            a, b = edges[e].tolist()
            v = b if a == v else a
            chain.append(v)
            if v in corner:
                break
            e = at[v][0] if at[v][1] == e else at[v][1]
        for end in (chain[0], chain[-1]):
            point_of.setdefault(end, len(point_of))
        curve_nodes.append(np.array(chain, dtype=np.int64))

    for v in sorted(corner):
        for e in at[v]:
            if e not in seen:
                walk(v, e)
    for e in fe.tolist():  # closed chains without a corner start at their lowest node
        if e not in seen:
            v = int(edges[e, 0])  # edges are sorted: the first one left starts at its lowest
            corner.add(v)
            walk(v, e)

    node_dim = np.full(n, 2, dtype=np.int64)
    node_entity = np.full(n, int(fids[0]) if len(fids) else 0, dtype=np.int64)
    node_entity[quads[::-1].ravel()] = np.repeat(fids[::-1], 4)  # the first quad's face wins
    for c, chain in enumerate(curve_nodes):
        node_dim[chain[1:-1]] = 1
        node_entity[chain[1:-1]] = c
    if mesh.high_order is not None:  # a mid-edge node is on its edge's curve or inside its face
        mids = mesh.high_order[:, :4].reshape(-1)
        node_entity[mids] = half_face
        ec = edge_curve[inv]
        node_dim[mids[ec >= 0]] = 1
        node_entity[mids[ec >= 0]] = ec[ec >= 0]
        if mesh.high_order.shape[1] == 5:
            node_entity[mesh.high_order[:, 4]] = fids
    point_nodes = np.array(sorted(point_of, key=point_of.get), dtype=np.int64)
    node_dim[point_nodes] = 0
    node_entity[point_nodes] = np.arange(len(point_nodes))
    curve_points = np.array(
        [[point_of[int(c[0])], point_of[int(c[-1])]] for c in curve_nodes], dtype=np.int64
    ).reshape(-1, 2)
    return MeshEntities(point_nodes, curve_nodes, curve_points, curve_faces, node_dim, node_entity)


# -- the writers of this module ---------------------------------------------------------------
def _bbox(xyz: np.ndarray) -> str:
    return " ".join(f"{v:.16g}" for v in (*xyz.min(axis=0), *xyz.max(axis=0)))


def msh_physical_tags(groups: list[FaceGroup]) -> list[int]:
    """The Gmsh physical tag of each of ``groups`` (:func:`dmsh_cad.groups.face_groups`): a
    face group's is its lowest face id + 1 (``face_<i>`` is tag i + 1, as before there were
    names), a body group's follows the highest face id + 1."""
    top = max((f for g in groups for f in g.faces), default=-1) + 1
    tags, k = [], 0
    for g in groups:
        if g.kind == "body":
            k += 1
            tags.append(top + k)
        else:
            tags.append(g.faces[0] + 1)
    return tags


def _write_msh41(mesh: QuadMesh, f: IO[str]) -> None:
    """Gmsh 4.1 ASCII: entities, nodes by entity, quads by face (see :func:`write`)."""
    pts, quads, fids = mesh.points, mesh.quads, mesh.face_ids
    ent = mesh_entities(mesh)
    faces = np.unique(fids)
    bounding: dict[int, list[int]] = {int(fc): [] for fc in faces}
    for c, fs in enumerate(ent.curve_faces):
        for fc in fs:
            bounding[fc].append(c + 1)
    groups = face_groups(mesh, "gmsh")
    tags = msh_physical_tags(groups)
    physical: dict[int, list[int]] = {int(fc): [] for fc in faces}  # face -> its groups' tags
    for g, tag in zip(groups, tags):  # face groups first: a reader taking one tag takes that
        for fc in g.faces:
            physical[fc].append(tag)
    f.write("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n")
    f.write(f"$PhysicalNames\n{len(groups)}\n")
    f.writelines(f'2 {tag} "{g.name}"\n' for g, tag in zip(groups, tags))
    f.write("$EndPhysicalNames\n$Entities\n")
    f.write(f"{len(ent.point_nodes)} {len(ent.curve_nodes)} {len(faces)} 0\n")
    for k, v in enumerate(ent.point_nodes):
        f.write(f"{k + 1} {' '.join(f'{x:.16g}' for x in pts[v])} 0\n")
    for c, chain in enumerate(ent.curve_nodes):
        a, b = ent.curve_points[c] + 1
        f.write(f"{c + 1} {_bbox(pts[chain])} 0 2 {a} {-b}\n")
    for fc in faces:
        bc, ph = bounding[int(fc)], physical[int(fc)]
        used = np.unique(mesh.elements[fids == fc])
        words = [f"{fc + 1} {_bbox(pts[used])}", str(len(ph)), *map(str, ph), str(len(bc)), *map(str, bc)]
        f.write(" ".join(words) + "\n")
    f.write("$EndEntities\n")

    # nodes: one block per entity that holds any (tags = index + 1, in mesh order within a block)
    order = np.lexsort((np.arange(len(pts)), ent.node_entity, ent.node_dim))
    key = ent.node_dim[order] * (len(pts) + int(faces.max(initial=0)) + 1) + ent.node_entity[order]
    cuts = np.flatnonzero(np.diff(key)) + 1
    blocks = np.split(order, cuts) if len(order) else []
    f.write(f"$Nodes\n{len(blocks)} {len(pts)} 1 {len(pts)}\n")
    for blk in blocks:
        dim, e = int(ent.node_dim[blk[0]]), int(ent.node_entity[blk[0]])
        f.write(f"{dim} {e + 1} 0 {len(blk)}\n")
        np.savetxt(f, blk + 1, fmt="%d")
        np.savetxt(f, pts[blk], fmt="%.17g")  # 17 digits: every float64 read back exactly
    f.write("$EndNodes\n")

    f.write(f"$Elements\n{len(faces)} {len(quads)} 1 {len(quads)}\n")
    tags = np.arange(1, len(quads) + 1)
    elements = mesh.elements
    etype = _MSH_TYPES[mesh.cell_type]
    for fc in faces:
        sel = fids == fc
        f.write(f"2 {fc + 1} {etype} {int(sel.sum())}\n")
        np.savetxt(f, np.column_stack([tags[sel], elements[sel] + 1]), fmt="%d")
    f.write("$EndElements\n")


#: the elements the .inp writer offers: for 4-node quads shells (S4 full, S4R reduced
#: integration) and membranes (M3D4 in Abaqus, SFM3D4 a surface element with no stiffness of
#: its own); for quad8 S8R (the default), S8, M3D8, M3D8R, SFM3D8; for quad9 S9R5 (the
#: default), M3D9, M3D9R. CalculiX has S4, S4R, S8 and S8R, no 9-node shell.
InpElement = Literal["S4", "S4R", "M3D4", "SFM3D4", "S8R", "S8", "M3D8", "M3D8R", "SFM3D8", "S9R5", "M3D9", "M3D9R"]
INP_ELEMENTS = {
    "quad": ("S4", "S4R", "M3D4", "SFM3D4"),
    "quad8": ("S8R", "S8", "M3D8", "M3D8R", "SFM3D8"),
    "quad9": ("S9R5", "M3D9", "M3D9R"),
}
#: Gmsh's element type of each cell type
_MSH_TYPES = {"quad": 3, "quad8": 16, "quad9": 10}
_SET_ROW = 10  # ids per set line: within CalculiX's 132 characters for 9-digit ids


def _msh_options(mesh: QuadMesh) -> dict[str, Any]:
    return {}


def _inp_options(mesh: QuadMesh, element: str | None = None) -> dict[str, Any]:
    offered = INP_ELEMENTS[mesh.cell_type]
    if element is None:
        return {"element": offered[0]}
    if element not in offered:
        raise OptionError(
            f"element must be one of {', '.join(offered)} for .inp of {mesh.cell_type} elements, got {element!r}"
        )
    return {"element": element}


def _write_ids(f: IO[str], ids: np.ndarray) -> None:
    for k in range(0, len(ids), _SET_ROW):
        f.write(", ".join(map(str, ids[k : k + _SET_ROW].tolist())) + "\n")


def _write_inp(mesh: QuadMesh, f: IO[str], element: str = "S4") -> None:
    """Abaqus / CalculiX input: nodes, elements, a set per group of faces (see :func:`write`)."""
    pts, quads, fids = mesh.points, mesh.elements, mesh.face_ids
    named = ""
    if mesh.face_names or mesh.body_names:
        named = ", or the CAD's name of the face, and one per named body"
    f.write(
        f"** dmsh-cad all-quad surface mesh: {len(pts)} nodes, {len(quads)} {element} elements,"
        f" {len(np.unique(fids))} faces\n"
        f"** sets: NALL, EALL and face_<i> (*ELSET and *NSET) for CAD face i{named}\n"
    )
    f.write("*NODE, NSET=NALL\n")
    np.savetxt(f, np.column_stack([np.arange(1, len(pts) + 1), pts]),
               fmt=["%d", "%.9e", "%.9e", "%.9e"], delimiter=", ")
    f.write(f"*ELEMENT, TYPE={element}, ELSET=EALL\n")
    np.savetxt(f, np.column_stack([np.arange(1, len(quads) + 1), quads + 1]), fmt="%d", delimiter=", ")
    for g in face_groups(mesh, "abaqus"):
        sel = np.flatnonzero(np.isin(fids, g.faces))
        f.write(f"*ELSET, ELSET={g.name}\n")
        _write_ids(f, sel + 1)
        f.write(f"*NSET, NSET={g.name}\n")
        _write_ids(f, np.unique(quads[sel]) + 1)


@dataclass(frozen=True)
class _Writer:
    """A format written by this module: ``check(**options)`` validates the options before any
    file is made and returns them; ``write(mesh, file, **options)`` writes text."""

    check: Callable[..., dict[str, Any]]
    write: Callable[..., None]


#: meshio format name -> writer of this module (the rest go through meshio)
_WRITERS: dict[str, _Writer] = {
    "gmsh": _Writer(_msh_options, _write_msh41),
    "abaqus": _Writer(_inp_options, _write_inp),
}


def read(path: str | PathLike) -> QuadMesh:
    """Read a quad mesh written by :func:`write` (or any meshio file holding quads, quad8 or
    quad9 cells: the last two as a second-order mesh)."""
    import meshio

    from .mesh import QuadMesh

    path = Path(path)
    if not path.is_file():
        raise GeometryError(f"no such file: {path}")
    try:
        m = meshio.read(path)
    except Exception as exc:  # meshio raises many kinds
        raise GeometryError(f"cannot read {path.name}: {exc}") from exc
    kinds = [t for t in ("quad9", "quad8", "quad") if any(c.type == t for c in m.cells)]
    if not kinds:
        raise GeometryError(f"{path.name} holds no quads")
    if len(kinds) > 1:
        raise GeometryError(f"{path.name} mixes {' and '.join(kinds)} elements: a QuadMesh has one kind")
    kind = kinds[0]
    blocks = [c for c in m.cells if c.type == kind]
    quads = np.concatenate([c.data for c in blocks])
    points = m.points
    try:
        tags = _msh41_node_tags(path) if path.suffix.lower() == ".msh" else None
    except (ValueError, IndexError):  # not laid out as Gmsh writes it: keep meshio's order
        tags = None
    if tags is not None and len(tags) == len(points) and np.array_equal(np.sort(tags), np.arange(len(tags))):
        # meshio keeps Gmsh's nodes in file order (grouped by entity): put them back in tag order
        points = np.empty_like(points)
        points[tags] = m.points
        quads = tags[quads]

    def quad_data(key: str) -> np.ndarray:
        return np.concatenate([d for c, d in zip(m.cells, m.cell_data[key]) if c.type == kind])

    fids = None
    if "face_id" in m.cell_data:
        fids = quad_data("face_id")
    elif "gmsh:geometrical" in m.cell_data:  # the surface entity: ours are face id + 1
        fids = quad_data("gmsh:geometrical") - 1
    elif "gmsh:physical" in m.cell_data:
        fids = quad_data("gmsh:physical") - 1
    face_names, body_names = {}, {}
    if fids is not None and "name_id" in m.cell_data:  # a .vtu of ours with names
        face_names, body_names = _names_from_field_data(fids, quad_data("name_id"), m.field_data)
    pts = points if points.shape[1] == 3 else np.column_stack([points, np.zeros(len(points))])
    high = quads[:, 4:] if kind != "quad" else None
    return QuadMesh(pts, quads[:, :4], fids, face_names=face_names, body_names=body_names, high_order=high)


def _names_from_field_data(fids: np.ndarray, name_id: np.ndarray, field: dict[str, np.ndarray]):
    """``(face_names, body_names)`` back from what :func:`vtu_names` wrote."""
    index = {int(np.asarray(v).reshape(-1)[0]): k[5:] for k, v in field.items() if k.startswith("name:")}
    face_names = {}
    for f, k in zip(fids.tolist(), name_id.tolist()):
        if k in index:
            face_names.setdefault(int(f), index[k])
    body_names = {
        k[5:]: np.asarray(v).reshape(-1).tolist() for k, v in field.items() if k.startswith("body:")
    }
    return face_names, body_names


def _msh41_node_tags(path: Path) -> np.ndarray | None:
    """``(N,)`` int64 tag - 1 of each node of an ASCII Gmsh 4.1 file, in file order; None for
    other versions and binary files."""
    with open(path, encoding="ascii", errors="replace") as f:
        if f.readline().strip() != "$MeshFormat" or f.readline().split()[:2] != ["4.1", "0"]:
            return None
        for line in f:
            if line.strip() == "$Nodes":
                break
        else:
            return None
        n_blocks = int(f.readline().split()[0])
        tags = []
        for _ in range(n_blocks):
            n = int(f.readline().split()[3])
            tags += [int(f.readline()) - 1 for _ in range(n)]
            for _ in range(n):
                f.readline()
    return np.array(tags, dtype=np.int64)


def read_domain(path: str | PathLike) -> tuple[np.ndarray, list[np.ndarray]]:
    """Read a 2D domain: ``(outer, holes)`` as float64 ``(n, 2)`` arrays.

    Accepts a JSON list of ``[x, y]`` points (one loop, as FreeMesh-RL writes them) or an object
    ``{"outer": [...], "holes": [[...], ...]}``. A closing point equal to the first is dropped.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise GeometryError(f"no such file: {path}") from None
    except (OSError, ValueError) as exc:
        raise GeometryError(f"cannot read {path.name} as a JSON domain: {exc}") from exc

    from .planar import as_loop  # one parser for loops, closing repeat dropped

    def loop(obj) -> np.ndarray:
        return as_loop(obj, path.name)

    if isinstance(data, dict):
        if "outer" not in data:
            raise GeometryError(f"{path.name}: a domain object needs an 'outer' loop")
        return loop(data["outer"]), [loop(h) for h in data.get("holes", [])]
    return loop(data), []
