"""The topology walk, sampling and UV evaluation (loading is :mod:`occ_bridge._load`, names
:mod:`occ_bridge._names`).

The rest of the project sees only :mod:`occ_bridge.model` dataclasses and numpy arrays.
UV convention, once for the whole project: ``uv`` are the native surface parameters of the
face explored FORWARD; an outer wire runs counter-clockwise in UV, holes clockwise; the natural
normal is ``Su x Sv`` and :attr:`FaceData.reversed` says when the outward normal is its opposite.
"""

from __future__ import annotations

import numpy as np

from ._params import _curve
from .model import BRepModel, EdgeData, FaceData, ShapeNames

__all__ = [
    "OccError",
    "extract_model",
    "sample_edge",
    "face_uv_loops",
    "uv_to_xyz",
    "surface_normals",
    "surface_metric",
    "face_mean_normal",
    "lift_to_face",
]


class OccError(ValueError):
    """Bad CAD input (unreadable file, empty shape, unsupported object)."""


_SURF = {
    "GeomAbs_Plane": "plane",
    "GeomAbs_Cylinder": "cylinder",
    "GeomAbs_Cone": "cone",
    "GeomAbs_Sphere": "sphere",
    "GeomAbs_Torus": "torus",
    "GeomAbs_BezierSurface": "bezier",
    "GeomAbs_BSplineSurface": "bspline",
    "GeomAbs_SurfaceOfRevolution": "revolution",
    "GeomAbs_SurfaceOfExtrusion": "extrusion",
    "GeomAbs_OffsetSurface": "offset",
    "GeomAbs_OtherSurface": "other",
}


def _index_map(shape, kind):
    from OCP.TopExp import TopExp
    from OCP.TopTools import TopTools_IndexedMapOfShape

    m = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, kind, m)
    return m


