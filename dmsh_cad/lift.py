"""The lift stage: a block's planar mesh onto its face's surface.

Frame -> UV -> surface; REVERSED faces (and frames that turn the loop's sense) re-wound; quads
below :data:`REPAIR_BELOW` in 3D repaired by moving their nodes in the block's frame, scored in
3D. At a pole or apex the surface has no normal: there each quad is judged along its own normal.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import occ_bridge as ob
from agents.geometry.smoothing import node_quads, smooth

from .blocks import Block, FanCap
from .errors import DmshError, MeshingError
from .frames import fan_quads
from .quality3d import fill_pole_normals, sj3

__all__ = ["Lifted", "lift_block", "lift_blocks", "lift_fan", "REPAIR_BELOW"]

#: after mapping a block onto its surface, nodes of quads whose 3D scaled Jacobian is below this
#: are moved (in the block's frame, scored in 3D)
REPAIR_BELOW = 0.5
#: a polished block (:func:`dmsh_cad.planar.polish`) of a UV frame whose 3D minimum is below
#: this is lifted unpolished as well, and the higher minimum kept (:func:`lift_blocks`; the
#: blocks of other frames always are)
POLISH_CHECK_BELOW = 0.6

Lift = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True, eq=False)
class Lifted:
    """A block's mesh on its surface, in the block's local numbering (boundary nodes first).

    Attributes:
        quads: ``(m, 4)`` local quads, counter-clockwise seen from outside.
        xyz: ``(k, 3)`` local nodes; the first ``nb`` are the block's boundary nodes.
        normals: ``(m, 4, 3)`` surface normal at each corner.
        nb: the number of boundary nodes.
    """

    quads: np.ndarray
    xyz: np.ndarray
    normals: np.ndarray
    nb: int

    def min_quality(self) -> float:
        return float(sj3(self.xyz, self.normals, self.quads).min())


def pole_vertices(model: ob.BRepModel, face: int) -> set[int]:
    """The vertices of the face's degenerate edges (its poles and apexes)."""
    return {model.edges[ei].vertices[0] for w in model.faces[face].wires for ei, _ in w if model.edges[ei].degenerate}


def _frame_lift(model: ob.BRepModel, block: Block, xy: np.ndarray, quads: np.ndarray, edge_xyz: np.ndarray):
    """``(quads, c2, xyz, nrm, pinned, lift)`` for the block's frame: the re-wound quads, the
    planar nodes, their 3D points and normals, nodes pinned to poles, and frame -> (xyz, n)."""
    face, nb = block.face, len(block.points)
    uv_b, xyz_b = block.uv, edge_xyz[block.ids]
    a, b = block.frame_a, block.frame_b
    if block.frame == "uv":
        q = quads[:, ::-1] if model.faces[face].reversed else quads
        c2 = np.concatenate([uv_b, np.linalg.solve(a, xy[nb:].T).T])
        xyz = np.concatenate([xyz_b, ob.uv_to_xyz(model, face, c2[nb:])])
        return q, c2, xyz, ob.surface_normals(model, face, c2), [], lambda c: (ob.uv_to_xyz(model, face, c), ob.surface_normals(model, face, c))
    if block.frame in ("polar", "band"):
        q = quads[:, ::-1] if model.faces[face].reversed != (a.orient < 0) else quads
        uv_i = a.to_uv(xy[nb:])
        xyz = np.concatenate([xyz_b, ob.uv_to_xyz(model, face, uv_i)])
        nrm = ob.surface_normals(model, face, np.concatenate([uv_b, uv_i]))

        def lift(c):
            uv = a.to_uv(c)
            return ob.uv_to_xyz(model, face, uv), ob.surface_normals(model, face, uv)

        return q, xy.copy(), xyz, nrm, [], lift
    # the plane frame of a flattened face already faces outward
    xy, pinned = pin_poles(model, face, a, b, xy, quads, nb, set(block.ids.tolist()))
    poles = pole_vertices(model, face)
    pinned = pinned + [i for i, g in enumerate(block.ids) if g in poles]
    xyz_i, uv_i = ob.lift_to_face(model, face, a, b, xy[nb:])
    xyz = np.concatenate([xyz_b, xyz_i])
    nrm = ob.surface_normals(model, face, np.concatenate([uv_b, uv_i]))

    def lift(c):
        x, uv = ob.lift_to_face(model, face, a, b, c)
        return x, ob.surface_normals(model, face, uv)

    return quads, xy.copy(), xyz, nrm, pinned, lift


