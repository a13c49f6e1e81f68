"""Curves, pcurves and surfaces at given parameters: the evaluations a node that slides along a
CAD edge or over a face needs (:mod:`dmsh_cad.slide`)."""

from __future__ import annotations

import numpy as np

from .model import BRepModel

__all__ = ["edge_points", "edge_parameters", "edge_uv", "surface_points_normals"]


def _curve(model: BRepModel, edge: int):
    """The edge's BRepAdaptor_Curve, made once per model."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve

    cache = model.handles.setdefault("curves", {})
    if edge not in cache:
        cache[edge] = BRepAdaptor_Curve(model.handles["edges"][edge])
    return cache[edge]


def edge_points(model: BRepModel, edge: int, t: np.ndarray) -> np.ndarray:
    """``(k, 3)`` points of an edge's 3D curve at ``(k,)`` parameters (BRepAdaptor_Curve.Value,
    the evaluation :func:`sample_edge` places nodes with)."""
    c = _curve(model, edge)
    out = []
    for s in np.asarray(t, dtype=float).reshape(-1).tolist():
        p = c.Value(s)
        out.append((p.X(), p.Y(), p.Z()))
    return np.array(out, dtype=float).reshape(-1, 3)


def edge_parameters(model: BRepModel, edge: int, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The parameters of the points of an edge's curve (within its range) nearest to ``(k, 3)``
    points: ``(t, distance)``, both ``(k,)`` (Extrema_ExtPC; the range's ends where nearer)."""
    from OCP.Extrema import Extrema_ExtPC
    from OCP.gp import gp_Pnt

    c = _curve(model, edge)
    t0, t1 = model.edges[edge].t_range
    ends = edge_points(model, edge, np.array([t0, t1]))
    pts = np.asarray(xyz, dtype=float).reshape(-1, 3)
    t = np.empty(len(pts))
    d = np.empty(len(pts))
    for i, (x, y, z) in enumerate(pts.tolist()):
        de = np.linalg.norm(ends - (x, y, z), axis=1)
        k = int(np.argmin(de))
        best = (float(de[k]) ** 2, (t0, t1)[k])
        ex = Extrema_ExtPC(gp_Pnt(x, y, z), c, t0, t1, 1e-12)
        if ex.IsDone():
            for j in range(1, ex.NbExt() + 1):
                if ex.SquareDistance(j) < best[0]:
                    best = (ex.SquareDistance(j), ex.Point(j).Parameter())
        d[i], t[i] = np.sqrt(best[0]), best[1]
    return t, d


def edge_uv(model: BRepModel, edge: int, face: int, t: np.ndarray) -> np.ndarray:
    """``(k, 2)`` UV of an edge's pcurve on a face at ``(k,)`` curve parameters (the face's
    native parameters, as :func:`face_uv_loops` gives them; for a seam, its FORWARD side)."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve2d

    cache = model.handles.setdefault("pcurves", {})
    if (edge, face) not in cache:
        cache[edge, face] = BRepAdaptor_Curve2d(model.handles["edges"][edge], model.handles["faces"][face])
    c2 = cache[edge, face]
    out = []
    for s in np.asarray(t, dtype=float).reshape(-1).tolist():
        p = c2.Value(s)
        out.append((p.X(), p.Y()))
    return np.array(out, dtype=float).reshape(-1, 2)


def _plane(model: BRepModel, face: int):
    """``(origin, x, y, normal)`` of a plane face's surface (the outward normal), None for any
    other surface; made once per face."""
    from OCP.GeomAbs import GeomAbs_Plane

    from ._occ import _surface

    cache = model.handles.setdefault("planes", {})
    if face not in cache:
        s = _surface(model, face)
        if s.GetType() != GeomAbs_Plane:
            cache[face] = None
        else:
            ax = s.Plane().Position()
            o, x, y = ax.Location(), ax.XDirection(), ax.YDirection()
            o, x, y = (np.array([a.X(), a.Y(), a.Z()]) for a in (o, x, y))
            n = np.cross(x, y)
            n /= np.linalg.norm(n)
            cache[face] = (o, x, y, -n if model.faces[face].reversed else n)
    return cache[face]


def surface_points_normals(model: BRepModel, face: int, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(xyz, normals)``, both ``(k, 3)``: the surface points at ``(k, 2)`` UV parameters of a
    face and the unit outward normals there (:func:`occ_bridge.uv_to_xyz` and
    :func:`occ_bridge.surface_normals` in one evaluation of the surface; a plane's as OCC's
    ``ElSLib`` computes it, ``origin + u x + v y``, for all points at once)."""
    from OCP.gp import gp_Pnt, gp_Vec

    from ._occ import _cross, _norm, _surface, surface_normals

    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    plane = _plane(model, face)
    if plane is not None:
        o, x, y, n = plane
        return o + uv[:, :1] * x + uv[:, 1:] * y, np.repeat(n[None], len(uv), axis=0)
    s = _surface(model, face)
    out = []
    p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
    for u, v in uv.tolist():
        s.D1(u, v, p, du, dv)
        out.append((p.X(), p.Y(), p.Z(), du.X(), du.Y(), du.Z(), dv.X(), dv.Y(), dv.Z()))
    d = np.array(out, dtype=float).reshape(-1, 9)
    n = _cross(d[:, 3:6], d[:, 6:])
    ln = _norm(n)
    bad = ln < 1e-14
    n /= np.maximum(ln, 1e-300)[:, None]
    if model.faces[face].reversed:
        n = -n
    if np.any(bad):  # at a pole: as surface_normals does
        n[bad] = surface_normals(model, face, uv[bad])
    return d[:, :3], n
