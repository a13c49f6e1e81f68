"""From CAD shapes to one conforming all-quad surface mesh."""

from pathlib import Path

import numpy as np
import pytest

cq = pytest.importorskip("cadquery")
import dmsh_cad  # noqa: E402
import occ_bridge as ob  # noqa: E402
from dmsh_cad.parity import face_node_counts, fix_parity  # noqa: E402
from dmsh_cad.sizing import edge_segments  # noqa: E402
from dmsh_cad.surface import mesh_shape, mesh_step  # noqa: E402

pytestmark = pytest.mark.occ
ROOT = Path(__file__).resolve().parents[2]


def closed_ok(mesh):
    mesh.validate(closed=True)
    assert mesh.quads.shape[1] == 4
    assert mesh.quality()["min"] > 0.2


@pytest.mark.parametrize(
    "make",
    [
        lambda: cq.Workplane().box(10, 8, 5),
        lambda: cq.Workplane().box(10, 8, 5).faces(">Z").workplane().hole(3),
        lambda: cq.Workplane().cylinder(4, 2),
        lambda: cq.Workplane().box(6, 6, 2).edges("|Z").fillet(1),
    ],
    ids=["box", "box-hole", "cylinder", "filleted"],
)
def test_closed_solids_are_watertight(make):
    closed_ok(mesh_shape(make(), workers=1))


def test_parity_on_closed_solid_and_open_shell():
    shape = cq.Workplane().box(3, 2, 1).faces(">Z").workplane().hole(1)
    m = ob.extract_model(ob.load_shape(shape))
    n0 = edge_segments(m, 0.37)
    n = fix_parity(m, n0)
    assert np.all(n >= n0) and np.all(face_node_counts(m, n) % 2 == 0)
    # an open shell: the box without its top face; its rim edges are free
    shell = cq.Workplane().box(3, 2, 1).faces(">Z").shell(-0.1)
    m2 = ob.extract_model(ob.load_shape(shell))
    n2 = fix_parity(m2, edge_segments(m2, 0.29))
    assert np.all(face_node_counts(m2, n2) % 2 == 0)


def test_a_single_odd_edge_is_fixed_on_the_shared_edge():
    m = ob.extract_model(ob.load_shape(cq.Workplane().box(1, 1, 1)))
    n = np.full(len(m.edges), 2)
    n[0] = 3  # makes exactly the two faces of edge 0 odd
    fixed = fix_parity(m, n)
    assert fixed.sum() == n.sum() + 1 and fixed[0] == 4


def test_assembly_of_two_solids_and_face_ids(tmp_path):
    a = cq.Workplane().box(2, 2, 2)
    b = cq.Workplane().box(1, 1, 1).translate((4, 0, 0))
    comp = cq.Compound.makeCompound([a.val(), b.val()])
    mesh = mesh_shape(comp, workers=1)
    closed_ok(mesh)
    assert set(np.unique(mesh.face_ids)) == set(range(12))
    path = tmp_path / "two.msh"
    mesh.write(path)
    back = dmsh_cad.read(path)
    assert set(np.unique(back.face_ids)) == set(range(12))


def test_normals_agree_with_outward_cad_normal():
    mesh = mesh_shape(cq.Workplane().cylinder(4, 2), workers=1)
    p = mesh.points[mesh.quads]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 3] - p[:, 0])
    centre = p.mean(axis=1)
    assert np.all((n * centre).sum(1) > 0)  # convex solid about the origin


def test_mesh_step_samples_and_parallel_matches_serial():
    path = ROOT / "samples" / "step" / "bracket.step"
    serial = mesh_step(path, workers=1)
    closed_ok(serial)
    par = mesh_step(path, workers=2)
    np.testing.assert_array_equal(serial.quads, par.quads)
    methods = [b["method"] for b in serial.info["blocks"]]
    assert set(methods) <= {"mapped", "submap", "agent", "fallback"} and "submap" in methods
    assert set(serial.info["timings"]) >= {"planar", "assemble"}


def test_bad_step_input(tmp_path):
    with pytest.raises(dmsh_cad.GeometryError):
        mesh_step(tmp_path / "missing.step")
    junk = tmp_path / "junk.step"
    junk.write_text("not a step")
    with pytest.raises(dmsh_cad.GeometryError):
        mesh_step(junk)


def test_whole_sphere_is_a_cubed_sphere_on_the_surface():
    mesh = mesh_shape(cq.Workplane().sphere(2.0), workers=1)
    closed_ok(mesh)
    assert [b["method"] for b in mesh.info["blocks"]] == ["cubed-sphere"]
    np.testing.assert_allclose(np.linalg.norm(mesh.points, axis=1), 2.0, atol=1e-6)
    assert mesh.quality()["min"] > 0.8  # three quads of ~120 degrees at the cube's corners
    p = mesh.points[mesh.quads]
    n = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    assert np.all((n * p.mean(axis=1)).sum(1) > 0)  # outward