def extract_model(shape, curvature_samples: int = 9, names: ShapeNames | None = None) -> BRepModel:
    """Walk a shape's faces, wires, edges and vertices into a :class:`BRepModel`.

    ``names`` (by face index of this shape, as :func:`occ_bridge.load_step_named` and the
    other ``*_named`` loaders give them) go into :attr:`BRepModel.names`.

    Raises:
        OccError: the shape has no faces, or ``names`` refer to faces it does not have.
    """
    from OCP.Bnd import Bnd_Box
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Curve, BRepAdaptor_Surface
    from OCP.BRepBndLib import BRepBndLib
    from OCP.BRepGProp import BRepGProp
    from OCP.BRepLProp import BRepLProp_CLProps
    from OCP.BRepTools import BRepTools, BRepTools_WireExplorer
    from OCP.GCPnts import GCPnts_AbscissaPoint
    from OCP.GProp import GProp_GProps
    from OCP.TopAbs import (
        TopAbs_EDGE,
        TopAbs_FACE,
        TopAbs_FORWARD,
        TopAbs_REVERSED,
        TopAbs_VERTEX,
        TopAbs_WIRE,
    )
    from OCP.TopExp import TopExp, TopExp_Explorer
    from OCP.TopoDS import TopoDS

    fmap = _index_map(shape, TopAbs_FACE)
    emap = _index_map(shape, TopAbs_EDGE)
    vmap = _index_map(shape, TopAbs_VERTEX)
    if fmap.Extent() == 0:
        raise OccError("the shape has no faces")
    names = ShapeNames() if names is None else names
    named = set(names.faces).union(*names.bodies.values())
    if named and not (min(named) >= 0 and max(named) < fmap.Extent()):
        raise OccError(f"names given for faces the shape does not have (it has {fmap.Extent()})")
    verts = np.array(
        [
            (lambda p: (p.X(), p.Y(), p.Z()))(BRep_Tool.Pnt_s(TopoDS.Vertex_s(vmap.FindKey(i))))
            for i in range(1, vmap.Extent() + 1)
        ],
        dtype=float,
    ).reshape(-1, 3)
    faces, face_handles = [], []
    edge_faces: dict[int, list[int]] = {}
    seam_edges: set[int] = set()
    for fi in range(fmap.Extent()):
        f = TopoDS.Face_s(fmap.FindKey(fi + 1))
        ff = TopoDS.Face_s(f.Oriented(TopAbs_FORWARD))
        ad = BRepAdaptor_Surface(ff)
        umin, umax, vmin, vmax = BRepTools.UVBounds_s(ff)
        outer = BRepTools.OuterWire_s(ff)
        wires = []
        wexp = TopExp_Explorer(ff, TopAbs_WIRE)
        wire_list = []
        while wexp.More():
            w = TopoDS.Wire_s(wexp.Current())
            wire_list.append(w)
            wexp.Next()
        wire_list.sort(key=lambda w: 0 if w.IsSame(outer) else 1)
        for w in wire_list:
            uses = []
            ex = BRepTools_WireExplorer(w, ff)
            while ex.More():
                e = ex.Current()
                ei = emap.FindIndex(e) - 1
                uses.append((ei, e.Orientation() == TopAbs_REVERSED))
                ex.Next()
            if not uses:
                continue
            wires.append(tuple(uses))
            counts: dict[int, int] = {}
            for ei, _ in uses:
                counts[ei] = counts.get(ei, 0) + 1
            for ei, c in counts.items():
                edge_faces.setdefault(ei, []).append(fi)
                if c > 1:
                    seam_edges.add(ei)
        props = GProp_GProps()
        BRepGProp.SurfaceProperties_s(f, props)
        faces.append(
            FaceData(
                index=fi,
                surface=_SURF.get(str(ad.GetType()).split(".")[-1], "other"),
                reversed=f.Orientation() == TopAbs_REVERSED,
                uv_bounds=(umin, umax, vmin, vmax),
                wires=tuple(wires),
                area=float(props.Mass()),
            )
        )
        face_handles.append(ff)
    edges, edge_handles = [], []
    for ei in range(emap.Extent()):
        e = TopoDS.Edge_s(emap.FindKey(ei + 1))
        ef = TopoDS.Edge_s(e.Oriented(TopAbs_FORWARD))
        deg = bool(BRep_Tool.Degenerated_s(ef))
        v0, v1 = TopExp.FirstVertex_s(ef), TopExp.LastVertex_s(ef)
        vi = (vmap.FindIndex(v0) - 1, vmap.FindIndex(v1) - 1)
        if deg:
            t0, t1 = BRep_Tool.Range_s(ef)
            length, curv = 0.0, np.zeros(curvature_samples)
        else:
            c = BRepAdaptor_Curve(ef)
            t0, t1 = c.FirstParameter(), c.LastParameter()
            length = float(GCPnts_AbscissaPoint.Length_s(c))
            lp = BRepLProp_CLProps(c, 2, 1e-9)
            curv = []
            for t in np.linspace(t0, t1, curvature_samples):
                lp.SetParameter(float(t))
                curv.append(lp.Curvature() if lp.IsTangentDefined() else 0.0)
            curv = np.array(curv)
        edges.append(
            EdgeData(
                index=ei,
                length=length,
                vertices=vi,
                faces=tuple(edge_faces.get(ei, ())),
                degenerate=deg,
                seam=ei in seam_edges,
                t_range=(float(t0), float(t1)),
                curvature=curv,
            )
        )
        edge_handles.append(ef)
    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    xmin, ymin, zmin, xmax, ymax, zmax = box.Get()
    return BRepModel(
        faces=tuple(faces),
        edges=tuple(edges),
        vertices=verts,
        bbox=np.array([[xmin, ymin, zmin], [xmax, ymax, zmax]]),
        handles={"shape": shape, "faces": face_handles, "edges": edge_handles},
        names=names,
    )