def lift_block(model: ob.BRepModel, block: Block, xy: np.ndarray, quads: np.ndarray, edge_xyz: np.ndarray) -> Lifted:
    """A block's planar mesh (``xy`` ``(k, 2)`` with its boundary nodes first, ``quads``) on
    its face's surface, weak quads repaired in 3D. ``edge_xyz`` holds every sampled node by id."""
    nb = len(block.points)
    q, c2, xyz, nrm, pinned, lift = _frame_lift(model, block, xy, quads, edge_xyz)
    movable = np.ones(len(xy), dtype=bool)
    movable[:nb] = False
    movable[pinned] = False
    # at a pole or apex the surface has no normal: while repairing, each quad there is judged
    # along its own normal (NaN marks the node), in the result along the surface normal at the
    # quad's centre
    poles = pole_vertices(model, block.face)
    at_pole = [i for i, g in enumerate(block.ids) if g in poles] + list(pinned)
    nrm[at_pole] = np.nan
    repair_3d(q, c2, xyz, nrm, movable, lift, below=REPAIR_BELOW)
    corner_n = nrm[q]
    if at_pole:
        hit = np.isin(q, at_pole)
        rows = np.flatnonzero(hit.any(axis=1))
        _, cn = lift(c2[q[rows]].mean(axis=1))
        r_pos, c_idx = np.nonzero(hit[rows])
        corner_n[rows[r_pos], c_idx] = cn[r_pos]
    return Lifted(q, xyz, corner_n, nb)


