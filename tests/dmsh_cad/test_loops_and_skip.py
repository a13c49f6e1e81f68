"""Faces whose loops are not simple in their planar frame (issue 11, item 1), and
``on_error="skip"``.

The two patterns of the issue, rebuilt in code:

- a plane face with many inner wires that touch: holes sharing a corner, a hole touching the
  outer wire at a vertex (OCC's booleans give separate wires sharing the vertex), and a wire
  that visits a vertex twice (two touching holes as one wire, as other kernels write it: the
  issue's ``wire K: loop self-intersects`` in a plane face). The touching loops become one
  loop visiting the vertex twice, each visit moved into its own sector in the planar frame;
  the node stays one node.
- a B-spline face whose coarse UV chords cross where its curves do not (a thin lune with two
  sharp tips, NURBS-converted): the issue's ``wire 0: loop self-intersects`` in a B-spline
  face. The sampling refines the edges of the crossing chords, by an even number of segments.

Then ``on_error``: "raise" (the default) fails the model on a face that cannot be meshed,
"skip" meshes the rest, lists the face in ``info["skipped_faces"]`` and the CLI summary, and
``validate(closed=True)`` knows the edges around it are open.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cadquery")
import cadquery as cq  # noqa: E402

import occ_bridge as ob  # noqa: E402
from agents.geometry.loops import loop_defects  # noqa: E402
from agents.geometry.predicates import self_intersections  # noqa: E402
from dmsh_cad import cli  # noqa: E402
from dmsh_cad import surface as surface_mod  # noqa: E402
from dmsh_cad.errors import GeometryError, MeshingError, OptionError  # noqa: E402
from dmsh_cad.faces import PINCH_SHIFT, crossing_loops, pinched_loops  # noqa: E402
from dmsh_cad.layout import fine_fractions  # noqa: E402
from dmsh_cad.mesh import QuadMesh  # noqa: E402
from dmsh_cad.sampling import crossing_chord_edges, refined_counts, sample_edges  # noqa: E402
from dmsh_cad.surface import mesh_shape, mesh_step, plan_faces, segment_counts  # noqa: E402

pytestmark = pytest.mark.occ
CUBE = Path(__file__).resolve().parents[2] / "samples" / "step" / "cube.step"


# -- shapes ---------------------------------------------------------------------------------
def polyline_wire(loops):
    """One OCC wire through closed point loops, one after the other (consecutive loops start
    and end at a shared vertex); vertices shared by position, so a loop may pass one twice."""
    from OCP.BRepBuilderAPI import (
        BRepBuilderAPI_MakeEdge,
        BRepBuilderAPI_MakeVertex,
        BRepBuilderAPI_MakeWire,
    )
    from OCP.gp import gp_Pnt

    verts = {}

    def vertex(p):
        key = tuple(np.round(p, 9))
        if key not in verts:
            verts[key] = BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex()
        return verts[key]

    mk = BRepBuilderAPI_MakeWire()
    for loop in loops:
        for a, b in zip(loop, loop[1:] + loop[:1]):
            mk.Add(BRepBuilderAPI_MakeEdge(vertex(a), vertex(b)).Edge())
    return mk.Wire()


def figure_eight_plate(thickness: float | None = 2.0):
    """A 60 x 40 plate with two diamond holes touching at the origin, both in ONE inner wire
    that passes the origin twice; extruded to a prism (or the face alone)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.BRepPrimAPI import BRepPrimAPI_MakePrism
    from OCP.gp import gp_Vec

    outer = [(-30, -20, 0), (30, -20, 0), (30, 20, 0), (-30, 20, 0)]
    left = [(0, 0, 0), (-4, -4, 0), (-8, 0, 0), (-4, 4, 0)]
    right = [(0, 0, 0), (4, 4, 0), (8, 0, 0), (4, -4, 0)]
    mk = BRepBuilderAPI_MakeFace(polyline_wire([outer]))
    mk.Add(polyline_wire([left, right]))
    face = mk.Face()
    return face if thickness is None else BRepPrimAPI_MakePrism(face, gp_Vec(0, 0, thickness)).Shape()


def touching_holes_plate():
    """A plate with many holes, some touching: two square holes sharing a corner, a diamond
    touching the outer wire at a vertex, two diamonds corner to corner, and free holes."""
    plate = cq.Workplane().box(80, 40, 2)
    squares = cq.Workplane().pushPoints([(-25, 0), (-15, 10)]).rect(10, 10).extrude(10, both=True)
    diamonds = cq.Workplane().pushPoints([(36, 0), (8, 0), (16, 0)]).polygon(4, 8).extrude(10, both=True)
    free = cq.Workplane().pushPoints([(-30, -12), (0, -12), (25, 12)]).circle(2).extrude(10, both=True)
    return plate.cut(squares).cut(diamonds).cut(free)


