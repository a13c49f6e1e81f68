"""The surface pipeline: a B-rep shape to one conforming all-quad mesh.

Sizing -> parity -> each edge sampled once, graded by the size field (global node ids) -> per
face one block or more, each in a planar frame (scaled UV, a conformal band or polar frame, caps
and a band cut at a pole, the plane across the mean normal; :mod:`dmsh_cad.frames`), meshed by
the planar pipeline (blocks in a process pool); whole spheres as cubed spheres -> back onto the
surface, REVERSED faces re-wound, weak quads repaired in 3D -> one mesh whose shared nodes are
shared by id, never merged by distance.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from os import PathLike
from typing import Any

import numpy as np

import occ_bridge as ob
from agents.geometry.loops import loop_defects, signed_area

from .errors import GeometryError, MeshingError, OptionError
from .frames import (
    BandFrame,
    PolarFrame,
    closed_face_quads,
    fan_quads,
    is_closed_face,
    periodic_axis,
    split_at_poles,
)
from .mesh import QuadMesh
from .parity import fix_parity
from .planar import AUTO_ACCEPT, AUTO_ORDER, METHOD_NAMES, METHODS, Method, run_methods_many
from .sizing import default_size, edge_segments, match_strip_sides, node_fractions, wire_minimum

__all__ = ["mesh_step", "mesh_shape", "mesh_model"]

#: a periodic face whose circumference changes by more than this factor along it is meshed in
#: its conformal band frame (:class:`dmsh_cad.frames.BandFrame`), else in affinely scaled UV
BAND_SPREAD = 1.25
#: after mapping a block onto its surface, nodes of quads whose 3D scaled Jacobian is below this
#: are moved (in the block's frame, scored in 3D)
REPAIR_BELOW = 0.5


def _mesh_face_2d(job: tuple) -> tuple:
    """Mesh one face's scaled UV region."""
    return _mesh_faces_2d([job])[0]


def _mesh_faces_2d(jobs: list) -> list:
    """Worker: mesh a chunk of faces' scaled UV regions, the agent's faces in one batch. Runs in
    a subprocess; numpy only."""
    order = jobs[0][3] if jobs else ()
    outs = run_methods_many([(points, loops) for _, points, loops, _ in jobs], order)
    res = []
    for (face, *_), r in zip(jobs, outs):
        if isinstance(r, MeshingError):
            res.append((face, None, None, {"error": str(r)}))
        else:
            res.append((face, *r))
    return res


def _metric_frame(model: ob.BRepModel, face: int, uv: np.ndarray) -> np.ndarray:
    """2x2 matrix A with ``A @ duv`` about as long as the 3D step (mean metric of the face)."""
    G = ob.surface_metric(model, face, uv).mean(axis=0)
    try:
        L = np.linalg.cholesky(G)
    except np.linalg.LinAlgError:
        scale = np.sqrt(max(np.trace(G) / 2.0, 1e-300))
        return np.eye(2) * scale
    return L.T


