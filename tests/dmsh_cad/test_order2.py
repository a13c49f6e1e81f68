"""Second-order quads: quad9 and quad8 with every new node on the CAD, shared between
neighbours, checked by validate, written for Gmsh, Abaqus/CalculiX and VTK, read back."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

cq = pytest.importorskip("cadquery")
import meshio  # noqa: E402

import dmsh_cad  # noqa: E402
import occ_bridge as ob  # noqa: E402
from dmsh_cad import MeshingError, OptionError  # noqa: E402
from dmsh_cad.order2 import GAUSS_POINTS, gauss_scaled_jacobian, shape_derivatives  # noqa: E402

pytestmark = pytest.mark.occ
ROOT = Path(__file__).resolve().parents[2]
BRACKET = ROOT / "samples/step/bracket.step"


@pytest.fixture(scope="module")
def bracket9():
    return dmsh_cad.mesh_step(BRACKET, order=2, executor="serial")


@pytest.fixture(scope="module")
def bracket_model():
    return ob.extract_model(ob.load_step(BRACKET))


@pytest.mark.parametrize("nodes", [8, 9])
def test_shape_derivatives_are_exact_on_quadratics(nodes):
    dxi, deta = shape_derivatives(nodes)
    xi = np.array([-1, 1, 1, -1, 0, 1, 0, -1, 0.0])[:nodes]
    eta = np.array([-1, -1, 1, 1, -1, 0, 1, 0, 0.0])[:nodes]
    x, y = GAUSS_POINTS[:, 0], GAUSS_POINTS[:, 1]
    f = 2 + 3 * xi - eta + xi * xi - 2 * xi * eta + 0.5 * eta * eta  # in both spaces
    np.testing.assert_allclose(dxi @ f, 3 + 2 * x - 2 * y, atol=1e-12)
    np.testing.assert_allclose(deta @ f, -1 - 2 * x + y, atol=1e-12)


def test_gauss_scaled_jacobian_of_flat_and_folded_quad9():
    corners = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0.0]])
    mids = 0.5 * (corners + np.roll(corners, -1, axis=0))
    pts = np.vstack([corners, mids, corners.mean(0)])
    el = np.arange(9)[None]
    np.testing.assert_allclose(gauss_scaled_jacobian(pts, el), [1.0])
    bent = pts.copy()
    bent[4] = [1.0, 1.6, 0]  # the bottom mid-node pulled past the top edge: a fold
    assert gauss_scaled_jacobian(bent, el)[0] <= 0


def test_quad9_bracket_is_valid_and_conforming(bracket9):
    m = bracket9
    assert m.order == 2 and m.cell_type == "quad9" and m.elements.shape == (len(m.quads), 9)
    m.validate(closed=True)
    first = dmsh_cad.mesh_step(BRACKET, executor="serial")
    np.testing.assert_array_equal(m.quads, first.quads)  # the same corners, nodes appended
    np.testing.assert_array_equal(m.points[: len(first.points)], first.points)
    # one new node per mesh edge and one per quad: neighbours share their edge's node
    assert len(m.points) == len(first.points) + len(first.edges) + len(first.quads)
    q = m.quality()
    assert q["min"] > 0.3 and q["mean"] > 0.9 and q["quads"] == len(first.quads)


def test_every_new_node_lies_on_the_cad(bracket9, bracket_model):
    """Each mid-edge node is on the surface of every face its quads lie on (on a CAD edge: on
    both faces' surfaces, i.e. on the edge), each centre on its face: as OCC evaluates them."""
    m, model = bracket9, bracket_model
    tol = 1e-7 * model.diagonal
    mids, centres = m.high_order[:, :4], m.high_order[:, 4]
    worst = 0.0
    for f in np.unique(m.face_ids).tolist():
        sel = m.face_ids == f
        nodes = np.unique(np.concatenate([mids[sel].ravel(), centres[sel]]))
        on, _ = ob.project_to_face(model, f, m.points[nodes])
        worst = max(worst, float(np.linalg.norm(on - m.points[nodes], axis=1).max()))
    assert worst < tol
    # and they are not simply the straight midpoints where the CAD is curved
    chord = 0.5 * (m.points[m.quads] + m.points[np.roll(m.quads, -1, axis=1)])
    assert np.linalg.norm(m.points[mids] - chord, axis=2).max() > 1e-3 * model.diagonal


def test_validate_catches_unshared_mid_nodes(bracket9):
    high = bracket9.high_order.copy()
    high[0, 0] = high[0, 4]  # quad 0's first edge takes its own centre: its neighbour disagrees
    broken = dmsh_cad.QuadMesh(bracket9.points, bracket9.quads, bracket9.face_ids, bracket9.normals,
                               high_order=high)
    with pytest.raises(MeshingError, match="mid-edge|centre"):
        broken.validate()


def test_quad8_and_bad_orders():
    m = dmsh_cad.mesh_shape(cq.Workplane().cylinder(2, 1.0), order=2, serendipity=True, executor="serial")
    assert m.cell_type == "quad8" and m.elements.shape[1] == 8
    m.validate(closed=True)
    with pytest.raises(OptionError, match="order"):
        dmsh_cad.mesh_step(BRACKET, order=3)
    with pytest.raises(OptionError, match="serendipity"):
        dmsh_cad.mesh_step(BRACKET, serendipity=True)


@pytest.mark.parametrize("suffix", [".msh", ".vtu", ".inp", ".xdmf"])
def test_quad9_round_trips_through_meshio(bracket9, tmp_path, suffix):
    path = tmp_path / f"b{suffix}"
    bracket9.write(path)
    r = meshio.read(path)
    assert {c.type for c in r.cells} == {"quad9"}
    assert sum(len(c.data) for c in r.cells) == len(bracket9.quads)
    assert len(r.points) == len(bracket9.points)
    if suffix in (".msh", ".vtu"):
        back = dmsh_cad.read(path)
        assert back.cell_type == "quad9"
        np.testing.assert_allclose(back.points[back.elements], bracket9.points[bracket9.elements], atol=1e-12)
        back.validate()


def test_first_order_formats_refuse_second_order(bracket9, tmp_path):
    with pytest.raises(dmsh_cad.GeometryError, match="second-order"):
        bracket9.write(tmp_path / "b.obj")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(OptionError, match="S9R5"):
        bracket9.write(tmp_path / "b.inp", element="S4")


_GMSH_READ = r"""
import json, sys
import gmsh
gmsh.initialize(interruptible=False)
gmsh.option.setNumber("General.Terminal", 0)
gmsh.open(sys.argv[1])
types, tags, _ = gmsh.model.mesh.getElements(2)
names = sorted(gmsh.model.getPhysicalName(d, t) for d, t in gmsh.model.getPhysicalGroups(2))
curve_nodes = sum(len(gmsh.model.mesh.getNodes(1, t, includeBoundary=False)[0]) for _, t in gmsh.model.getEntities(1))
print(json.dumps({"types": [int(t) for t in types], "elements": int(sum(len(t) for t in tags)),
                  "names": names, "curve_nodes": curve_nodes}))
gmsh.finalize()
"""


def _gmsh_reads(path: Path) -> dict:
    import json

    r = subprocess.run([sys.executable, "-c", _GMSH_READ, str(path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_gmsh_reads_the_quad9_bracket(bracket9, tmp_path):
    pytest.importorskip("gmsh")
    path = tmp_path / "b9.msh"
    bracket9.write(path)
    got = _gmsh_reads(path)
    assert got["types"] == [10] and got["elements"] == len(bracket9.quads)  # 10: the 9-node quad
    assert got["names"] == sorted(f"face_{f}" for f in np.unique(bracket9.face_ids))
    # the mid-edge nodes on CAD edges are in the curve entities with the corners there
    first = dmsh_cad.read(path)
    assert got["curve_nodes"] > 2 * len(first.boundary_edges)


def test_gmsh_reads_named_groups_of_a_quad9_step(tmp_path):
    pytest.importorskip("gmsh")
    from tests.occ_bridge.test_names import write_named_step

    mesh = dmsh_cad.mesh_step(write_named_step(tmp_path / "plate.step"), size=2.0, order=2, executor="serial")
    mesh.validate(closed=True)
    mesh.write(tmp_path / "plate.msh")
    got = _gmsh_reads(tmp_path / "plate.msh")
    assert got["types"] == [10]
    assert {"top", "inlet", "plate"} <= set(got["names"])


@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) is not installed")
def test_calculix_runs_our_s8r_bracket(tmp_path):
    mesh = dmsh_cad.mesh_step(BRACKET, order=2, serendipity=True, executor="serial")
    mesh.write(tmp_path / "mesh.inp")
    assert "TYPE=S8R" in (tmp_path / "mesh.inp").read_text()
    fixed = int(mesh.face_ids[0])
    (tmp_path / "job.inp").write_text(
        "*INCLUDE, INPUT=mesh.inp\n"
        "*MATERIAL, NAME=STEEL\n*ELASTIC\n210000., 0.3\n*DENSITY\n7.85e-9\n"
        "*SHELL SECTION, ELSET=EALL, MATERIAL=STEEL\n0.5\n"
        "*STEP\n*STATIC\n"
        f"*BOUNDARY\nface_{fixed}, 1, 6\n"
        "*DLOAD\nEALL, GRAV, 9810., 0., 0., -1.\n"
        "*NODE PRINT, NSET=NALL\nU\n"
        "*END STEP\n"
    )
    run = subprocess.run(["ccx", "-i", "job"], cwd=tmp_path, capture_output=True, text=True, timeout=600,
                         env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert run.returncode == 0 and "*ERROR" not in run.stdout, run.stdout[-2000:]
    rows = [line.split() for line in (tmp_path / "job.dat").read_text().splitlines()]
    u = np.array([[float(x) for x in r[1:]] for r in rows if len(r) == 4 and r[0].isdigit()])
    assert len(u) == len(mesh.points) and np.all(np.isfinite(u)) and np.abs(u).max() > 0


def test_cli_order_2(tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "dmsh_cad", "mesh", str(BRACKET), *args],
                              capture_output=True, text=True, timeout=600, cwd=tmp_path)

    r = cli("--order", "2", "-o", "b.vtu")
    assert r.returncode == 0 and "quad9" in r.stdout, r.stderr
    assert dmsh_cad.read(tmp_path / "b.vtu").cell_type == "quad9"
    for args, says in ((["--serendipity", "-o", "c.msh"], "--order 2"), (["--order", "2", "-o", "c.obj"], ".obj")):
        bad = cli(*args)
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and says in bad.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.vtu"]
