"""The surface pipeline: a B-rep shape to one conforming all-quad mesh.

Sizing -> parity -> each edge sampled once (global node ids) -> per face, UV loops scaled by the
face's metric and meshed by the planar pipeline (faces in a process pool) -> UV to 3D, REVERSED
faces re-wound -> one mesh whose shared nodes are shared by id, never merged by distance.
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
from .mesh import QuadMesh
from .parity import fix_parity
from .planar import AUTO_ORDER, METHODS, Method
from .sizing import default_size, edge_segments

__all__ = ["mesh_step", "mesh_shape", "mesh_model"]


def _mesh_face_2d(job: tuple) -> tuple:
    """Worker: mesh one face's scaled UV region. Runs in a subprocess; pure numpy."""
    face, points, loops, order = job
    errors = []
    for name in order:
        t = time.perf_counter()
        try:
            xy, quads = METHODS[name](points, loops)
            return face, xy, quads, {"method": name, "steps": int(len(quads)), "seconds": time.perf_counter() - t}
        except MeshingError as exc:
            errors.append(f"{name}: {exc}")
    return face, None, None, {"error": "; ".join(errors)}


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
) -> QuadMesh:
    """Mesh every face of an extracted model into one conforming all-quad mesh.

    Args:
        model: from :func:`occ_bridge.extract_model`.
        size: global target edge length (default: 1/25 of the bounding-box diagonal).
        method: as in :func:`dmsh_cad.mesh_polygon`, per face.
        workers: processes for the per-face meshing (default: all cores; 1 = serial).
        progress: called as ``progress(done, total)`` after each face.
    """
    if method not in ("auto", "agent", "expert", "fallback"):
        raise OptionError(f"unknown method {method!r}: use auto, agent, expert or fallback")
    order = [m for m in AUTO_ORDER if m in METHODS] if method == "auto" else [method]
    if any(m not in METHODS for m in order):
        raise MeshingError(f"method {method!r} is not available in this build")
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    if size is None:
        size = default_size(model)
    if not (np.isfinite(size) and size > 0):
        raise OptionError(f"size must be a positive number, got {size!r}")
    for f in model.faces:
        for wire in f.wires:
            for ei, _ in wire:
                if model.edges[ei].degenerate:
                    raise GeometryError(
                        f"face {f.index} ({f.surface}) has a degenerate edge (a pole or an apex): "
                        "not supported yet"
                    )
    n = fix_parity(model, edge_segments(model, size))
    timings["sizing+parity"] = time.perf_counter() - t0

    # every edge sampled once: vertex nodes, then each edge's interior nodes
    t = time.perf_counter()
    V = len(model.vertices)
    off = np.zeros(len(model.edges) + 1, dtype=np.int64)
    off[0] = V
    params, xyz_parts = {}, [model.vertices]
    for e in model.edges:
        tt, xyz = ob.sample_edge(model, e.index, int(n[e.index]))
        params[e.index] = tt
        xyz_parts.append(xyz[1:-1])
        off[e.index + 1] = off[e.index] + len(tt) - 2

    def gid(key: tuple[int, int]) -> int:
        ei, j = key
        if j == 0:
            return model.edges[ei].vertices[0]
        if j == n[ei]:
            return model.edges[ei].vertices[1]
        return int(off[ei] + j - 1)

    # per face: UV loops in a metric-scaled frame
    jobs, frames = [], {}
    for f in model.faces:
        loops = ob.face_uv_loops(model, f.index, params)
        uv_all = np.concatenate([uv for uv, _ in loops])
        A = _metric_frame(model, f.index, uv_all)
        frames[f.index] = (A, loops)
        pts, idx, start = [], [], 0
        for k, (uv, _) in enumerate(loops):
            x = uv @ A.T
            if d := loop_defects(x):
                raise GeometryError(f"face {f.index} ({f.surface}), wire {k}: {d[0]} in UV")
            pts.append(x)
            ids = np.arange(start, start + len(x))
            start += len(x)
            if (signed_area(x) > 0) != (k == 0):
                ids = ids[::-1].copy()
            idx.append(ids)
        if start % 2:
            raise GeometryError(f"face {f.index} has an odd boundary node count after parity")
        jobs.append((f.index, np.concatenate(pts), idx, order))
    timings["sampling"] = time.perf_counter() - t

    t = time.perf_counter()
    workers = os.cpu_count() or 1 if workers is None else max(1, int(workers))
    results = []
    if workers > 1 and len(jobs) > 4:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for k, r in enumerate(pool.map(_mesh_face_2d, jobs, chunksize=max(1, len(jobs) // (4 * workers)))):
                results.append(r)
                if progress:
                    progress(k + 1, len(jobs))
    else:
        for k, job in enumerate(jobs):
            results.append(_mesh_face_2d(job))
            if progress:
                progress(k + 1, len(jobs))
    timings["planar"] = time.perf_counter() - t

    # back to 3D and assemble
    t = time.perf_counter()
    next_id = int(off[-1])
    all_quads, all_fids, all_normals, interior_xyz, blocks = [], [], [], [], []
    for face, xy, quads, block in results:
        if xy is None:
            raise MeshingError(f"face {face} could not be meshed: {block['error']}")
        A, loops = frames[face]
        keys = [k for _, ks in loops for k in ks]
        nb = len(keys)
        uv_b = np.concatenate([uv for uv, _ in loops])
        uv_i = np.linalg.solve(A, xy[nb:].T).T
        local_to_global = np.empty(len(xy), dtype=np.int64)
        local_to_global[:nb] = [gid(k) for k in keys]
        local_to_global[nb:] = np.arange(next_id, next_id + len(uv_i))
        next_id += len(uv_i)
        interior_xyz.append(ob.uv_to_xyz(model, face, uv_i))
        nrm = ob.surface_normals(model, face, np.concatenate([uv_b, uv_i]))
        q = quads
        if model.faces[face].reversed:
            q = q[:, ::-1]
        all_quads.append(local_to_global[q])
        all_normals.append(nrm[q])
        all_fids.append(np.full(len(q), face, dtype=np.int64))
        block = dict(block, face=face)
        blocks.append(block)
    points = np.concatenate(xyz_parts + interior_xyz)
    mesh = QuadMesh(
        points,
        np.concatenate(all_quads),
        np.concatenate(all_fids),
        normals=np.concatenate(all_normals),
        info={
            "blocks": blocks,
            "faces": len(model.faces),
            "size": float(size),
            "edge_segments": n.tolist(),
        },
    )
    timings["assemble"] = time.perf_counter() - t
    mesh.info["timings"] = timings
    mesh.info["seconds"] = time.perf_counter() - t0
    return mesh


def _wrap(fn):
    try:
        return fn()
    except ob.OccError as exc:
        raise GeometryError(str(exc)) from exc


def mesh_shape(obj: Any, size: float | None = None, *, method: Method = "auto", workers: int | None = None, progress=None) -> QuadMesh:
    """All-quad surface mesh of a CadQuery Workplane/Shape, a build123d shape or a TopoDS_Shape."""
    model = _wrap(lambda: ob.extract_model(ob.load_shape(obj)))
    return mesh_model(model, size, method=method, workers=workers, progress=progress)


def mesh_step(path: str | PathLike, size: float | None = None, *, method: Method = "auto", workers: int | None = None, progress=None) -> QuadMesh:
    """All-quad surface mesh of every face of a STEP file.

    Returns a :class:`QuadMesh` with ``face_ids`` (the CAD face of each quad, in
    ``TopExp.MapShapes`` order) and ``info`` (per face: method and time; per stage timings).
    """
    model = _wrap(lambda: ob.extract_model(ob.load_step(path)))
    return mesh_model(model, size, method=method, workers=workers, progress=progress)