def mesh_model(
    model: ob.BRepModel,
    size: float | None = None,
    *,
    method: Method = "auto",
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    counts: np.ndarray | None = None,
) -> QuadMesh:
    """Mesh every face of an extracted model into one conforming all-quad mesh.

    Args:
        model: from :func:`occ_bridge.extract_model`.
        size: global target edge length (default: 1/25 of the bounding-box diagonal).
        method: as in :func:`dmsh_cad.mesh_polygon`, per face.
        workers: processes for the per-face meshing (default: all cores; 1 = serial).
        progress: called as ``progress(done, total)`` after each chunk of blocks (a face is
            one block, or more where it is cut at its poles).
        counts: segment count per edge to start from instead of :func:`edge_segments`
            (parity is still fixed).
    """
    if method not in METHOD_NAMES:
        raise OptionError(f"unknown method {method!r}: use {', '.join(METHOD_NAMES)}")
    order = [m for m in AUTO_ORDER if m in METHODS] if method == "auto" else [method]
    if any(m not in METHODS for m in order):
        raise MeshingError(f"method {method!r} is not available in this build")
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    if size is None:
        size = default_size(model)
    if not (np.isfinite(size) and size > 0):
        raise OptionError(f"size must be a positive number, got {size!r}")
    if counts is None:
        n0, spacing = edge_segments(model, size, return_spacing=True)
    else:
        n0, spacing = wire_minimum(model, counts), {}
    n = fix_parity(model, n0)
    n, matched = match_strip_sides(model, n)
    if matched:
        n = fix_parity(model, n, frozen=matched)
    for e in matched:  # a strip's sides are matched node for node: evenly spaced
        spacing.pop(e, None)
    timings["sizing+parity"] = time.perf_counter() - t0

    # every edge sampled once: vertex nodes, then each edge's interior nodes
    t = time.perf_counter()
    V = len(model.vertices)
    off = np.zeros(len(model.edges) + 1, dtype=np.int64)
    off[0] = V
    params, xyz_parts = {}, [model.vertices]
    for e in model.edges:
        sp = spacing.get(e.index)
        tt, xyz = ob.sample_edge(model, e.index, int(n[e.index]), None if sp is None else node_fractions(sp, int(n[e.index])))
        params[e.index] = tt
        xyz_parts.append(xyz[1:-1])
        off[e.index + 1] = off[e.index] + len(tt) - 2

    virtual: list[np.ndarray] = []  # nodes of cuts inside faces (split_at_poles), after the edges'

    def gid(key: tuple) -> int:
        ei, j = key
        if ei == "v":
            return int(off[-1] + j)
        if j == 0:
            return model.edges[ei].vertices[0]
        if j == n[ei]:
            return model.edges[ei].vertices[1]
        return int(off[ei] + j - 1)

    edge_xyz = np.concatenate(xyz_parts)

    # per face, one block or more, each with its planar frame: UV loops in a metric-scaled
    # frame; for a face with one pole or apex its polar frame; for a face whose polar frame
    # would be poor, caps in polar frames and the band between in UV; else (a pole on a face
    # without seam) its 3D boundary projected on the plane across its mean normal
    jobs, frames, closed, block_face, fans = [], {}, [], [], []

    def prepare(face, kind, a, b, loops, to2d):
        """A block's planar loops (or GeometryError where they are not simple there)."""
        pts, idx, start = [], [], 0
        for k, (uv, ks) in enumerate(loops):
            x = to2d(uv, ks)
            if d := loop_defects(x):
                raise GeometryError(f"face {face} ({model.faces[face].surface}), wire {k}: {d[0]} in its {kind} frame")
            pts.append(x)
            ids = np.arange(start, start + len(x))
            start += len(x)
            if (signed_area(x) > 0) != (k == 0):
                ids = ids[::-1].copy()
            idx.append(ids)
        if start % 2:
            raise GeometryError(f"face {face} has an odd boundary node count after parity")
        return (face, kind, a, b, loops, np.concatenate(pts), idx)

    def register(prepared):
        for face, kind, a, b, loops, pts, idx in prepared:
            bid = len(block_face)
            block_face.append(face)
            frames[bid] = (kind, a, b, loops)
            jobs.append((bid, pts, idx, order))

    def uv_block(face, loops):
        uv_all = np.concatenate([uv for uv, _ in loops])
        axis = periodic_axis(model, face, loops)
        if axis is not None:
            # a band whose circumference changes along it: its conformal frame
            b = model.faces[face].uv_bounds
            lo, hi = (b[0], b[1]) if axis == 0 else (b[2], b[3])
            along = uv_all[:, 1 - axis]
            bf = _wrap(lambda: BandFrame.build(model, face, axis, lo, hi - lo, along.min(), along.max()))
            if bf is not None and bf.spread > BAND_SPREAD:
                try:
                    return prepare(face, "band", bf, None, loops, lambda uv, ks, bf=bf: bf.to_xy(uv))
                except GeometryError:
                    pass  # the affine frame below
        A = _metric_frame(model, face, uv_all)
        return prepare(face, "uv", A, None, loops, lambda uv, ks, A=A: uv @ A.T)

    def polar_block(face, pf, loops):
        return prepare(face, "polar", pf, None, loops, lambda uv, ks, pf=pf: pf.to_xy(uv))

    def flat_block(face, loops):
        loops = _without_seams(model, loops)
        frame = _plane_frame(_wrap(lambda: ob.face_mean_normal(model, face)))
        xyz_b = edge_xyz[[gid(k) for _, ks in loops for k in ks]]
        origin = xyz_b.mean(axis=0)
        return prepare(
            face, "flat", origin, frame, loops,
            lambda uv, ks, o=origin, fr=frame: (edge_xyz[[gid(k) for k in ks]] - o) @ fr[:2].T,
        )

    def register_split(face, split):
        """The band of :func:`split_at_poles` as a planar block (GeometryError where its loops
        are not simple) and each cap as a fan; the cut's nodes get global ids."""
        caps, band, cut_uv = split
        base = len(virtual)

        def renum(ks):
            return [("v", base + j) if ei == "v" else (ei, j) for ei, j in ks]

        band_block = uv_block(face, [(uv, renum(ks)) for uv, ks in band])
        virtual.extend(ob.uv_to_xyz(model, face, cut_uv))
        register([band_block])
        for pole_key, ring, ring_uv in caps:
            fans.append((face, pole_key, renum(ring), ring_uv))

    for f in model.faces:
        loops = ob.face_uv_loops(model, f.index, params)
        if is_closed_face(model, f.index):
            # a whole sphere: a cubed sphere cast on it, unless that is poor (a long or
            # non-star-shaped closed face): then fans at its poles and a band between
            tc = time.perf_counter()
            cs = _wrap(lambda f=f: closed_face_quads(model, f.index, size))
            cs_sj = _sj3(cs[0], cs[2], cs[1])
            cs = (*cs[:3], cs_sj, time.perf_counter() - tc)
            split = None
            if cs_sj.min() < AUTO_ACCEPT:
                split = _wrap(lambda f=f, loops=loops: split_at_poles(model, f.index, loops, size))
            try:
                if split is not None:
                    register_split(f.index, split)
                    continue
            except GeometryError:
                pass
            closed.append((f.index, cs))
            continue
        poles = any(model.edges[ei].degenerate for w in f.wires for ei, _ in w)
        # the frames to try, best first; the plane across the mean normal is the last resort
        def polar_try(f=f, loops=loops):
            pf = PolarFrame.for_face(model, f.index, loops)
            if pf is None:
                return False
            register([polar_block(f.index, pf, pf.without_pole(loops))])
            return True

        def split_try(f=f, loops=loops):
            sp = split_at_poles(model, f.index, loops, size)
            if sp is None:
                return False
            register_split(f.index, sp)
            return True

        def uv_try(f=f, loops=loops):
            register([uv_block(f.index, loops)])
            return True

        first_error, done = None, False
        for attempt in (polar_try, split_try) if poles else (uv_try,):
            try:
                if _wrap(attempt):
                    done = True
                    break
            except GeometryError as exc:  # its loops are not simple there: the next frame
                first_error = first_error or exc
        if done:
            continue
        try:
            register([flat_block(f.index, loops)])
        except GeometryError:
            raise first_error or GeometryError(f"face {f.index} ({f.surface}) has no planar frame to be meshed in") from None
    if virtual:
        edge_xyz = np.concatenate([edge_xyz, np.array(virtual)])
    timings["sampling"] = time.perf_counter() - t

    t = time.perf_counter()
    workers = os.cpu_count() or 1 if workers is None else max(1, int(workers))
    results = []
    # chunks of faces: each chunk is one task, and the agent plays a chunk's faces in one batch
    per = max(1, min(32, len(jobs) // (4 * workers))) if workers > 1 else 16
    chunks = [jobs[k : k + per] for k in range(0, len(jobs), per)]
    if workers > 1 and len(jobs) > 4:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for r in pool.map(_mesh_faces_2d, chunks):
                results.extend(r)
                if progress:
                    progress(len(results), len(jobs))
    else:
        for chunk in chunks:
            results.extend(_mesh_faces_2d(chunk))
            if progress:
                progress(len(results), len(jobs))
    timings["planar"] = time.perf_counter() - t

    # back to 3D and assemble
    t = time.perf_counter()
    next_id = len(edge_xyz)
    all_quads, all_fids, all_normals, interior_xyz, blocks = [], [], [], [], []
    def to_3d(bid, xy, quads):
        """A block's planar mesh on its face's surface: (quads, xyz, corner normals, boundary
        count, boundary keys), nodes repaired in 3D."""
        face = block_face[bid]
        kind, a, b, loops = frames[bid]
        pinned: list[int] = []
        keys = [k for _, ks in loops for k in ks]
        nb = len(keys)
        uv_b = np.concatenate([uv for uv, _ in loops])
        xyz_b = edge_xyz[[gid(k) for k in keys]]
        movable = np.ones(len(xy), dtype=bool)
        movable[:nb] = False
        if kind == "uv":
            q = quads[:, ::-1] if model.faces[face].reversed else quads
            c2 = np.concatenate([uv_b, np.linalg.solve(a, xy[nb:].T).T])
            xyz = np.concatenate([xyz_b, ob.uv_to_xyz(model, face, c2[nb:])])
            nrm = ob.surface_normals(model, face, c2)

            def lift(c, face=face):
                return ob.uv_to_xyz(model, face, c), ob.surface_normals(model, face, c)

        elif kind in ("polar", "band"):
            pf = a
            q = quads[:, ::-1] if model.faces[face].reversed != (pf.orient < 0) else quads
            c2 = xy.copy()
            uv_i = pf.to_uv(xy[nb:])
            xyz = np.concatenate([xyz_b, ob.uv_to_xyz(model, face, uv_i)])
            nrm = ob.surface_normals(model, face, np.concatenate([uv_b, uv_i]))

            def lift(c, face=face, pf=pf):
                uv = pf.to_uv(c)
                return ob.uv_to_xyz(model, face, uv), ob.surface_normals(model, face, uv)

        else:
            q = quads  # the plane frame of a flattened face already faces outward
            bgids = [gid(k) for k in keys]
            xy, pinned = _pin_poles(model, face, a, b, xy, quads, nb, set(bgids))
            poles = {model.edges[ei].vertices[0] for w in model.faces[face].wires for ei, _ in w if model.edges[ei].degenerate}
            pinned = pinned + [i for i, g in enumerate(bgids) if g in poles]
            c2 = xy.copy()
            xyz_i, uv_i = ob.lift_to_face(model, face, a, b, xy[nb:])
            xyz = np.concatenate([xyz_b, xyz_i])
            nrm = ob.surface_normals(model, face, np.concatenate([uv_b, uv_i]))
            movable[pinned] = False

            def lift(c, face=face, a=a, b=b):
                x, uv = ob.lift_to_face(model, face, a, b, c)
                return x, ob.surface_normals(model, face, uv)

        # at a pole or apex the surface has no normal: while repairing, each quad there is
        # judged along its own normal (NaN marks the node), in the result along the surface
        # normal at the quad's centre
        poles = {model.edges[ei].vertices[0] for w in model.faces[face].wires for ei, _ in w if model.edges[ei].degenerate}
        at_pole = [i for i, k in enumerate(keys) if gid(k) in poles] + list(pinned)
        nrm[at_pole] = np.nan
        _repair_3d(q, c2, xyz, nrm, movable, lift, below=REPAIR_BELOW)
        corner_n = nrm[q]
        if at_pole:
            hit = np.isin(q, at_pole)
            rows = np.flatnonzero(hit.any(axis=1))
            _, cn = lift(c2[q[rows]].mean(axis=1))
            r_pos, c_idx = np.nonzero(hit[rows])
            corner_n[rows[r_pos], c_idx] = cn[r_pos]
        return q, xyz, corner_n, nb, keys

    jobs_by_block = {job[0]: job for job in jobs}

    def emit(face, q, corner_normals, block):
        """One block's quads (global node ids) into the mesh."""
        all_quads.append(q)
        all_normals.append(corner_normals)
        all_fids.append(np.full(len(q), face, dtype=np.int64))
        blocks.append(dict(block, face=face))

    for face, (xyz, q, nrm, sj, sec) in closed:
        interior_xyz.append(xyz)
        emit(face, q + next_id, nrm[q], {
            "method": "cubed-sphere", "frame": "cubed-sphere", "steps": 0, "boundary_nodes": 0,
            "min_quality": float(sj.min()), "mean_quality": float(sj.mean()),
            "min_quality_3d": float(sj.min()), "seconds": sec, "tried": []})
        next_id += len(xyz)
    for face, pole_key, ring, ring_uv in fans:
        # a pole's cap: q quads over its ring, all nodes global already
        tc = time.perf_counter()
        q = fan_quads(gid(pole_key), [gid(k) for k in ring])
        p = edge_xyz[q]
        # the surface's whole angle around the pole (2 pi s; under 2 pi at a cone's tip) is
        # shared by at least two quads: none beats sin(angle / 2) there
        a, b = p[:, 1] - p[:, 0], p[:, 3] - p[:, 0]
        total = float(np.arccos(np.clip((a * b).sum(1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1), -1, 1)).sum())
        rn = ob.surface_normals(model, face, ring_uv)
        g = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
        if float(np.einsum("ij,j->", g, rn.mean(axis=0))) < 0:
            q = q[:, ::-1].copy()
        # corner normals: the surface's on the ring, the quad's own at the pole
        row = {k: i for i, k in enumerate(gid(k) for k in ring)}
        idx = np.array([[row.get(int(v), -1) for v in quad] for quad in q])
        cn = np.where((idx >= 0)[..., None], rn[np.maximum(idx, 0)], np.nan)
        cn = _fill_pole_normals(edge_xyz, cn, q)
        sj = _sj3(edge_xyz, cn, q)
        emit(face, q, cn, {
            "method": "fan", "frame": "fan", "steps": len(q), "boundary_nodes": len(ring) + 1,
            "min_quality": float(sj.min()), "mean_quality": float(sj.mean()),
            "min_quality_3d": float(sj.min()), "seconds": time.perf_counter() - tc, "tried": [],
            "pole_bound": float(np.sin(min(np.pi / 2, total / 2)))})
    for bid, xy, quads, block in results:
        face = block_face[bid]
        if xy is None:
            raise MeshingError(f"face {face} could not be meshed: {block['error']}")
        q, xyz, nrm, nb, keys = to_3d(bid, xy, quads)
        # "auto" judged the block in its 2D frame; where the frame is far from isometric the 3D
        # quality can be much lower: then the methods after the one used get their turn, and
        # the best 3D minimum is kept
        q3 = float(_sj3(xyz, nrm, q).min())
        rest = list(order[order.index(block["method"]) + 1 :]) if block["method"] in order else []
        if q3 < AUTO_ACCEPT and rest:
            _, xy2, quads2, block2 = _mesh_face_2d(jobs_by_block[bid][:3] + (rest,))
            if xy2 is not None:
                alt = to_3d(bid, xy2, quads2)
                q3b = float(_sj3(alt[1], alt[2], alt[0]).min())
                if q3b > q3:
                    block2 = dict(block2, tried=block.get("tried", []) + [f"{block['method']}: 3D minimum {q3:.3f}"])
                    (q, xyz, nrm, nb, keys), block, q3 = alt, block2, q3b
        block = dict(block, min_quality_3d=q3)
        interior_xyz.append(xyz[nb:])
        local_to_global = np.empty(len(xyz), dtype=np.int64)
        local_to_global[:nb] = [gid(k) for k in keys]
        local_to_global[nb:] = np.arange(next_id, next_id + len(xyz) - nb)
        next_id += len(xyz) - nb
        emit(face, local_to_global[q], nrm, dict(block, frame=frames[bid][0]))
    points = np.concatenate([edge_xyz] + interior_xyz)
    quads = np.concatenate(all_quads)
    # seams and poles of flattened faces leave unused nodes behind: drop them
    used = np.zeros(len(points), dtype=bool)
    used[quads.ravel()] = True
    nonmanifold = np.array(_nonmanifold_edges(model, n, gid), dtype=np.int64).reshape(-1, 2)
    if not used.all():
        remap = np.cumsum(used) - 1
        points, quads = points[used], remap[quads]
        nonmanifold = remap[nonmanifold]
    # what the geometry allows: a corner of angle a < 90 degrees leaves some quad there with
    # an angle of at most a, so no mesh of that face beats sin(a)
    bound = {}
    for f in model.faces:
        angs = [a for _, a in _wrap(lambda f=f: ob.corner_angles(model, f.index)) if a < np.pi / 2]
        bound[f.index] = float(np.sin(min(angs))) if angs else 1.0
    for b in blocks:
        if "pole_bound" in b:
            bound[b["face"]] = min(bound[b["face"]], b["pole_bound"])
    for b in blocks:
        b["corner_bound"] = bound[b["face"]]
    mesh = QuadMesh(
        points,
        quads,
        np.concatenate(all_fids),
        normals=np.concatenate(all_normals),
        info={
            "blocks": blocks,
            "faces": len(model.faces),
            "size": float(size),
            "quality_bound": min(bound.values()) if bound else 1.0,
            "edge_segments": n.tolist(),
            "nonmanifold_edges": nonmanifold.tolist(),
        },
    )
    timings["assemble"] = time.perf_counter() - t
    # a mesh with a folded quad is not handed back as if it were fine
    bad = np.unique(mesh.face_ids[mesh.scaled_jacobian() <= 0])
    if len(bad):
        names = ", ".join(f"{int(k)} ({model.faces[int(k)].surface})" for k in bad[:8])
        raise MeshingError(
            f"{len(bad)} face(s) have inverted quads once on their surface: {names}"
            f"{' ...' if len(bad) > 8 else ''} (no planar frame of theirs maps onto the surface without folding)"
        )
    mesh.info["timings"] = timings
    mesh.info["seconds"] = time.perf_counter() - t0
    return mesh


def _nonmanifold_edges(model: ob.BRepModel, n: np.ndarray, gid) -> list[list[int]]:
    """Mesh edges ``[a, b]`` along CAD edges that more than two face sides use (a non-manifold
    B-rep: three faces on an edge, a seam that is also another face's edge): more than two quads
    share them by construction, and :meth:`QuadMesh.validate` lets them."""
    out = []
    for e in model.edges:
        if e.degenerate:
            continue
        uses = sum(sum(1 for ei, _ in w if ei == e.index) for f in e.faces for w in model.faces[f].wires)
        if uses > 2:
            ids = [gid((e.index, j)) for j in range(int(n[e.index]) + 1)]
            out.extend([a, b] for a, b in zip(ids[:-1], ids[1:]))
    return out


def _without_seams(model: ob.BRepModel, loops):
    """Drop the nodes of seam and degenerate edges from a face's loops (for flattening)."""
    out = []
    for uv, keys in loops:
        keep = [i for i, (ei, _) in enumerate(keys) if not (model.edges[ei].seam or model.edges[ei].degenerate)]
        if keep:
            out.append((uv[keep], [keys[i] for i in keep]))
    if not out:
        raise GeometryError("a face bounded only by seams and poles cannot be flattened (a full sphere?)")
    return out


def _fill_pole_normals(xyz, cn, quads):
    """Per-corner normals with each NaN (a pole) replaced by its quad's own normal, turned to
    agree with the quad's other corners."""
    cn = cn.copy()
    bad = np.isnan(cn[..., 0])
    rows = np.flatnonzero(bad.any(axis=1))
    if len(rows):
        p = xyz[quads[rows]]
        g = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
        g /= np.maximum(np.linalg.norm(g, axis=1), 1e-300)[:, None]
        ref = np.nansum(cn[rows], axis=1)
        g[(g * ref).sum(axis=1) < 0] *= -1
        r_pos, c_idx = np.nonzero(bad[rows])
        cn[rows[r_pos], c_idx] = g[r_pos]
    return cn


def _sj3(xyz: np.ndarray, nrm: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """3D scaled Jacobian along per-node (or per-corner) normals; a NaN normal (a pole) is
    replaced by the quad's own normal, turned to agree with its other corners'."""
    from agents.geometry.quality import scaled_jacobian_3d

    cn = nrm[quads] if nrm.ndim == 2 else nrm
    if np.isnan(cn[..., 0]).any():
        cn = _fill_pole_normals(xyz, cn, quads)
    return scaled_jacobian_3d(xyz, quads, cn)


def _repair_3d(quads, c2, xyz, nrm, movable, lift, below: float = 0.2, sweeps: int = 3):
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
    from agents.geometry.smoothing import node_quads

    if _sj3(xyz, nrm, quads).min() >= below:
        return
    ptr, idx = node_quads(len(c2), quads)
    dirs = np.array([[np.cos(t), np.sin(t)] for t in np.linspace(0, 2 * np.pi, 8, endpoint=False)])
    for _ in range(sweeps):
        sj = _sj3(xyz, nrm, quads)
        nodes = [i for i in np.unique(quads[sj < below]) if movable[i]]
        if not nodes:
            break
        for i in nodes:
            ring = quads[idx[ptr[i] : ptr[i + 1]]]
            sub = np.unique(ring)
            rq = np.searchsorted(sub, ring)
            P, N = xyz[sub].copy(), nrm[sub].copy()
            me = int(np.searchsorted(sub, i))
            best = _sj3(P, N, rq).min()
            best_c = c2[i].copy()
            h = 0.25 * np.mean(np.linalg.norm(c2[sub] - c2[i], axis=1))
            for _step in range(12):
                cands = best_c + h * dirs
                cx, cn = lift(cands)
                vals = []
                for c in range(len(cands)):
                    P[me], N[me] = cx[c], cn[c]
                    vals.append(_sj3(P, N, rq).min())
                c = int(np.argmax(vals))
                if vals[c] > best + 1e-6:
                    best, best_c = vals[c], cands[c]
                else:
                    h *= 0.5
            if np.any(best_c != c2[i]):
                c2[i] = best_c
                x1, n1 = lift(best_c[None])
                xyz[i], nrm[i] = x1[0], n1[0]


def _pin_poles(model, face, origin, frame, xy, quads, nb, on_boundary):
    """Put a node exactly on each interior pole/apex of a flattened face, then re-smooth.

    A quad that straddles an apex would fold over it once lifted onto the cone. A pole that is a
    corner of the face's boundary (a spherical corner patch) is a boundary node already.
    """
    from agents.geometry.smoothing import smooth

    poles = {
        model.edges[ei].vertices[0]
        for w in model.faces[face].wires
        for ei, _ in w
        if model.edges[ei].degenerate
    } - set(on_boundary)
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


def _plane_frame(n: np.ndarray) -> np.ndarray:
    """Rows e1, e2, n: an orthonormal frame with e1 x e2 = n."""
    a = np.eye(3)[int(np.argmin(np.abs(n)))]
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return np.array([e1, np.cross(n, e1), n])


def _wrap(fn):
    try:
        return fn()
    except ob.OccError as exc:
        raise GeometryError(str(exc)) from exc


def _load_and_mesh(load, size, method, workers, progress) -> QuadMesh:
    """Load a shape (``load()`` -> TopoDS_Shape), extract it and mesh it; the load time goes
    into ``info["timings"]``."""
    t = time.perf_counter()
    model = _wrap(lambda: ob.extract_model(load()))
    t_load = time.perf_counter() - t
    mesh = _run_with_progress(model, size, method, workers, progress)
    mesh.info["timings"] = {"load": t_load, **mesh.info["timings"]}
    return mesh


def _run_with_progress(model, size, method, workers, progress) -> QuadMesh:
    if progress is True:
        from tqdm import tqdm

        with tqdm(total=len(model.faces), unit="block", desc="meshing") as bar:

            def tick(done, total):
                bar.total = total  # blocks: a face cut at its poles counts more than once
                bar.n = done
                bar.refresh()

            return mesh_model(model, size, method=method, workers=workers, progress=tick)
    return mesh_model(model, size, method=method, workers=workers, progress=progress or None)


def mesh_shape(
    obj: Any,
    size: float | None = None,
    *,
    method: Method = "auto",
    workers: int | None = None,
    progress: bool | Callable[[int, int], None] = False,
) -> QuadMesh:
    """All-quad surface mesh of a CadQuery Workplane/Shape, a build123d shape or a TopoDS_Shape.

    ``progress=True`` shows a tqdm bar; a callable is called as ``progress(done, total)``.
    """
    return _load_and_mesh(lambda: ob.load_shape(obj), size, method, workers, progress)


def mesh_step(
    path: str | PathLike,
    size: float | None = None,
    *,
    method: Method = "auto",
    workers: int | None = None,
    progress: bool | Callable[[int, int], None] = False,
) -> QuadMesh:
    """All-quad surface mesh of every face of a STEP file.

    Returns a :class:`QuadMesh` with ``face_ids`` (the CAD face of each quad, in
    ``TopExp.MapShapes`` order) and ``info`` (per face: method and time; per stage timings).
    """
    return _load_and_mesh(lambda: ob.load_step(path), size, method, workers, progress)