def sample_edge(
    model: BRepModel, edge: int, n: int, fractions: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` segments of equal 3D length along an edge, in its FORWARD direction, or with
    nodes at the given ``(n + 1,)`` arc-length ``fractions`` (0 to 1, increasing).

    Returns:
        ``(t, xyz)``: ``(n+1,)`` curve parameters and ``(n+1, 3)`` points; the ends are the
        edge's vertices (degenerate edges: parameters evenly spaced, all points the vertex).
    """
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.GCPnts import GCPnts_AbscissaPoint

    ed = model.edges[edge]
    t0, t1 = ed.t_range
    if ed.degenerate:
        t = np.linspace(t0, t1, n + 1)
        return t, np.repeat(model.vertices[ed.vertices[0]][None], n + 1, axis=0)
    c = BRepAdaptor_Curve(model.handles["edges"][edge])
    t = [t0]
    at = ed.length * (np.arange(n + 1) / n if fractions is None else np.asarray(fractions, dtype=float))
    for k in range(1, n):
        a = GCPnts_AbscissaPoint(c, float(at[k]), t0)
        t.append(a.Parameter() if a.IsDone() else t0 + (t1 - t0) * k / n)
    t.append(t1)
    t = np.array(t)
    xyz = np.array([(lambda p: (p.X(), p.Y(), p.Z()))(c.Value(float(s))) for s in t])
    xyz[0] = model.vertices[ed.vertices[0]]
    xyz[-1] = model.vertices[ed.vertices[1]]
    return t, xyz


def face_uv_loops(
    model: BRepModel, face: int, params: dict[int, np.ndarray]
) -> list[tuple[np.ndarray, list[tuple[int, int]]]]:
    """UV loops of a face from the edge parameters each edge was sampled at.

    Args:
        params: edge index -> ``(n+1,)`` parameters from :func:`sample_edge`.

    Returns:
        One ``(uv, keys)`` per wire, outer first: ``uv`` is ``(k, 2)``; ``keys[i]`` names the
        node: ``(edge, j)`` for the j-th sample of that edge (its vertices are j = 0 and n).
        Seam edges appear twice, once per side, with the same keys.
    """
    from OCP.BRepAdaptor import BRepAdaptor_Curve2d
    from OCP.TopAbs import TopAbs_FORWARD, TopAbs_REVERSED
    from OCP.TopoDS import TopoDS

    ff = model.handles["faces"][face]
    out = []
    for wire in model.faces[face].wires:
        uv, keys = [], []
        for ei, rev in wire:
            e = TopoDS.Edge_s(
                model.handles["edges"][ei].Oriented(TopAbs_REVERSED if rev else TopAbs_FORWARD)
            )
            c2 = BRepAdaptor_Curve2d(e, ff)
            t = params[ei]
            js = range(len(t) - 1, 0, -1) if rev else range(len(t) - 1)
            for j in js:
                p = c2.Value(float(t[j]))
                uv.append((p.X(), p.Y()))
                keys.append((ei, j))
        out.append((np.array(uv, dtype=float).reshape(-1, 2), keys))
    return out


def _surface(model: BRepModel, face: int):
    from OCP.BRepAdaptor import BRepAdaptor_Surface

    cache = model.handles.setdefault("surf", {})
    if face not in cache:
        cache[face] = BRepAdaptor_Surface(model.handles["faces"][face])
    return cache[face]


def uv_to_xyz(model: BRepModel, face: int, uv: np.ndarray) -> np.ndarray:
    """``(k, 3)`` surface points at ``(k, 2)`` UV parameters of a face."""
    s = _surface(model, face)
    out = []
    for u, v in np.asarray(uv, dtype=float).tolist():
        p = s.Value(u, v)
        out.append((p.X(), p.Y(), p.Z()))
    return np.array(out, dtype=float).reshape(-1, 3)


def _d1(model: BRepModel, face: int, uv: np.ndarray):
    from OCP.gp import gp_Pnt, gp_Vec

    s = _surface(model, face)
    out = []
    p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
    for u, v in np.asarray(uv, dtype=float).tolist():
        s.D1(u, v, p, du, dv)
        out.append((du.X(), du.Y(), du.Z(), dv.X(), dv.Y(), dv.Z()))
    d = np.array(out, dtype=float).reshape(-1, 6)
    return d[:, :3], d[:, 3:]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of ``(k, 3)`` rows by components: the same arithmetic (bit for bit), without
    its generic set-up, which costs more than the product on the few rows of a 3D repair step."""
    c = np.empty_like(a)
    np.subtract(a[:, 1] * b[:, 2], a[:, 2] * b[:, 1], out=c[:, 0])
    np.subtract(a[:, 2] * b[:, 0], a[:, 0] * b[:, 2], out=c[:, 1])
    np.subtract(a[:, 0] * b[:, 1], a[:, 1] * b[:, 0], out=c[:, 2])
    return c


def _norm(a: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(a, axis=1)`` of ``(k, 3)`` rows, the same arithmetic."""
    return np.sqrt(a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1] + a[:, 2] * a[:, 2])


def surface_normals(model: BRepModel, face: int, uv: np.ndarray) -> np.ndarray:
    """``(k, 3)`` unit outward normals (the face's orientation applied) at UV points."""
    su, sv = _d1(model, face, uv)
    n = _cross(su, sv)
    ln = _norm(n)
    bad = ln < 1e-14
    if np.any(bad):  # at a pole: nudge toward the face's UV centre
        b = model.faces[face].uv_bounds
        c = np.array([(b[0] + b[1]) / 2, (b[2] + b[3]) / 2])
        su2, sv2 = _d1(model, face, uv[bad] + 1e-6 * (c - uv[bad]))
        n[bad] = _cross(su2, sv2)
        ln = _norm(n)
    n /= np.maximum(ln, 1e-300)[:, None]
    return -n if model.faces[face].reversed else n


def surface_metric(model: BRepModel, face: int, uv: np.ndarray) -> np.ndarray:
    """``(k, 2, 2)`` first fundamental form ``[[Su.Su, Su.Sv], [Su.Sv, Sv.Sv]]`` at UV points."""
    su, sv = _d1(model, face, uv)
    g = np.empty((len(uv), 2, 2))
    g[:, 0, 0] = (su * su).sum(1)
    g[:, 0, 1] = g[:, 1, 0] = (su * sv).sum(1)
    g[:, 1, 1] = (sv * sv).sum(1)
    return g


def face_mean_normal(model: BRepModel, face: int, k: int = 7) -> np.ndarray:
    """Unit mean of the outward normals over a ``k x k`` grid of the face's UV bounds."""
    umin, umax, vmin, vmax = model.faces[face].uv_bounds
    u, v = np.meshgrid(np.linspace(umin, umax, k), np.linspace(vmin, vmax, k))
    n = surface_normals(model, face, np.c_[u.ravel(), v.ravel()]).sum(axis=0)
    ln = np.linalg.norm(n)
    if ln < 1e-12:
        raise OccError(f"face {face} has no dominant direction to be flattened along")
    return n / ln


def lift_to_face(
    model: BRepModel, face: int, origin: np.ndarray, frame: np.ndarray, xy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Lift points of a plane onto a face along the plane's normal.

    Args:
        origin: ``(3,)`` a point of the plane.
        frame: ``(3, 3)`` rows e1, e2, n (orthonormal); the plane is spanned by e1, e2.
        xy: ``(k, 2)`` plane coordinates.

    Returns:
        ``(xyz, uv)``: ``(k, 3)`` surface points and their ``(k, 2)`` UV parameters. Where the
        line misses the face the nearest surface point is taken.
    """
    from OCP.BRep import BRep_Tool
    from OCP.gp import gp_Dir, gp_Lin, gp_Pnt
    from OCP.IntCurvesFace import IntCurvesFace_Intersector
    from OCP.ShapeAnalysis import ShapeAnalysis_Surface

    ff = model.handles["faces"][face]
    inter = IntCurvesFace_Intersector(ff, 1e-7)
    sas = ShapeAnalysis_Surface(BRep_Tool.Surface_s(ff))
    n = frame[2]
    d = gp_Dir(*n)
    xyz = np.empty((len(xy), 3))
    uv = np.empty((len(xy), 2))
    for i, (x, y) in enumerate(xy):
        p = origin + x * frame[0] + y * frame[1]
        if not np.all(np.isfinite(p)):
            raise OccError(f"face {face}: a non-finite point to lift")
        best = None
        try:
            inter.Perform(gp_Lin(gp_Pnt(*p), d), -1e300, 1e300)
            done = inter.IsDone()
        except Exception:  # OCP raises Standard_Failure subclasses; fall back to projection
            done = False
        if done:
            for k in range(1, inter.NbPnt() + 1):
                w = abs(inter.WParameter(k))
                if best is None or w < best[0]:
                    best = (w, inter.Pnt(k), inter.UParameter(k), inter.VParameter(k))
        if best is None:
            q = sas.ValueOfUV(gp_Pnt(*p), 1e-7)
            uu, vv = q.X(), q.Y()
            s = sas.Value(uu, vv)
            xyz[i] = (s.X(), s.Y(), s.Z())
            uv[i] = (uu, vv)
        else:
            _, pt, uu, vv = best
            xyz[i] = (pt.X(), pt.Y(), pt.Z())
            uv[i] = (uu, vv)
    return xyz, uv


def cast_to_face(
    model: BRepModel, face: int, origin: np.ndarray, dirs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Cast rays from ``origin`` along unit ``dirs`` ``(k, 3)`` onto a face.

    Returns:
        ``(xyz, uv)``: the nearest hit in front of the origin on each ray, or where a ray
        misses, the surface point nearest to the ray at the face's mean distance.
    """
    from OCP.BRep import BRep_Tool
    from OCP.gp import gp_Dir, gp_Lin, gp_Pnt
    from OCP.IntCurvesFace import IntCurvesFace_Intersector
    from OCP.ShapeAnalysis import ShapeAnalysis_Surface

    ff = model.handles["faces"][face]
    inter = IntCurvesFace_Intersector(ff, 1e-7)
    sas = ShapeAnalysis_Surface(BRep_Tool.Surface_s(ff))
    o = gp_Pnt(*map(float, origin))
    xyz = np.full((len(dirs), 3), np.nan)
    uv = np.full((len(dirs), 2), np.nan)
    for i, d in enumerate(dirs):
        try:
            inter.Perform(gp_Lin(o, gp_Dir(*map(float, d))), 0.0, 1e300)
            done = inter.IsDone()
        except Exception:  # OCP raises Standard_Failure subclasses
            done = False
        if done and inter.NbPnt():
            k = min(range(1, inter.NbPnt() + 1), key=inter.WParameter)
            p = inter.Pnt(k)
            xyz[i] = (p.X(), p.Y(), p.Z())
            uv[i] = (inter.UParameter(k), inter.VParameter(k))
    miss = np.flatnonzero(np.isnan(xyz[:, 0]))
    if len(miss):
        hit = ~np.isnan(xyz[:, 0])
        r = float(np.linalg.norm(xyz[hit] - origin, axis=1).mean()) if hit.any() else model.diagonal / 2
        for i in miss:
            q = sas.ValueOfUV(gp_Pnt(*map(float, origin + r * dirs[i])), 1e-7)
            s = sas.Value(q.X(), q.Y())
            xyz[i] = (s.X(), s.Y(), s.Z())
            uv[i] = (q.X(), q.Y())
    return xyz, uv


def corner_angles(model: BRepModel, face: int, cusp: float = 1e-3) -> list[tuple[int, float]]:
    """``(vertex, interior angle in radians)`` at each corner of a face's wires, measured in
    the tangent plane between the edges' tangents.

    A corner across a pole (a degenerate edge between two edges, a B-spline wedge's tip) is the
    unsigned angle between the two edges' tangents there. Left out: corners at seams (the mesh
    runs across a seam) and tangent cusps, within ``cusp`` radians of 0 or 360 degrees, whose
    angle is 0 or 360 by the tangents and in between at any finite distance.
    """
    from OCP.BRepAdaptor import BRepAdaptor_Curve, BRepAdaptor_Curve2d
    from OCP.gp import gp_Pnt, gp_Vec
    from OCP.TopAbs import TopAbs_FORWARD, TopAbs_REVERSED
    from OCP.TopoDS import TopoDS

    ff = model.handles["faces"][face]
    out = []

    def ends(ei, rev):
        """Unit-free tangents at the start and end of an edge use, and the UV and index of its
        end vertex."""
        ed = model.edges[ei]
        c = BRepAdaptor_Curve(model.handles["edges"][ei])
        t0, t1 = ed.t_range
        p, v = gp_Pnt(), gp_Vec()
        tans = []
        for t in (t0, t1):
            c.D1(float(t), p, v)
            tans.append(np.array([v.X(), v.Y(), v.Z()]))
        if rev:
            tans = [-tans[1], -tans[0]]
        e = TopoDS.Edge_s(model.handles["edges"][ei].Oriented(TopAbs_REVERSED if rev else TopAbs_FORWARD))
        q = BRepAdaptor_Curve2d(e, ff).Value(float(t0 if rev else t1))
        return tans, (q.X(), q.Y()), ed.vertices[0] if rev else ed.vertices[1]

    for wire in model.faces[face].wires:
        uses, across = [], set()
        for ei, rev in wire:
            if model.edges[ei].degenerate:
                across.add(len(uses) - 1)  # the corner after this use lies across a pole
            else:
                uses.append((ei, rev))
        across = {k % len(uses) for k in across} if uses else set()
        if len(uses) < 2:
            continue
        info = [ends(ei, rev) for ei, rev in uses]
        for k, (ei, _) in enumerate(uses):
            k1 = (k + 1) % len(uses)
            if model.edges[ei].seam or model.edges[uses[k1][0]].seam:
                continue
            (_, t_in), uv, vtx = info[k]
            (t_out, _), _, _ = info[k1]
            la, lb = np.linalg.norm(t_out), np.linalg.norm(t_in)
            if la < 1e-14 or lb < 1e-14:
                continue
            if k in across:  # no tangent plane at a pole
                ang = float(np.arccos(np.clip(np.dot(t_out, -t_in) / (la * lb), -1.0, 1.0)))
            else:
                n = surface_normals(model, face, np.array([uv]))[0] * (-1 if model.faces[face].reversed else 1)
                b = -t_in
                ang = float(np.arctan2(np.dot(n, np.cross(t_out, b)), np.dot(t_out, b))) % (2 * np.pi)
            if min(ang, 2 * np.pi - ang) < cusp:
                continue
            out.append((int(vtx), ang))
    return out


def sample_face(model: BRepModel, face: int, spacing: float) -> np.ndarray:
    """``(k, 3)`` points on a face, no two further than about ``spacing`` from the nearest
    (for distances to the face): the kernel's triangulation of the face (a chordal deflection
    of ``spacing / 4``), each triangle filled with a barycentric grid of that spacing.

    Raises:
        OccError: the kernel gives the face no triangulation.
    """
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.TopLoc import TopLoc_Location

    ff = model.handles["faces"][face]
    BRepMesh_IncrementalMesh(ff, float(spacing) / 4.0, False, 0.5, False)
    loc = TopLoc_Location()
    tri = BRep_Tool.Triangulation_s(ff, loc)
    if tri is None:
        raise OccError(f"the kernel gives face {face} no triangulation")
    trsf = loc.Transformation()
    nodes = np.array([(lambda p: (p.X(), p.Y(), p.Z()))(tri.Node(i).Transformed(trsf)) for i in range(1, tri.NbNodes() + 1)])
    tris = np.array([tri.Triangle(i).Get() for i in range(1, tri.NbTriangles() + 1)], dtype=np.int64) - 1
    out = [nodes]
    for a, b, c in nodes[tris] if len(tris) else []:
        k = int(np.ceil(max(np.linalg.norm(b - a), np.linalg.norm(c - b), np.linalg.norm(a - c)) / spacing))
        if k < 2:
            continue
        i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
        keep = i + j <= k
        wi, wj = i[keep] / k, j[keep] / k
        out.append(a + wi[:, None] * (b - a) + wj[:, None] * (c - a))
    return np.concatenate(out)


def project_to_face(model: BRepModel, face: int, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points of a face's surface nearest to ``(k, 3)`` points: ``(xyz, uv)``, ``(k, 3)``
    surface points evaluated by OCC at their ``(k, 2)`` parameters (ShapeAnalysis_Surface, which
    knows periodic surfaces and their seams)."""
    from OCP.BRep import BRep_Tool
    from OCP.gp import gp_Pnt
    from OCP.ShapeAnalysis import ShapeAnalysis_Surface

    cache = model.handles.setdefault("sas", {})
    if face not in cache:
        cache[face] = ShapeAnalysis_Surface(BRep_Tool.Surface_s(model.handles["faces"][face]))
    sas = cache[face]
    pts = np.asarray(xyz, dtype=float).reshape(-1, 3)
    uv = np.empty((len(pts), 2))
    out = np.empty((len(pts), 3))
    for i, (x, y, z) in enumerate(pts.tolist()):
        q = sas.ValueOfUV(gp_Pnt(x, y, z), 1e-9)
        s = sas.Value(q.X(), q.Y())
        uv[i] = (q.X(), q.Y())
        out[i] = (s.X(), s.Y(), s.Z())
    return out, uv


def project_to_edge(model: BRepModel, edge: int, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points of an edge's curve (within its parameter range) nearest to ``(k, 3)`` points:
    ``(xyz, distance)``, the curve points as OCC computes them (ShapeAnalysis_Curve.Project)."""
    from OCP.gp import gp_Pnt
    from OCP.ShapeAnalysis import ShapeAnalysis_Curve

    c = _curve(model, edge)
    sac = ShapeAnalysis_Curve()
    pts = np.asarray(xyz, dtype=float).reshape(-1, 3)
    out = np.empty((len(pts), 3))
    d = np.empty(len(pts))
    for i, (x, y, z) in enumerate(pts.tolist()):
        proj = gp_Pnt()
        d[i] = sac.Project(c, gp_Pnt(x, y, z), 1e-9, proj, 0.0)
        out[i] = (proj.X(), proj.Y(), proj.Z())
    return out, d