def test_tiny_closed_edges_still_make_polygons():
    # a pin of radius 0.01 on a 20 mm block: its circles would get one segment from min_size
    shape = cq.Workplane().box(20, 20, 5).faces(">Z").workplane().circle(0.01).extrude(1)
    m = ob.extract_model(ob.load_shape(shape))
    n = edge_segments(m, 1.0)
    for f in m.faces:
        for w in f.wires:
            assert sum(n[ei] for ei, _ in w if not m.edges[ei].degenerate) >= 4
    closed_ok(mesh_shape(shape, workers=1))


@pytest.mark.parametrize(
    "make",
    [
        lambda: cq.Solid.makeCone(2, 0, 1),
        lambda: cq.Workplane().box(4, 4, 2).faces(">Z").workplane().hole(1, 1.2),
        lambda: cq.Workplane().sphere(1).split(keepTop=True),
    ],
    ids=["cone-apex", "drilled-blind-hole", "hemisphere"],
)
def test_poles_and_apexes_are_meshed_in_a_polar_frame(make):
    mesh = mesh_shape(make(), workers=1)
    closed_ok(mesh)
    assert mesh.quality()["min"] > 0.4


def test_polar_frame_is_isometric_on_a_cone():
    from dmsh_cad.frames import PolarFrame

    m = ob.extract_model(ob.load_shape(cq.Solid.makeCone(2, 0, 3)))
    face = next(f.index for f in m.faces if f.surface == "cone")
    params = {e.index: ob.sample_edge(m, e.index, 16)[0] for e in m.edges}
    loops = ob.face_uv_loops(m, face, params)
    pf = PolarFrame.for_face(m, face, loops)
    assert pf is not None
    s = 2 / np.hypot(2, 3)  # sine of the half angle: the developed cone is a sector of 2 pi s
    assert pf.theta == pytest.approx(2 * np.pi * s, rel=1e-3)
    rng = np.random.default_rng(0)
    b = m.faces[face].uv_bounds
    uv = np.c_[rng.uniform(b[0] + 0.1, b[1] - 0.1, 50), rng.uniform(b[2], b[3], 50)]
    xy = pf.to_xy(uv)
    np.testing.assert_allclose(pf.to_uv(xy), uv, atol=1e-6)
    # distances in the frame are 3D distances (a developable surface, developed)
    i, j = rng.integers(0, 50, (2, 200))
    near = np.linalg.norm(uv[i] - uv[j], axis=1) < 0.3
    d2 = np.linalg.norm(xy[i] - xy[j], axis=1)[near]
    x3 = ob.uv_to_xyz(m, face, uv)
    d3 = np.linalg.norm(x3[i] - x3[j], axis=1)[near]
    np.testing.assert_allclose(d2, d3, rtol=0.02)


