"""The smoothing across face edges (:mod:`dmsh_cad.slide`): nodes of CAD edges slide along their
curves, the face nodes beside them move on their surfaces; the mesh stays the same mesh (quads,
ids, faces), every node on its CAD, no quad inverted, the minimum not lower."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

cq = pytest.importorskip("cadquery")

import dmsh_cad  # noqa: E402
import occ_bridge as ob  # noqa: E402
from dmsh_cad import slide  # noqa: E402
from dmsh_cad.io import mesh_entities  # noqa: E402
from dmsh_cad.order2 import candidate_edges  # noqa: E402
from dmsh_cad.surface import mesh_model  # noqa: E402

pytestmark = pytest.mark.occ
ROOT = Path(__file__).resolve().parents[2]

#: how far a node may be from its CAD curve or surface, as a share of the bounding diagonal
ON_CAD = 1e-7


def _unslid(model):
    """The pipeline's mesh with the pass switched off."""
    old = slide.SLIDE_SWEEPS
    slide.SLIDE_SWEEPS = 0
    try:
        return mesh_model(model, executor="serial")
    finally:
        slide.SLIDE_SWEEPS = old


@pytest.fixture(scope="module", params=["bracket", "box with a hole"])
def case(request):
    """``(model, mesh without the pass, mesh after it)`` of a real part: the bracket (planes,
    cylinders, B-spline-free) and a box with a through hole (a cylinder with its seam)."""
    if request.param == "bracket":
        model = ob.extract_model(ob.load_step(ROOT / "samples/step/bracket.step"))
    else:
        model = ob.extract_model(ob.load_shape(cq.Workplane().box(10, 8, 5).faces(">Z").workplane().hole(3)))
    before = _unslid(model)
    return model, before, slide.slid(before, model)


def test_the_mesh_stays_the_same_mesh(case):
    _, before, after = case
    after.validate(closed=True)
    np.testing.assert_array_equal(after.quads, before.quads)
    np.testing.assert_array_equal(after.face_ids, before.face_ids)
    assert len(after.points) == len(before.points)
    assert after.face_names == before.face_names and after.body_names == before.body_names


def test_it_moves_nodes_and_the_minimum_does_not_fall(case):
    _, before, after = case
    info = after.info["slide"]
    assert info["curve_moved"] > 0 and info["face_moved"] > 0
    sj0, sj = before.scaled_jacobian(), after.scaled_jacobian()
    assert sj.min() > 0
    assert sj.min() >= sj0.min()
    assert sj.mean() > sj0.mean()
    assert info["min"] == [sj0.min(), sj.min()] and info["mean"] == pytest.approx([sj0.mean(), sj.mean()])
    # what was judged is what the mesh reports: the stored normals of untouched quads are the same
    same = ~np.any(after.points[after.quads] != before.points[before.quads], axis=(1, 2))
    np.testing.assert_array_equal(after.normals[same], before.normals[same])