def lift_fan(model: ob.BRepModel, fan: FanCap, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
    """A pole's cap: ``(quads, corner normals, block info)``, all nodes global already."""
    tc = time.perf_counter()
    q = fan_quads(fan.pole, fan.ring)
    p = xyz[q]
    # the surface's whole angle around the pole (2 pi s; under 2 pi at a cone's tip) is
    # shared by at least two quads: none beats sin(angle / 2) there
    a, b = p[:, 1] - p[:, 0], p[:, 3] - p[:, 0]
    total = float(np.arccos(np.clip((a * b).sum(1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1), -1, 1)).sum())
    rn = ob.surface_normals(model, fan.face, fan.ring_uv)
    g = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    if float(np.einsum("ij,j->", g, rn.mean(axis=0))) < 0:
        q = q[:, ::-1].copy()
    # corner normals: the surface's on the ring, the quad's own at the pole
    row = {k: i for i, k in enumerate(fan.ring)}
    idx = np.array([[row.get(int(v), -1) for v in quad] for quad in q])
    cn = np.where((idx >= 0)[..., None], rn[np.maximum(idx, 0)], np.nan)
    cn = fill_pole_normals(xyz, cn, q)
    sj = sj3(xyz, cn, q)
    info = {
        "method": "fan", "frame": "fan", "steps": len(q), "boundary_nodes": len(fan.ring) + 1,
        "min_quality": float(sj.min()), "mean_quality": float(sj.mean()),
        "min_quality_3d": float(sj.min()), "seconds": time.perf_counter() - tc, "tried": [],
        "pole_bound": float(np.sin(min(np.pi / 2, total / 2))),
    }
    return q, cn, info


def repair_3d(quads, c2, xyz, nrm, movable, lift: Lift, below: float = 0.2, sweeps: int = 3) -> None:
    """Move nodes in their 2D frame to lift the 3D quality of a face's worst quads.

    The planar mesh is valid in the face's 2D frame (scaled UV, or the flattening plane); where
    that frame is far from isometric (B-splines, steep flattened caps) a quad can still fold in
    3D. A compass search in 2D, scored by the 3D scaled Jacobian of the node's quads (points and
    normals from ``lift``), repairs those few nodes.

    Args:
        quads: ``(m, 4)`` local quads, counter-clockwise seen from outside.
        c2, xyz, nrm: ``(n, 2)``, ``(n, 3)``, ``(n, 3)`` local nodes (modified in place).
        movable: ``(n,)`` bool.
        lift: ``(k, 2) -> ((k, 3) points, (k, 3) normals)``.
    """
    if sj3(xyz, nrm, quads).min() >= below:
        return
    ptr, idx = node_quads(len(c2), quads)
    dirs = np.array([[np.cos(t), np.sin(t)] for t in np.linspace(0, 2 * np.pi, 8, endpoint=False)])
    for _ in range(sweeps):
        sj = sj3(xyz, nrm, quads)
        nodes = [i for i in np.unique(quads[sj < below]) if movable[i]]
        if not nodes:
            break
        for i in nodes:
            ring = quads[idx[ptr[i] : ptr[i + 1]]]
            sub = np.unique(ring)
            rq = np.searchsorted(sub, ring)
            P, N = xyz[sub].copy(), nrm[sub].copy()
            me = int(np.searchsorted(sub, i))
            best = sj3(P, N, rq).min()
            best_c = c2[i].copy()
            h = 0.25 * np.mean(np.linalg.norm(c2[sub] - c2[i], axis=1))
            # the eight candidates at once: eight copies of the ring, each with the node moved
            PC, NC = np.repeat(P[None], len(dirs), 0), np.repeat(N[None], len(dirs), 0)
            rqc = (rq[None] + (np.arange(len(dirs)) * len(sub))[:, None, None]).reshape(-1, 4)
            for _step in range(12):
                cands = best_c + h * dirs
                PC[:, me], NC[:, me] = lift(cands)
                vals = sj3(PC.reshape(-1, 3), NC.reshape(-1, 3), rqc).reshape(len(dirs), -1).min(axis=1)
                c = int(np.argmax(vals))
                if vals[c] > best + 1e-6:
                    best, best_c = vals[c], cands[c]
                else:
                    h *= 0.5
            if np.any(best_c != c2[i]):
                c2[i] = best_c
                x1, n1 = lift(best_c[None])
                xyz[i], nrm[i] = x1[0], n1[0]


def pin_poles(model, face, origin, frame, xy, quads, nb, on_boundary):
    """Put a node exactly on each interior pole/apex of a flattened face, then re-smooth.

    A quad that straddles an apex would fold over it once lifted onto the cone. A pole that is a
    corner of the face's boundary (a spherical corner patch) is a boundary node already.
    """
    poles = pole_vertices(model, face) - set(on_boundary)
    if not poles or len(xy) == nb:
        return xy, []
    xy = xy.copy()
    fixed = np.zeros(len(xy), dtype=bool)
    fixed[:nb] = True
    pinned = []
    for v in poles:
        p = (model.vertices[v] - origin) @ frame[:2].T
        free = np.flatnonzero(~fixed)
        if len(free) == 0:
            break
        k = free[np.argmin(np.linalg.norm(xy[free] - p, axis=1))]
        xy[k] = p
        fixed[k] = True
        pinned.append(int(k))
    return smooth(xy, quads, fixed), pinned


def lift_blocks(model: ob.BRepModel, blocks, results, order, edge_xyz: np.ndarray) -> list[tuple[Lifted, dict]]:
    """Every planar block's mesh onto its surface.

    "auto" judged each block in its 2D frame; where the frame is far from isometric the 3D
    quality can be much lower: then the methods after the one used get their turn (or, after
    the last one, the methods before it: a mesh that won in 2D may lose in 3D), and the best
    3D minimum is kept. MeshingError where a block has no planar mesh at all.
    """
    from .meshing import block_job, mesh_chunk
    from .planar import AUTO_ACCEPT

    out = []
    for block, (xy, quads, info) in zip(blocks, results):
        if xy is None:
            raise MeshingError(f"face {block.face} could not be meshed: {info['error']}")
        info = dict(info)
        raw = info.pop("unpolished", None)
        lifted = lift_block(model, block, xy, quads, edge_xyz)
        q3 = lifted.min_quality()
        if raw is not None and (q3 < POLISH_CHECK_BELOW or block.frame != "uv"):
            # the polish judged the mesh in its frame: on the surface the points before it may
            # have the higher minimum (the 3D repair lifts quads below REPAIR_BELOW, and a polish
            # that takes a quad just above it also takes it out of the repair's reach; the polar
            # and band frames keep angles, not lengths: a polar face of nist_ctc01 went 0.731 ->
            # 0.637 on the surface)
            alt = lift_block(model, block, raw[0], quads, edge_xyz)
            if alt.min_quality() > q3:
                info.update(polish=f"undone: 3D minimum {q3:.3f} after it", min_quality=raw[1], mean_quality=raw[2])
                lifted, q3 = alt, alt.min_quality()
        rest = list(order[order.index(info["method"]) + 1 :]) if info["method"] in order else []
        if not rest and info["method"] in order:
            rest = [m for m in order if m != info["method"]]
        if q3 < AUTO_ACCEPT and rest:
            ((xy2, quads2, info2),) = mesh_chunk([block_job(block, rest)])
            if xy2 is not None:
                alt = lift_block(model, block, xy2, quads2, edge_xyz)
                q3b = alt.min_quality()
                if q3b > q3:
                    info2 = dict(info2, tried=info.get("tried", []) + [f"{info['method']}: 3D minimum {q3:.3f}"])
                    lifted, info, q3 = alt, info2, q3b
        out.append((lifted, dict(info, min_quality_3d=q3)))
    return out


#: a cut face keeps its blocks when their 3D minimum reaches this, or the whole face's
KEEP_CUT_ABOVE = 0.6


def keep_better_whole(model, plans, blocks, lifted, order, edge_xyz, mesh_fn):
    """Where a cut face's blocks reach a 3D minimum below :data:`KEEP_CUT_ABOVE`, mesh the
    face whole on the same boundary nodes (``mesh_fn(blocks) -> results``) and keep that
    instead when its minimum is higher: a cut never makes a face worse than it was whole. A
    face that cannot be meshed or lifted whole keeps its blocks (the whole face is only an
    alternative: its failure is no failure of the model).

    Returns:
        ``(blocks, lifted)`` with such faces' blocks replaced by the whole face.
    """
    worst: dict[int, float] = {}
    for b, (lb, _info) in zip(blocks, lifted):
        worst[b.face] = min(worst.get(b.face, 1.0), lb.min_quality())
    whole = [p.whole for p in plans if p.whole is not None and worst.get(p.whole.face, 1.0) < KEEP_CUT_ABOVE]
    if not whole:
        return blocks, lifted
    better = {}
    for w, result in zip(whole, mesh_fn(whole)):
        try:
            ((lw, info),) = lift_blocks(model, [w], [result], order, edge_xyz)
        except (DmshError, ob.OccError):
            continue
        if lw.min_quality() > worst[w.face]:
            better[w.face] = (w, (lw, info))
    out_b, out_l = [], []
    for b, lb in zip(blocks, lifted):
        if b.face not in better:
            out_b.append(b)
            out_l.append(lb)
        elif better[b.face] is not None:  # the whole face, once, where its first block was
            w, (lw, info) = better[b.face]
            better[b.face] = None
            out_b.append(w)
            out_l.append((lw, dict(info, tried=info.get("tried", []) + [f"cut into blocks: 3D minimum {worst[w.face]:.3f}"])))
    return out_b, out_l
