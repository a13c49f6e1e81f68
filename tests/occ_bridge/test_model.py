"""occ_bridge on shapes built in code: topology, seams, sampling, UV loops."""

import numpy as np
import pytest

cq = pytest.importorskip("cadquery")
import occ_bridge as ob  # noqa: E402
from agents.geometry.loops import signed_area  # noqa: E402

pytestmark = pytest.mark.occ


def model(shape):
    return ob.extract_model(ob.load_shape(shape))


def test_box_topology():
    m = model(cq.Workplane().box(10, 8, 5))
    assert (len(m.faces), len(m.edges), len(m.vertices)) == (6, 12, 8)
    assert all(len(e.faces) == 2 and not e.seam and not e.degenerate for e in m.edges)
    assert sorted(round(e.length, 9) for e in m.edges) == [5] * 4 + [8] * 4 + [10] * 4
    np.testing.assert_allclose(m.bbox, [[-5, -4, -2.5], [5, 4, 2.5]], atol=1e-6)
    assert sum(f.area for f in m.faces) == pytest.approx(2 * (80 + 50 + 40))


def test_cylinder_seam_and_uv_loops():
    m = model(cq.Workplane().cylinder(4, 2))
    cyl = [f for f in m.faces if f.surface == "cylinder"]
    assert len(cyl) == 1
    seams = [e for e in m.edges if e.seam]
    assert len(seams) == 1 and seams[0].faces == (cyl[0].index,)
    n = 6
    params = {e.index: ob.sample_edge(m, e.index, n)[0] for e in m.edges}
    (uv, keys), = ob.face_uv_loops(m, cyl[0].index, params)
    assert len(uv) == 4 * n  # two circles and the seam twice
    assert signed_area(uv) == pytest.approx(2 * np.pi * 4)  # CCW, u in [0, 2pi], v in [0, 4]
    seam_keys = [k for k in keys if k[0] == seams[0].index]
    assert len(seam_keys) == 2 * n and len(set(seam_keys)) == n + 1  # shared ids, both sides
    # the two uses of a seam node are a period apart in u
    first = {k: p for k, p in zip(keys, uv) if k[0] == seams[0].index}
    us = sorted({round(p[0], 6) for k, p in zip(keys, uv) if k[0] == seams[0].index})
    assert us == [0.0, round(2 * np.pi, 6)] and first


def test_sampling_is_even_in_arc_length_and_hits_vertices():
    m = model(cq.Workplane().cylinder(4, 2))
    circle = next(e for e in m.edges if not e.seam)
    t, xyz = ob.sample_edge(m, circle.index, 8)
    seg = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    np.testing.assert_allclose(seg, seg.mean(), rtol=1e-6)
    np.testing.assert_allclose(xyz[0], m.vertices[circle.vertices[0]])
    assert circle.length == pytest.approx(4 * np.pi)
    assert np.allclose(circle.curvature, 0.5)


def test_reversed_faces_and_normals_point_out():
    m = model(cq.Workplane().box(2, 2, 2))
    params = {e.index: ob.sample_edge(m, e.index, 2)[0] for e in m.edges}
    for f in m.faces:
        (uv, _), = ob.face_uv_loops(m, f.index, params)
        c = uv.mean(axis=0, keepdims=True)
        p = ob.uv_to_xyz(m, f.index, c)[0]
        nrm = ob.surface_normals(m, f.index, c)[0]
        assert np.dot(p, nrm) > 0.99  # outward on a centred box


def test_build123d_and_topods_inputs():
    bd = pytest.importorskip("build123d")
    m = model(bd.Box(1, 2, 3))
    assert len(m.faces) == 6
    m2 = model(cq.Workplane().sphere(1).val().wrapped)
    assert any(e.degenerate for e in m2.edges)


def test_bad_inputs(tmp_path):
    with pytest.raises(ob.OccError, match="no such file"):
        ob.load_step(tmp_path / "nope.step")
    junk = tmp_path / "junk.step"
    junk.write_text("hello")
    with pytest.raises(ob.OccError, match="not a STEP"):
        ob.load_step(junk)
    with pytest.raises(ob.OccError):
        ob.load_shape(42)


def test_cross_and_norm_helpers_are_numpys_bit_for_bit():
    from occ_bridge._occ import _cross, _norm

    rng = np.random.default_rng(5)
    for k in (0, 1, 7, 64):
        a = rng.normal(size=(k, 3)) * 10 ** rng.uniform(-6, 6, size=(k, 1))
        b = rng.normal(size=(k, 3))
        assert np.array_equal(_cross(a, b), np.cross(a, b).reshape(-1, 3))
        assert np.array_equal(_norm(a), np.linalg.norm(a, axis=1))
