"""Local size control: min and max size, segments per circle, sizes per face and edge (by
index and by name), a size field ``h(xyz) -> sizes`` and the ready fields (Distance,
threshold, growing, minimum)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

cq = pytest.importorskip("cadquery")
import dmsh_cad  # noqa: E402
import occ_bridge as ob  # noqa: E402
from dmsh_cad import OptionError, fields  # noqa: E402
from dmsh_cad.sizing import LocalSizes, edge_segments  # noqa: E402

pytestmark = pytest.mark.occ
ROOT = Path(__file__).resolve().parents[2]
BRACKET = ROOT / "samples/step/bracket.step"


def cad_edge_lengths(mesh):
    """``(lengths, midpoints)`` of the mesh edges on CAD edges: those between quads of two
    faces (a closed shell's CAD edges; every node of them is a node of a CAD edge)."""
    q = mesh.quads
    e = np.stack([q, np.roll(q, -1, axis=1)], axis=2).reshape(-1, 2)
    f = np.repeat(mesh.face_ids, 4)
    key = np.sort(e, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, f = key[order], f[order]
    same = np.all(key[1:] == key[:-1], axis=1)
    pairs = key[1:][same & (f[1:] != f[:-1])]
    a, b = mesh.points[pairs[:, 0]], mesh.points[pairs[:, 1]]
    return np.linalg.norm(b - a, axis=1), 0.5 * (a + b)


@pytest.fixture(scope="module")
def box_model():
    return ob.extract_model(ob.load_shape(cq.Workplane().box(10, 8, 5)))


def test_no_local_sizes_is_the_size_as_before(box_model):
    m = ob.extract_model(ob.load_step(BRACKET))
    np.testing.assert_array_equal(edge_segments(m, 3.0), edge_segments(m, 3.0, local=LocalSizes()))


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(min_size=-1), "min_size"),
        (dict(max_size=0), "max_size"),
        (dict(min_size=2, max_size=1), "above max_size"),
        (dict(segments_per_circle=2), "segments_per_circle"),
        (dict(faces={0: -1.0}), "face 0"),
        (dict(edges={1: float("nan")}), "edge 1"),
        (dict(field=3.0), "callable"),
        (dict(growth=-0.1), "growth"),
    ],
)
def test_bad_local_sizes_are_refused(kw, match):
    with pytest.raises(OptionError, match=match):
        LocalSizes(**kw)


def test_unknown_indices_are_refused(box_model):
    with pytest.raises(OptionError, match="no face 6"):
        edge_segments(box_model, 1.0, local=LocalSizes(faces={6: 0.5}))
    with pytest.raises(OptionError, match="no edge 99"):
        edge_segments(box_model, 1.0, local=LocalSizes(edges={99: 0.5}))


def test_max_size_caps_every_edge():
    mesh = dmsh_cad.mesh_shape(cq.Workplane().box(10, 8, 5), size=20.0, max_size=1.0, executor="serial")
    lengths, _ = cad_edge_lengths(mesh)
    assert lengths.max() <= 1.0 + 1e-9
    mesh.validate(closed=True)


def test_min_size_floors_the_curvature_rule():
    shape = cq.Workplane().cylinder(2, 0.5)
    fine = dmsh_cad.mesh_shape(shape, size=1.0, segments_per_circle=64, executor="serial")
    floored = dmsh_cad.mesh_shape(shape, size=1.0, segments_per_circle=64, min_size=0.2, executor="serial")
    lf, _ = cad_edge_lengths(fine)
    lm, _ = cad_edge_lengths(floored)
    assert lf.max() < 0.06 and lm.min() > 0.15


def test_segments_per_circle_sets_the_circles():
    shape = cq.Workplane().cylinder(2, 1.0)
    for spc in (16, 48):  # size 2: its floor (size / 20) lets a circle have 62 segments
        mesh = dmsh_cad.mesh_shape(shape, size=2.0, segments_per_circle=spc, executor="serial")
        counts = np.array(mesh.info["edge_segments"])
        model = ob.extract_model(ob.load_shape(shape))
        circles = [e.index for e in model.edges if not e.seam and not e.degenerate and abs(e.length - 2 * np.pi) < 1e-6]
        assert circles and all(spc <= counts[e] <= spc + 2 for e in circles)


