"""Curves, pcurves and surfaces at given parameters (occ_bridge._params): the evaluations a node
that slides along a CAD edge or over a face needs."""

import numpy as np
import pytest

cq = pytest.importorskip("cadquery")
import occ_bridge as ob  # noqa: E402

pytestmark = pytest.mark.occ


@pytest.fixture(scope="module")
def holed():
    """A box with a through hole: lines, circles (closed edges), planes, a cylinder, a seam."""
    return ob.extract_model(ob.load_shape(cq.Workplane().box(10, 8, 5).faces(">Z").workplane().hole(3)))


def test_edge_parameters_invert_edge_points(holed):
    for e in holed.edges:
        t0, t1 = e.t_range
        t = np.linspace(t0, t1, 7)[1:-1]
        xyz = ob.edge_points(holed, e.index, t)
        back, d = ob.edge_parameters(holed, e.index, xyz)
        np.testing.assert_allclose(back, t, atol=1e-9 * max(1.0, abs(t1 - t0)))
        assert d.max() < 1e-9
        # points off the curve: their distance to it, and a parameter in its range
        off, d_off = ob.edge_parameters(holed, e.index, xyz + 0.01)
        assert np.all(d_off > 1e-4) and np.all((off >= t0) & (off <= t1))


def test_edge_parameters_at_the_ends(holed):
    for e in holed.edges:
        t0, t1 = e.t_range
        t, d = ob.edge_parameters(holed, e.index, holed.vertices[list(e.vertices)])
        assert d.max() < 1e-9
        assert t[0] in (t0, t1) and t[1] in (t0, t1)  # a closed edge's vertex is at either end


def test_edge_uv_lies_on_the_edge(holed):
    """The pcurve's UV on each face of an edge maps onto the curve's point."""
    for e in holed.edges:
        if e.seam:
            continue
        t = np.linspace(*e.t_range, 5)
        xyz = ob.edge_points(holed, e.index, t)
        for f in e.faces:
            uv = ob.edge_uv(holed, e.index, f, t)
            np.testing.assert_allclose(ob.uv_to_xyz(holed, f, uv), xyz, atol=1e-7)


def test_surface_points_normals_are_uv_to_xyz_and_surface_normals(holed):
    rng = np.random.default_rng(1)
    for f in holed.faces:
        umin, umax, vmin, vmax = f.uv_bounds
        uv = np.column_stack([rng.uniform(umin, umax, 20), rng.uniform(vmin, vmax, 20)])
        xyz, n = ob.surface_points_normals(holed, f.index, uv)
        np.testing.assert_allclose(xyz, ob.uv_to_xyz(holed, f.index, uv), rtol=0, atol=1e-12)
        np.testing.assert_allclose(n, ob.surface_normals(holed, f.index, uv), rtol=0, atol=1e-12)
