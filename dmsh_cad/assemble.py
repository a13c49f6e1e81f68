"""The assemble stage: every block's quads into one mesh, by node id (never by distance).

Ids: the sampled vertex, edge and virtual nodes first (:mod:`dmsh_cad.sampling`), then each
ready patch's nodes, then each planar block's interior nodes, in block order. Nodes nothing uses
(seams and poles of flattened faces, edges only a skipped face had) are dropped at the end.

With ``on_error="skip"`` (:func:`dmsh_cad.surface.mesh_model`) the faces that could not be
meshed are left out: ``info["skipped_faces"]`` names them and why, ``info["skipped_edges"]``
holds the mesh edges along their boundaries, the edges :meth:`QuadMesh.validate` then knows to
be open.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

import occ_bridge as ob
from agents.geometry.quality import scaled_jacobian_3d

from .blocks import Block, Patch
from .errors import MeshingError
from .faces import wrap_occ
from .lift import Lifted
from .mesh import QuadMesh
from .sampling import EdgeSampling

__all__ = ["Pieces", "assemble", "nonmanifold_edges", "corner_bounds", "boundary_edges"]


@dataclass
class Pieces:
    """Quads with global ids, gathered stage by stage before the mesh is made."""

    next_id: int
    quads: list[np.ndarray] = field(default_factory=list)
    face_ids: list[np.ndarray] = field(default_factory=list)
    normals: list[np.ndarray] = field(default_factory=list)
    new_xyz: list[np.ndarray] = field(default_factory=list)
    blocks: list[dict] = field(default_factory=list)

    def add(self, face: int, quads: np.ndarray, corner_normals: np.ndarray, info: dict) -> None:
        """One block's quads (global node ids) into the mesh."""
        self.quads.append(quads)
        self.normals.append(corner_normals)
        self.face_ids.append(np.full(len(quads), face, dtype=np.int64))
        self.blocks.append(dict(info, face=face, quads=int(len(quads))))

    def add_patch(self, patch: Patch) -> None:
        """A ready patch (cubed sphere) with its own new nodes."""
        self.new_xyz.append(patch.xyz)
        sj = patch.sj
        self.add(patch.face, patch.quads + self.next_id, patch.normals[patch.quads], {
            "method": "cubed-sphere", "frame": "cubed-sphere", "made": "whole face", "steps": 0,
            "boundary_nodes": 0, "min_quality": float(sj.min()), "mean_quality": float(sj.mean()),
            "min_quality_3d": float(sj.min()), "seconds": patch.seconds, "tried": []})
        self.next_id += len(patch.xyz)

    def add_block(self, block: Block, lifted: Lifted, info: dict) -> None:
        """A planar block on its surface: boundary nodes by their ids, interior nodes new."""
        nb, xyz = lifted.nb, lifted.xyz
        self.new_xyz.append(xyz[nb:])
        local_to_global = np.empty(len(xyz), dtype=np.int64)
        local_to_global[:nb] = block.ids
        local_to_global[nb:] = np.arange(self.next_id, self.next_id + len(xyz) - nb)
        self.next_id += len(xyz) - nb
        self.add(block.face, local_to_global[lifted.quads], lifted.normals, dict(info, frame=block.frame, made=block.made))


def nonmanifold_edges(model: ob.BRepModel, sampling: EdgeSampling) -> list[list[int]]:
    """Mesh edges ``[a, b]`` along CAD edges that more than two face sides use (a non-manifold
    B-rep: three faces on an edge, a seam that is also another face's edge): more than two quads
    share them by construction, and :meth:`QuadMesh.validate` lets them."""
    out = []
    for e in model.edges:
        if e.degenerate:
            continue
        uses = sum(sum(1 for ei, _ in w if ei == e.index) for f in e.faces for w in model.faces[f].wires)
        if uses > 2:
            ids = [sampling.node_id((e.index, j)) for j in range(int(sampling.counts[e.index]) + 1)]
            out.extend([a, b] for a, b in zip(ids[:-1], ids[1:]))
    return out


def boundary_edges(model: ob.BRepModel, sampling: EdgeSampling, faces) -> list[list[int]]:
    """Mesh edges ``[a, b]`` (sampled node ids) along the CAD edges that bound ``faces``."""
    out, seen = [], set()
    for f in faces:
        for w in model.faces[f].wires:
            for ei, _ in w:
                if ei in seen or model.edges[ei].degenerate:
                    continue
                seen.add(ei)
                ids = [sampling.node_id((ei, j)) for j in range(int(sampling.counts[ei]) + 1)]
                out.extend([a, b] for a, b in zip(ids[:-1], ids[1:]))
    return out