def test_a_face_size_refines_that_face_only(box_model):
    top = max(range(6), key=lambda f: ob.uv_to_xyz(box_model, f, np.array([[0.0, 0.0]]))[0, 2])
    base = edge_segments(box_model, 2.0)
    local = edge_segments(box_model, 2.0, local=LocalSizes(faces={top: 0.5}))
    on_top = {ei for w in box_model.faces[top].wires for ei, _ in w}
    for e in range(len(box_model.edges)):
        if e in on_top:
            assert local[e] >= 3 * base[e]
        assert local[e] >= base[e]  # near the fine face the others grade down, never coarser


def test_an_edge_size_wins_over_its_faces(box_model):
    local = edge_segments(box_model, 2.0, local=LocalSizes(faces={0: 0.5}, edges={0: 4.0}), grading=0)
    assert local[0] == int(np.ceil(box_model.edges[0].length / 4.0 - 1e-6))


def test_face_sizes_by_name(tmp_path):
    from tests.occ_bridge.test_names import write_named_step

    path = write_named_step(tmp_path / "plate.step")
    coarse = dmsh_cad.mesh_step(path, size=2.5, executor="serial")
    fine = dmsh_cad.mesh_step(path, size=2.5, face_sizes={"top": 0.5}, executor="serial")
    (top,) = fine.faces_named("top")
    assert np.sum(fine.face_ids == top) > 4 * np.sum(coarse.face_ids == top)
    with pytest.raises(OptionError, match="no face or body named 'nothing'.*top"):
        dmsh_cad.mesh_step(path, size=2.5, face_sizes={"nothing": 0.5}, executor="serial")


def test_a_threshold_field_on_a_corpus_part():
    """The bracket sample with a Gmsh-style Distance + Threshold field around one corner: the
    mesh edges along its CAD edges follow the field (at most the field's size where they are,
    within the rounding of a segment count; fine near the corner, coarse away from it)."""
    model = ob.extract_model(ob.load_step(BRACKET))
    corner = model.vertices[0]
    lo, hi, d0, d1 = 0.5, 4.0, 5.0, 40.0
    field = fields.threshold(fields.Distance(points=[corner]), lo, hi, d0, d1)
    mesh = dmsh_cad.mesh_step(BRACKET, size=hi, size_field=field, executor="serial")
    mesh.validate(closed=True)
    lengths, mid = cad_edge_lengths(mesh)
    ratio = lengths / field(mid)
    assert np.quantile(ratio, 0.95) <= 1.1 and ratio.max() <= 1.5
    d = np.linalg.norm(mid - corner, axis=1)
    # measured: 0.49 near, 1.77 far (curvature and thin features refine the far ones too)
    assert np.median(lengths[d < d0]) <= 1.2 * lo
    assert np.median(lengths[d > d1]) > 2.5 * np.median(lengths[d < d0])
    plain = dmsh_cad.mesh_step(BRACKET, size=hi, executor="serial")
    lp, mp = cad_edge_lengths(plain)
    assert np.median(lp[np.linalg.norm(mp - corner, axis=1) < d0]) > 2.5 * np.median(lengths[d < d0])


def test_fields_values():
    d = fields.Distance(points=[[0, 0, 0]])
    x = np.array([[0.0, 0, 0], [3, 4, 0], [100, 0, 0]])
    np.testing.assert_allclose(d(x), [0, 5, 100])
    np.testing.assert_allclose(fields.threshold(d, 0.1, 1.0, 1.0, 11.0)(x), [0.1, 0.1 + 0.9 * 0.4, 1.0])
    np.testing.assert_allclose(fields.growing(d, 0.1, 0.5, size_max=2.0)(x), [0.1, 2.0, 2.0])
    g = fields.minimum(fields.growing(d, 0.1, 0.5), lambda p: np.full(len(p), 1.0))
    np.testing.assert_allclose(g(x), [0.1, 1.0, 1.0])