def lune(length=40.0, sagitta=12.0, gap=0.4, split=0.35):
    """A thin lune between a circular arc and a spline just inside it (two edges, split at
    ``split``), two sharp tips, converted to a B-spline face: at size 8 its coarse UV chords
    cross near a tip."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert

    r = (length**2 / 4 + sagitta**2) / (2 * sagitta)
    c = np.array([length / 2, sagitta - r])
    arc = cq.Edge.makeThreePointArc(cq.Vector(0, 0, 0), cq.Vector(length / 2, sagitta, 0), cq.Vector(length, 0, 0))
    th0, th1 = math.atan2(-c[1], -c[0]), math.atan2(-c[1], length - c[0])

    def point(t):
        if t in (0.0, 1.0):
            return cq.Vector(length * (1 - t), 0, 0)
        th, rr = th1 + (th0 - th1) * t, r - gap * 4 * (1 - t) * t
        return cq.Vector(c[0] + rr * math.cos(th), c[1] + rr * math.sin(th), 0)

    inner = [cq.Edge.makeSpline([point(float(t)) for t in np.linspace(a, b, 9)]) for a, b in ((0.0, split), (split, 1.0))]
    face = cq.Face.makeFromWires(cq.Wire.assembleEdges([arc, *inner]))
    return cq.Face(BRepBuilderAPI_NurbsConvert(face.wrapped, True).Shape())


def check_closed(mesh: QuadMesh, min_quality: float = 0.0) -> None:
    mesh.validate(closed=True)
    assert mesh.quads.shape[1] == 4
    assert mesh.quality()["min"] > min_quality
    assert set(np.unique(mesh.face_ids)) == set(range(mesh.info["faces"]))


# -- touching loops -------------------------------------------------------------------------
def test_two_holes_touching_become_one_loop_visiting_the_node_twice():
    # a square with two square holes sharing the corner (0.5, 0.5): the holes' loops share id 9
    outer = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    h1 = np.array([[0.5, 0.5], [0.3, 0.5], [0.3, 0.7], [0.5, 0.7]], float)  # clockwise
    h2 = np.array([[0.5, 0.5], [0.7, 0.5], [0.7, 0.3], [0.5, 0.3]], float)
    h2 = np.roll(h2, 1, axis=0)  # the shared corner second in its loop
    pts = np.concatenate([outer, h1, h2])
    loops = [np.arange(0, 4), np.arange(4, 8), np.arange(8, 12)]
    ids = np.arange(12)
    ids[9] = ids[4]  # the same vertex
    before = pts.copy()
    merged, wires = pinched_loops(pts, loops, ids)
    assert wires == [[0], [1, 2]]
    assert len(merged) == 2 and len(merged[1]) == 8  # the node twice, nothing added
    assert not loop_defects(pts[merged[1]]) and crossing_loops(pts, merged) is None
    moved = np.flatnonzero(np.any(pts != before, axis=1))
    assert sorted(moved) == [4, 9]  # only the two visits move ...
    assert np.all(np.linalg.norm(pts[moved] - before[moved], axis=1) <= PINCH_SHIFT * 0.2 + 1e-12)
    # ... each into its own sector: the visit coming from the first hole's last node goes to
    # the upper right quadrant, the other to the lower left
    assert pts[9, 0] > 0.5 and pts[9, 1] > 0.5 and pts[4, 0] < 0.5 and pts[4, 1] < 0.5
    # loops that do not touch are left as they are
    pts2 = np.concatenate([outer, h1 * 0.5])
    out, w = pinched_loops(pts2, [np.arange(4), np.arange(4, 8)], np.arange(8))
    assert w == [[0], [1]] and [lp.tolist() for lp in out] == [[0, 1, 2, 3], [4, 5, 6, 7]]


def test_loops_that_cross_are_refused():
    outer = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    hole = np.array([[0.8, 0.4], [0.8, 0.6], [1.2, 0.6], [1.2, 0.4]], float)  # across the side
    pts = np.concatenate([outer, hole])
    assert crossing_loops(pts, [np.arange(4), np.arange(4, 8)]) == (0, 1)


def test_a_wire_visiting_a_vertex_twice_meshes():
    """The issue's plane-face failure: before, "face 0 (plane), wire 1: loop self-intersects"."""
    model = ob.extract_model(figure_eight_plate(None))
    assert [len(w) for w in model.faces[0].wires] == [4, 8]  # one inner wire, two lobes
    face_mesh = mesh_shape(figure_eight_plate(None), workers=1)
    face_mesh.validate()
    assert face_mesh.quality()["min"] > 0.3
    mesh = mesh_shape(figure_eight_plate(), workers=1)
    check_closed(mesh, 0.3)
    # the touching vertex is one node, used by the quads of both sectors around it
    origin = np.flatnonzero(np.linalg.norm(mesh.points - [0, 0, 0], axis=1) < 1e-9)
    assert len(origin) == 1
    at = (mesh.quads == origin[0]).any(axis=1)
    assert len(np.unique(mesh.face_ids[at])) == 5  # the plate's bottom, two walls of each hole