def corner_bounds(model: ob.BRepModel, blocks: Sequence[dict]) -> dict[int, float]:
    """Per face, what the geometry allows: a corner of angle a < 90 degrees leaves some quad
    there with an angle of at most a, so no mesh of that face beats sin(a); a fan's pole
    bound counts too."""
    bound = {}
    for f in model.faces:
        angs = [a for _, a in wrap_occ(lambda f=f: ob.corner_angles(model, f.index)) if a < np.pi / 2]
        bound[f.index] = float(np.sin(min(angs))) if angs else 1.0
    for b in blocks:
        if "pole_bound" in b:
            bound[b["face"]] = min(bound[b["face"]], b["pole_bound"])
    return bound


def assemble(
    model: ob.BRepModel,
    sampling: EdgeSampling,
    edge_xyz: np.ndarray,
    pieces: Pieces,
    size: float,
    skipped: dict[int, str] | None = None,
) -> QuadMesh:
    """The one mesh: unused nodes dropped, quality bounds and the non-manifold edges recorded;
    MeshingError where a quad is folded on its surface.

    Args:
        skipped: with ``on_error="skip"``: face -> why it was not meshed (its pieces are not
            in ``pieces``). Faces with a folded quad join it, their quads dropped, instead of
            failing the mesh. ``info["skipped_faces"]`` lists them (``face``, ``kind``: its
            surface type, ``reason``), ``info["skipped_edges"]`` the mesh edges along their
            boundaries that the mesh still has.
    """
    points = np.concatenate([edge_xyz] + pieces.new_xyz)
    quads = np.concatenate(pieces.quads) if pieces.quads else np.zeros((0, 4), dtype=np.int64)
    face_ids = np.concatenate(pieces.face_ids) if pieces.face_ids else np.zeros(0, dtype=np.int64)
    normals = np.concatenate(pieces.normals) if pieces.normals else np.zeros((0, 4, 3))
    blocks = pieces.blocks
    if skipped is not None:
        # a face with a folded quad is left out like a face that failed
        for f in np.unique(face_ids[scaled_jacobian_3d(points, quads, normals) <= 0]).tolist():
            skipped.setdefault(int(f), f"face {f} has inverted quads once on its surface")
        keep = ~np.isin(face_ids, list(skipped))
        quads, face_ids, normals = quads[keep], face_ids[keep], normals[keep]
        blocks = [b for b in blocks if b["face"] not in skipped]
        if not len(quads):
            reasons = "; ".join(skipped[f] for f in sorted(skipped)[:3])
            raise MeshingError(f"no face could be meshed ({len(skipped)} skipped: {reasons}{' ...' if len(skipped) > 3 else ''})")
    # seams and poles of flattened faces leave unused nodes behind: drop them
    used = np.zeros(len(points), dtype=bool)
    used[quads.ravel()] = True
    nonmanifold = np.array(nonmanifold_edges(model, sampling), dtype=np.int64).reshape(-1, 2)
    open_edges = np.array(boundary_edges(model, sampling, sorted(skipped or ())), dtype=np.int64).reshape(-1, 2)
    open_edges = open_edges[used[open_edges].all(axis=1)]  # an edge no face kept is gone
    if not used.all():
        remap = np.cumsum(used) - 1
        points, quads = points[used], remap[quads]
        nonmanifold = remap[nonmanifold]
        open_edges = remap[open_edges]
    bound = corner_bounds(model, blocks)
    for b in blocks:
        b["corner_bound"] = bound[b["face"]]
    info = {
        "blocks": blocks,
        "faces": len(model.faces),
        "size": float(size),
        "quality_bound": min((v for f, v in bound.items() if f not in (skipped or ())), default=1.0),
        "edge_segments": sampling.counts.tolist(),
        "nonmanifold_edges": nonmanifold.tolist(),
        "skipped_faces": [
            {"face": f, "kind": model.faces[f].surface, "reason": skipped[f]} for f in sorted(skipped or ())
        ],
    }
    if skipped:
        info["skipped_edges"] = open_edges.tolist()
    mesh = QuadMesh(points, quads, face_ids, normals=normals, info=info,
                    face_names=model.names.faces, body_names=model.names.bodies)
    # a mesh with a folded quad is not handed back as if it were fine
    bad = np.unique(mesh.face_ids[mesh.scaled_jacobian() <= 0])
    if len(bad):
        names = ", ".join(f"{int(k)} ({model.faces[int(k)].surface})" for k in bad[:8])
        raise MeshingError(
            f"{len(bad)} face(s) have inverted quads once on their surface: {names}"
            f"{' ...' if len(bad) > 8 else ''} (no planar frame of theirs maps onto the surface without folding)"
        )
    return mesh