def test_distance_to_edges_and_faces(box_model):
    with pytest.raises(OptionError, match="measured on a model"):
        fields.Distance(edges=[0])(np.zeros((1, 3)))
    top = max(range(6), key=lambda f: ob.uv_to_xyz(box_model, f, np.array([[0.0, 0.0]]))[0, 2])
    d = fields.Distance(faces=[top], spacing=0.2).bind(box_model, 1.0)
    z = ob.uv_to_xyz(box_model, top, np.array([[0.0, 0.0]]))[0, 2]
    pts = np.array([[0.3, -0.7, z], [1.0, 1.0, z - 2.0], [20.0, 0.0, z]])
    got = d(pts)
    assert got[0] < 0.15 and abs(got[1] - 2.0) < 0.15 and abs(got[2] - 15.0) < 0.2
    e = fields.Distance(edges=[0]).bind(box_model, 1.0)
    a = box_model.vertices[box_model.edges[0].vertices[0]]
    assert e(a[None])[0] < 1e-9
    with pytest.raises(OptionError, match="no edge 99"):
        fields.Distance(edges=[99]).bind(box_model, 1.0)


@pytest.mark.parametrize(
    "field, match",
    [
        (lambda p: np.ones(3), "shape"),
        (lambda p: -np.ones(len(p)), "not positive"),
        (lambda p: 1 / 0, "ZeroDivisionError"),
    ],
)
def test_a_bad_size_field_is_one_clear_error(field, match):
    with pytest.raises(OptionError, match=match):
        dmsh_cad.mesh_shape(cq.Workplane().box(1, 1, 1), size=0.5, size_field=field, executor="serial")


def test_cli_sizes(tmp_path):
    out = tmp_path / "m.vtu"
    r = subprocess.run(
        [sys.executable, "-m", "dmsh_cad", "mesh", str(ROOT / "samples/step/cube.step"), "-o", str(out),
         "--size", "5", "--max-size", "2", "--face-size", "0=0.5", "--segments-per-circle", "24"],
        capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "dmsh_cad", "mesh", str(ROOT / "samples/step/cube.step"), "--face-size", "0=x"],
        capture_output=True, text=True, timeout=600,
    )
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "--face-size" in bad.stderr


def test_a_threshold_field_on_a_corpus_part_at_its_coarsest_edge():
    """trimesh's base_interface (a corpus part) at a coarse global size, a Distance + Threshold
    field centred on the middle of the edge that size leaves coarsest: the mesh there becomes
    three times finer, and the CAD-edge segments follow the field: 95% of them at most the
    field's size at their midpoint. Not all: a thin strip face's long sides are matched node for
    node and spaced evenly (a mapped grid, sizing.match_strip_sides), so a field that varies
    along a strip is followed there on average only (measured: the 95% quantile 0.96, the worst
    segment 1.67 times the field, on such a side)."""
    path = ROOT / "samples/step/trimesh_base_interface.step"
    model = ob.extract_model(ob.load_step(path))
    hi = model.diagonal / 15
    n = edge_segments(model, hi)
    coarse = max((e for e in model.edges if not e.degenerate), key=lambda e: e.length / n[e.index])
    plain_len = coarse.length / n[coarse.index]
    _, xyz = ob.sample_edge(model, coarse.index, 2)
    centre = xyz[1]
    lo, d0, d1 = hi / 8, model.diagonal / 20, model.diagonal / 3
    field = fields.threshold(fields.Distance(points=[centre]), lo, hi, d0, d1)
    mesh = dmsh_cad.mesh_step(path, size=hi, size_field=field, executor="serial")
    mesh.validate(closed=True)
    lengths, mid = cad_edge_lengths(mesh)
    ratio = lengths / field(mid)
    assert np.quantile(ratio, 0.95) <= 1.1
    near = lengths[np.linalg.norm(mid - centre, axis=1) < d0]
    assert len(near) >= 8 and np.median(near) < 0.5 * plain_len  # measured 9.9 against 29.9