def test_cli_on_step(tmp_path):
    import subprocess
    import sys

    run = lambda *a: subprocess.run([sys.executable, "-m", "dmsh_cad", *a], capture_output=True, text=True, cwd=ROOT)  # noqa: E731
    step = str(ROOT / "samples" / "step" / "cube.step")
    r = run("mesh", step, "-o", str(tmp_path / "cube.msh"), "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert "faces 6" in r.stdout and (tmp_path / "cube.msh").exists()
    r = run("info", step)
    assert r.returncode == 0 and "6 faces" in r.stdout
    png = tmp_path / "cube.png"
    r = run("view", str(tmp_path / "cube.msh"), "--screenshot", str(png))
    assert r.returncode == 0, r.stderr
    assert png.stat().st_size > 10_000
    notstep = tmp_path / "x.step"
    notstep.write_text("garbage")
    for cmd in (("mesh", str(notstep)), ("info", str(notstep)), ("mesh", str(tmp_path / "none.step"))):
        r = run(*cmd)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_cadquery_plugin_and_build123d():
    import dmsh_cad.cadquery  # noqa: F401

    m = cq.Workplane().box(10, 10, 5).quad_mesh(size=2.0)
    closed_ok(m)
    assert m.quality()["min"] == pytest.approx(1.0)  # mapped grids on a box
    m2 = cq.Workplane().box(10, 10, 5).quad_mesh(size=2.0, order=2, executor="serial")  # every option passes
    assert m2.cell_type == "quad9" and len(m2.quads) == len(m.quads)
    bd = pytest.importorskip("build123d")
    closed_ok(dmsh_cad.mesh_shape(bd.Cylinder(2, 5), workers=1))


def test_given_counts_are_used_and_made_even():
    from dmsh_cad.surface import mesh_model

    m = ob.extract_model(ob.load_shape(cq.Workplane().box(2, 1, 1)))
    n = np.full(len(m.edges), 3)
    n[0] = 4  # two faces odd: parity adds one segment on a path between them
    mesh = mesh_model(m, workers=1, counts=n, decompose="none")
    closed_ok(mesh)
    got = np.array(mesh.info["edge_segments"])
    assert np.all(got >= n) and got.sum() - n.sum() <= 2
    # the interval program instead gives the four parallel edges the same count, so that
    # every face is a matching four-sided patch (never fewer segments than given)
    mesh = mesh_model(m, workers=1, counts=n)
    closed_ok(mesh)
    got = np.array(mesh.info["edge_segments"])
    assert np.all(got >= n) and got.sum() - n.sum() == 3
    assert {b["method"] for b in mesh.info["blocks"]} == {"mapped"}


def test_split_count_is_proportional_and_exact():
    from dmsh_cad.sizing import _split_count

    assert _split_count(570, np.array([1.178, 168.7])) == [4, 566]
    assert _split_count(5, np.array([1.0, 1.0, 100.0])) == [1, 1, 3]
    assert sum(_split_count(17, np.array([0.3, 2.0, 5.5]))) == 17


SCREW = ROOT.parent / "shared" / "step-corpus" / "b123d_m6_countersunk_screw.step"


@pytest.mark.skipif(not SCREW.exists(), reason="../shared/step-corpus is not beside the project")
def test_thread_strips_get_matched_sides_and_the_screw_is_watertight():
    from dmsh_cad.sizing import default_size, match_strip_sides

    m = ob.extract_model(ob.load_step(SCREW))
    n0 = fix_parity(m, edge_segments(m, default_size(m)))
    n, frozen = match_strip_sides(m, n0)
    n = fix_parity(m, n, frozen=frozen)
    assert np.all(face_node_counts(m, n) % 2 == 0)
    # face 9 is the helical thread strip: sides 41 | 15 + 31, ends 40 and 22
    assert n[41] == n[15] + n[31]
    assert abs(n[15] / n[31] - m.edges[15].length / m.edges[31].length) < 0.01
    mesh = mesh_step(SCREW, workers=2)
    mesh.validate(closed=True)
    assert mesh.quality()["min"] > 0.02


def test_edges_are_graded_where_a_hole_comes_close():
    # a long plate with a small hole 0.8 from its long top edge: that edge's nodes crowd there
    plate = cq.Workplane().box(100, 20, 2).faces(">Z").workplane().center(20, 10 - 1.8).hole(2)
    m = ob.extract_model(ob.load_shape(plate))
    n, spacing = edge_segments(m, 4.0, return_spacing=True)
    top = next(e for e in m.edges if e.length == pytest.approx(100) and np.allclose(m.vertices[list(e.vertices)][:, 1:], [[10, 1], [10, 1]]))
    assert top.index in spacing
    from dmsh_cad.sizing import node_fractions

    fr = node_fractions(spacing[top.index], int(n[top.index]))
    assert fr[0] == 0 and fr[-1] == pytest.approx(1) and np.all(np.diff(fr) > 0)
    _, xyz = ob.sample_edge(m, top.index, int(n[top.index]), fr)
    seg = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    mid = 0.5 * (xyz[1:, 0] + xyz[:-1, 0])
    assert seg[np.abs(mid - 20) < 2].max() < 0.5 * seg[np.abs(mid - 20) > 30].min()
    closed_ok(mesh_shape(plate, size=4.0, workers=1))


def test_corner_angles_and_the_quality_bound_of_a_sharp_wedge():
    import math

    tip = math.radians(12)
    wedge = cq.Workplane().polyline([(0, 0), (10, 0), (10 * math.cos(tip), 10 * math.sin(tip))]).close().extrude(3)
    m = ob.extract_model(ob.load_shape(wedge))
    caps = [f.index for f in m.faces if f.surface == "plane" and len(ob.corner_angles(m, f.index)) == 3]
    assert len(caps) == 2
    for f in caps:
        angs = sorted(a for _, a in ob.corner_angles(m, f))
        assert sum(angs) == pytest.approx(math.pi)
        assert angs[0] == pytest.approx(tip, abs=1e-9)
    mesh = mesh_shape(wedge, workers=1)
    assert mesh.validate(closed=True) is mesh
    assert mesh.info["quality_bound"] == pytest.approx(math.sin(tip))
    # the mesh gets within reach of what the corner allows
    assert 0.5 * math.sin(tip) < mesh.quality()["min"] <= math.sin(tip) + 1e-6


def test_nonmanifold_cad_edges_are_allowed_three_quads_and_nothing_else():
    # a hole as wide as the wall it drills: the hole's seam is also an edge of two other faces
    part = (
        cq.Workplane().box(40, 30, 4).faces(">Z").workplane().center(-17, 0).rect(6, 30).extrude(25)
        .edges("|Y").fillet(1.5).faces(">Z").workplane().hole(6)
    )
    mesh = mesh_shape(part, workers=1)
    assert len(mesh.info["nonmanifold_edges"]) > 0
    assert (mesh.edge_use > 2).sum() == len(mesh.info["nonmanifold_edges"])
    mesh.validate(closed=True)
    # the same mesh without the CAD's word for it is not valid
    bare = dmsh_cad.QuadMesh(mesh.points, mesh.quads, mesh.face_ids, normals=mesh.normals)
    with pytest.raises(dmsh_cad.MeshingError, match="more than two quads"):
        bare.validate()