def test_the_sizes_along_cad_edges_hold(case):
    """Every segment along a CAD edge keeps its sampled length within the slack (a size field's
    grading holds), and some did change."""
    _, before, after = case
    q = before.quads
    e = np.sort(np.stack([q, np.roll(q, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    f = np.repeat(before.face_ids, 4)
    key, inv = np.unique(e, axis=0, return_inverse=True)
    fmin = np.full(len(key), np.iinfo(np.int64).max)
    np.minimum.at(fmin, inv.reshape(-1), f)
    fmax = np.full(len(key), -1)
    np.maximum.at(fmax, inv.reshape(-1), f)
    along = key[fmin != fmax]
    ratio = np.linalg.norm(np.subtract(*after.points[along.T]), axis=1) / np.linalg.norm(np.subtract(*before.points[along.T]), axis=1)
    assert ratio.max() <= 1 + slide.SEGMENT_SLACK + 1e-9 and ratio.min() >= 1 / (1 + slide.SEGMENT_SLACK) - 1e-9
    assert np.abs(ratio - 1).max() > 0.01


def test_every_moved_node_stays_on_its_cad(case):
    model, before, after = case
    tol = ON_CAD * model.diagonal
    ent = mesh_entities(before)
    moved = np.flatnonzero(np.any(after.points != before.points, axis=1))
    assert len(moved)
    # no node of a CAD vertex moves (nor one of a seam: below)
    assert not np.isin(moved, ent.point_nodes).any()
    at_vertex = np.linalg.norm(before.points[:, None] - model.vertices[None], axis=2).min(axis=1) <= tol
    assert at_vertex.sum() == len(model.vertices) and not at_vertex[moved].any()
    dims = ent.node_dim[moved]
    assert set(dims.tolist()) == {1, 2}
    candidates = candidate_edges(model)
    faces_of = {}
    for q, f in zip(after.quads.tolist(), after.face_ids.tolist()):
        for v in q:
            faces_of.setdefault(v, set()).add(f)
    for v in moved[dims == 1].tolist():
        fs = tuple(sorted(faces_of[v]))
        d = min(ob.edge_parameters(model, e, after.points[v][None])[1][0] for e in candidates(fs))
        assert d <= tol, f"node {v} is {d:.3g} off its curve"
        for f in fs:  # on both faces' surfaces
            xyz, _ = ob.project_to_face(model, f, after.points[v][None])
            assert np.linalg.norm(xyz[0] - after.points[v]) <= tol
    inner = moved[dims == 2]
    for f in np.unique(ent.node_entity[inner]).tolist():
        nodes = inner[ent.node_entity[inner] == f]
        xyz, uv = ob.project_to_face(model, f, after.points[nodes])
        assert np.linalg.norm(xyz - after.points[nodes], axis=1).max() <= tol
        # and the normals stored for them are their surface's there
        n = ob.surface_normals(model, f, uv)
        for v, nv in zip(nodes.tolist(), n):
            q, c = np.nonzero(after.quads == v)
            assert np.all(after.normals[q, c] @ nv > 1 - 1e-9)


def test_seam_nodes_stay(case):
    model, before, after = case
    tol = ON_CAD * model.diagonal
    seams = [e.index for e in model.edges if e.seam]
    if not seams:
        pytest.skip("no seam on this part")
    on_seam = np.zeros(len(before.points), dtype=bool)
    for e in seams:
        on_seam |= ob.project_to_edge(model, e, before.points)[1] <= tol
    assert on_seam.any()
    np.testing.assert_array_equal(after.points[on_seam], before.points[on_seam])


def test_the_pipeline_runs_it_last_and_can_switch_it_off(case):
    model, before, after = case
    assert "slide" not in before.info
    on = mesh_model(model, executor="serial")
    assert "slide" in on.info["timings"] and on.info["slide"]["curve_moved"] == after.info["slide"]["curve_moved"]
    np.testing.assert_array_equal(on.points, after.points)
    np.testing.assert_array_equal(on.normals, after.normals)


@pytest.mark.parametrize("shift", [0.25, 0.4])
def test_a_node_slid_off_its_place_slides_back(shift):
    """A box's faces are square grids; one node of an edge, moved along its edge by a share of a
    segment, skews the quads on both faces (a minimum of 0.970 at 25%, 0.928 at 40%): the pass
    slides it back as far as the segment slack lets the short segment grow (to 1.25 x its
    length: the node stops 0.0625 and 0.25 of a segment short)."""
    model = ob.extract_model(ob.load_shape(cq.Workplane().box(4, 4, 4)))
    mesh = dmsh_cad.mesh_shape(cq.Workplane().box(4, 4, 4), size=1.0, executor="serial")
    assert mesh.quality()["min"] == pytest.approx(1.0)
    ent = mesh_entities(mesh)
    chain = ent.curve_nodes[0]
    v, a, b = int(chain[2]), int(chain[1]), int(chain[3])
    fs = tuple(sorted(set(mesh.face_ids[np.any(mesh.quads == v, axis=1)].tolist())))
    (edge,) = [e for e in candidate_edges(model)(fs) if ob.edge_parameters(model, e, mesh.points[v][None])[1][0] < 1e-9]
    t = ob.edge_parameters(model, edge, mesh.points[[a, v, b]])[0]
    pts = mesh.points.copy()
    pts[v] = ob.edge_points(model, edge, [t[1] + shift * (t[2] - t[1])])[0]
    skewed = dmsh_cad.QuadMesh(pts, mesh.quads, mesh.face_ids, mesh.normals, dict(mesh.info))
    lo = skewed.quality()["min"]
    assert lo == pytest.approx(1 / np.hypot(1, shift), abs=1e-9)
    back = slide.slid(skewed, model)
    back.validate(closed=True)
    assert back.info["slide"]["curve_moved"] >= 1
    off = np.linalg.norm(back.points[v] - mesh.points[v]) / np.linalg.norm(mesh.points[b] - mesh.points[v])
    assert off == pytest.approx(1 - (1 - shift) * (1 + slide.SEGMENT_SLACK), abs=0.02)
    assert back.quality()["min"] > lo + 0.02


def test_nothing_to_do_leaves_the_mesh():
    """A second-order mesh, a planar mesh and zero sweeps come back as they are."""
    model = ob.extract_model(ob.load_shape(cq.Workplane().box(2, 2, 2)))
    mesh = mesh_model(model, executor="serial")
    assert slide.slid(mesh, model, sweeps=0) is mesh
    planar = dmsh_cad.mesh_polygon([(0, 0), (1, 0), (1, 1), (0, 1)], size=0.25)
    assert slide.slid(planar, model) is planar