@pytest.mark.parametrize("decompose", ["auto", "none"])
def test_a_plate_with_many_touching_holes_meshes(decompose):
    shape = touching_holes_plate()
    model = ob.extract_model(ob.load_shape(shape))
    top = max(model.faces, key=lambda f: len(f.wires))
    assert len(top.wires) >= 7
    mesh = mesh_shape(shape, workers=1, decompose=decompose)
    check_closed(mesh, 0.3)
    # the corner the two square holes share is one node
    corner = np.flatnonzero(np.linalg.norm(mesh.points[:, :2] - [-20, 5], axis=1) < 1e-9)
    assert len(corner) == 2  # top and bottom face


# -- chords that cross ----------------------------------------------------------------------
def test_coarse_uv_chords_of_a_bspline_face_are_refined():
    """The issue's B-spline failure: before, "face 0 (bspline), wire 0: loop self-intersects"."""
    model = ob.extract_model(ob.load_shape(lune()))
    assert model.faces[0].surface == "bspline"
    n, spacing = segment_counts(model, 8.0)
    # the size field's sampling, as it was: its chords cross in UV
    coarse = sample_edges(model, n, spacing, fine_fractions(model, spacing, n))
    uv, _ = ob.face_uv_loops(model, 0, coarse.params)[0]
    assert len(self_intersections(uv)) > 0
    bad = crossing_chord_edges(model, coarse)
    assert bad and bad <= {0, 1, 2}
    # the sampling refines the edges of the crossing chords, keeping the parity
    fine = sample_edges(model, n, spacing)
    grown = fine.counts - n
    assert grown.sum() > 0 and np.all(grown % 2 == 0)
    uv, _ = ob.face_uv_loops(model, 0, fine.params)[0]
    assert len(self_intersections(uv)) == 0 and not crossing_chord_edges(model, fine)
    plans, _ = plan_faces(model, fine, 8.0)
    assert [b.frame for b in plans[0].blocks] == ["uv"]


@pytest.mark.slow
def test_a_bspline_lune_with_crossing_chords_meshes():
    mesh = mesh_shape(lune(), 8.0, workers=1, decompose="none")
    mesh.validate()
    assert mesh.quality()["min"] > 0  # its 2-degree tips allow little more


def test_refined_counts_keep_parity():
    n = np.array([1, 2, 3, 10, 7])
    out = refined_counts(n, [0, 1, 2, 3])
    assert out.tolist() == [3, 4, 7, 20, 7]
    assert np.all((out - n) % 2 == 0)


def test_the_size_fields_sampling_of_plain_parts_is_not_refined():
    shape = cq.Workplane().box(20, 10, 4).faces(">Z").workplane().rarray(6, 1, 3, 1).hole(2)
    model = ob.extract_model(ob.load_shape(shape))
    n, spacing = segment_counts(model, 1.0)
    assert np.array_equal(sample_edges(model, n, spacing).counts, n)


# -- on_error -------------------------------------------------------------------------------
def holed_box():
    return cq.Workplane().box(10, 10, 10).faces(">Z").workplane().hole(4)


def failing_plan(monkeypatch, face: int):
    real = surface_mod.plan_face

    def plan(model, f, *args, **kwargs):
        if f == face:
            raise GeometryError(f"face {f} (plane), wire 0: loop self-intersects (forced)")
        return real(model, f, *args, **kwargs)

    monkeypatch.setattr(surface_mod, "plan_face", plan)


def failing_mesh(monkeypatch, face: int):
    real = surface_mod.mesh_blocks

    def mesh_blocks(blocks, *args, **kwargs):
        out = real(blocks, *args, **kwargs)
        return [(None, None, {"error": "forced"}) if b.face == face else r for b, r in zip(blocks, out)]

    monkeypatch.setattr(surface_mod, "mesh_blocks", mesh_blocks)


def check_skipped(mesh: QuadMesh, face: int, kind: str = "plane") -> None:
    (entry,) = mesh.info["skipped_faces"]
    assert entry["face"] == face and entry["kind"] == kind and "forced" in entry["reason"]
    assert face not in set(np.unique(mesh.face_ids).tolist())
    assert set(np.unique(mesh.face_ids).tolist()) == set(range(mesh.info["faces"])) - {face}
    # the open edges are exactly the skipped face's border, and validate knows them
    open_edges = {tuple(e) for e in mesh.boundary_edges.tolist()}
    assert open_edges and open_edges == {tuple(sorted(e)) for e in mesh.info["skipped_edges"]}
    mesh.validate(closed=True)
    assert all(b["face"] != face for b in mesh.info["blocks"])


@pytest.mark.parametrize("decompose", ["auto", "none"])
def test_a_face_that_cannot_be_planned_is_skipped(monkeypatch, decompose):
    failing_plan(monkeypatch, 3)
    with pytest.raises(GeometryError, match="forced"):
        mesh_shape(holed_box(), workers=1, decompose=decompose)  # the default: raise
    check_skipped(mesh_shape(holed_box(), workers=1, decompose=decompose, on_error="skip"), 3)


def test_a_face_that_cannot_be_meshed_is_skipped(monkeypatch):
    failing_mesh(monkeypatch, 0)
    with pytest.raises(MeshingError, match="forced"):
        mesh_shape(holed_box(), workers=1)
    mesh = mesh_shape(holed_box(), workers=1, on_error="skip")
    check_skipped(mesh, 0, ob.extract_model(ob.load_shape(holed_box())).faces[0].surface)
    assert "could not be meshed" in mesh.info["skipped_faces"][0]["reason"]


def test_a_face_whose_lift_fails_is_skipped(monkeypatch):
    real = surface_mod.lift_blocks

    def lift_blocks(model, blocks, *args, **kwargs):
        if any(b.face == 4 for b in blocks):
            raise MeshingError("face 4 folds on its surface (forced)")
        return real(model, blocks, *args, **kwargs)

    monkeypatch.setattr(surface_mod, "lift_blocks", lift_blocks)
    kind = ob.extract_model(ob.load_shape(holed_box())).faces[4].surface
    check_skipped(mesh_shape(holed_box(), workers=1, on_error="skip"), 4, kind)


def test_skip_without_a_failure_is_the_same_mesh():
    a = mesh_shape(holed_box(), workers=1)
    b = mesh_shape(holed_box(), workers=1, on_error="skip")
    assert np.array_equal(a.points, b.points) and np.array_equal(a.quads, b.quads)
    assert a.info["skipped_faces"] == b.info["skipped_faces"] == []
    assert "skipped_edges" not in b.info


def test_every_face_failing_is_an_error(monkeypatch):
    monkeypatch.setattr(surface_mod, "plan_face", lambda *a, **k: (_ for _ in ()).throw(GeometryError("forced")))
    with pytest.raises(MeshingError, match="no face could be meshed"):
        mesh_shape(holed_box(), workers=1, on_error="skip")


@pytest.mark.parametrize("bad", ["ignore", "", None, 1])
def test_an_unknown_on_error_is_refused_before_loading(bad):
    with pytest.raises(OptionError, match="on_error"):
        mesh_shape(holed_box(), on_error=bad)
    with pytest.raises(OptionError, match="on_error"):
        mesh_step("/no/such/file.step", on_error=bad)


def test_validate_still_finds_a_crack_beside_a_skipped_face():
    # two quads side by side: the left one's border is a skipped face's, the right one's not
    points = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]], float)
    quads = np.array([[0, 1, 4, 3], [1, 2, 5, 4]])
    border = [[0, 1], [4, 3], [3, 0]]
    mesh = QuadMesh(points, quads, info={"skipped_faces": [{"face": 7, "kind": "plane", "reason": "x"}], "skipped_edges": border})
    with pytest.raises(MeshingError, match=r"3 open edges on a closed shell \(3 more border the skipped faces \[7\]\)"):
        mesh.validate(closed=True)
    everything = border + [[1, 2], [2, 5], [5, 4]]
    QuadMesh(points, quads, info={"skipped_faces": [], "skipped_edges": everything}).validate(closed=True)


def test_the_cli_skips_and_says_so(monkeypatch, capsys, tmp_path):
    failing_plan(monkeypatch, 2)
    out = tmp_path / "cube.vtu"
    assert cli.main(["mesh", str(CUBE), "-o", str(out), "--workers", "1"]) == 2
    assert "forced" in capsys.readouterr().err
    assert cli.main(["mesh", str(CUBE), "-o", str(out), "--workers", "1", "--on-error", "skip"]) == 0
    text = capsys.readouterr().out
    assert "skipped 1 face: 2 (plane: face 2 (plane), wire 0: loop self-intersects (forced))" in text
    assert out.exists()


def test_the_cli_refuses_an_unknown_on_error(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["mesh", str(CUBE), "--on-error", "ignore"])
    assert exc.value.code == 2
