"""The written files, read by their real clients: Gmsh opens our .msh (one physical group per
CAD face, the same quads and nodes), meshio reads .vtu, .xdmf and .inp back, and CalculiX runs a
static shell analysis on our .inp with the boundary condition on one face's node set."""

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cadquery")
import meshio  # noqa: E402

import dmsh_cad  # noqa: E402
from dmsh_cad.errors import OptionError  # noqa: E402
from dmsh_cad.groups import face_groups  # noqa: E402
from dmsh_cad.io import mesh_entities  # noqa: E402

pytestmark = pytest.mark.occ
ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "samples" / "step"
CORPUS = ROOT.parent / "shared" / "step-corpus"

# the default suite's parts: the thin plate (a corpus part) is the one whose faces had no entity;
# a real part takes 20 s or more to mesh on two cores, so the others run with -m slow
QUICK = [SAMPLES / "cube.step", SAMPLES / "bracket.step", SAMPLES / "nist_ftc09_thinplate.stp"]
SIZE = {"nist_ftc09_thinplate.stp": 20.0}  # coarser than its default (13.5): a little faster
# every STEP part of the samples and the corpus, once by name
EVERY = list({p.name: p for p in sorted(CORPUS.glob("*.st*p")) + sorted(SAMPLES.glob("*.st*p"))}.values())


def _param(path: Path, *marks):
    skip = pytest.mark.skipif(not path.exists(), reason=f"{path.name} is not here")
    return pytest.param(path, id=path.stem, marks=[skip, *marks])


_meshes: dict[Path, dmsh_cad.QuadMesh] = {}


def meshed(path: Path) -> dmsh_cad.QuadMesh:
    """Each part meshed once per session."""
    if path not in _meshes:
        _meshes[path] = dmsh_cad.mesh_step(path, size=SIZE.get(path.name))
    return _meshes[path]


#: run in a process of its own: Gmsh's wheel carries its own OpenCASCADE, and two OCC builds in
#: one process (ours through OCP) can crash it; Gmsh also catches a crash itself and exits
#: quietly, which would end the whole test session without a word
_GMSH_VIEW = r"""
import json, sys
import numpy as np
import gmsh
path, out = sys.argv[1], sys.argv[2]
gmsh.initialize(["-noenv"], readConfigFiles=False)
try:
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.logger.start()
    gmsh.open(path)
    log = gmsh.logger.get()
    groups = {}
    for dim, tag in gmsh.model.getPhysicalGroups():
        ents = gmsh.model.getEntitiesForPhysicalGroup(dim, tag)
        groups[gmsh.model.getPhysicalName(dim, tag)] = (dim, tag, [int(e) for e in ents])
    quads, types_seen = {}, []
    for _, tag in gmsh.model.getEntities(2):
        types, elems, _ = gmsh.model.mesh.getElements(2, tag)
        types_seen.append([int(t) for t in types])
        quads[str(tag)] = sum(len(e) for e in elems)
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    per_dim = {str(d): len(gmsh.model.mesh.getNodes(d, -1)[0]) for d in range(3)}
    entities = {str(d): len(gmsh.model.getEntities(d)) for d in range(3)}
    np.savez(out + ".npz", node_tags=np.asarray(node_tags), coords=np.asarray(coords).reshape(-1, 3))
    with open(out + ".json", "w") as f:
        json.dump({"log": log, "groups": groups, "quads": quads, "types": types_seen, "entities": entities, "nodes_per_dim": per_dim}, f)
finally:
    gmsh.logger.stop()
    gmsh.finalize()
"""


def gmsh_view(path: Path) -> dict:
    """What Gmsh itself sees in a .msh (physical groups, quads per face entity, nodes, log),
    read by Gmsh in a process of its own (:data:`_GMSH_VIEW`)."""
    import json
    import sys

    pytest.importorskip("gmsh")
    out = str(path.with_suffix(".gmsh-view"))
    r = subprocess.run([sys.executable, "-c", _GMSH_VIEW, str(path), out], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    with open(out + ".json") as f:
        seen = json.load(f)
    arrays = np.load(out + ".npz")
    assert all(t in ([3], []) for t in seen["types"]), seen["types"]  # 3: 4-node quadrangle, nothing else
    return {
        "log": seen["log"],
        "groups": {k: (v[0], v[1], v[2]) for k, v in seen["groups"].items()},
        "quads": {int(k): v for k, v in seen["quads"].items()},
        "node_tags": arrays["node_tags"],
        "coords": arrays["coords"],
        "entities": {int(k): v for k, v in seen["entities"].items()},
        "nodes_per_dim": {int(k): v for k, v in seen["nodes_per_dim"].items()},
    }


def check_gmsh_opens(mesh: dmsh_cad.QuadMesh, path: Path) -> None:
    mesh.write(path)
    seen = gmsh_view(path)
    assert not [m for m in seen["log"] if m.startswith("Error")], seen["log"]
    faces = np.unique(mesh.face_ids)
    # a physical group per group of faces: face_<i> for a face without a name (its entity, tag
    # i + 1), one per CAD name of faces and one per named body (tests/dmsh_cad/test_names.py)
    groups = face_groups(mesh, "gmsh")
    assert set(seen["groups"]) == {g.name for g in groups}
    for g in groups:
        dim, tag, ents = seen["groups"][g.name]
        assert (dim, sorted(ents)) == (2, [f + 1 for f in g.faces])
        if g.kind == "face":
            assert g.name == f"face_{g.faces[0]}" and tag == g.faces[0] + 1
    for f in faces:
        assert seen["quads"][f + 1] == int((mesh.face_ids == f).sum())
    assert sum(seen["quads"].values()) == len(mesh.quads)
    assert seen["entities"][2] == len(faces)
    # every node once, where we put it; the CAD edges and vertices are curves and points
    order = np.argsort(seen["node_tags"])
    np.testing.assert_array_equal(seen["node_tags"][order], np.arange(1, len(mesh.points) + 1))
    np.testing.assert_allclose(seen["coords"][order], mesh.points, rtol=0, atol=1e-12 * np.abs(mesh.points).max())
    ent = mesh_entities(mesh)
    assert seen["entities"][0] == len(ent.point_nodes) and seen["entities"][1] == len(ent.curve_nodes)
    assert seen["nodes_per_dim"][0] == len(ent.point_nodes) > 0
    assert seen["nodes_per_dim"][1] == int((ent.node_dim == 1).sum()) > 0
    # and our reader gives back the mesh it was written from, nodes in their order
    back = dmsh_cad.read(path)
    np.testing.assert_array_equal(back.points, mesh.points)
    np.testing.assert_array_equal(back.quads, mesh.quads)
    np.testing.assert_array_equal(back.face_ids, mesh.face_ids)


@pytest.mark.parametrize("path", [_param(p) for p in QUICK])
def test_gmsh_opens_our_msh(path, tmp_path):
    check_gmsh_opens(meshed(path), tmp_path / f"{path.stem}.msh")


@pytest.mark.slow
@pytest.mark.parametrize("path", [_param(p) for p in EVERY if p.name not in {q.name for q in QUICK}])
def test_gmsh_opens_our_msh_of_every_corpus_part(path, tmp_path):
    check_gmsh_opens(meshed(path), tmp_path / f"{path.stem}.msh")


def test_entities_of_a_cube_are_its_vertices_edges_and_faces():
    mesh = meshed(SAMPLES / "cube.step")
    ent = mesh_entities(mesh)
    assert len(ent.point_nodes) == 8 and len(ent.curve_nodes) == 12
    assert all(len(fs) == 2 for fs in ent.curve_faces)
    # the corners are the nodes in three faces
    faces_at = [set() for _ in mesh.points]
    for q, f in zip(mesh.quads.tolist(), mesh.face_ids.tolist()):
        for v in q:
            faces_at[v].add(f)
    assert sorted(ent.point_nodes.tolist()) == [v for v, fs in enumerate(faces_at) if len(fs) == 3]
    # a node inside a curve is in its two faces; a node inside a face, in that face only
    for c, chain in enumerate(ent.curve_nodes):
        assert all(faces_at[v] == set(ent.curve_faces[c]) for v in chain[1:-1].tolist())
    inner = np.flatnonzero(ent.node_dim == 2)
    assert all(faces_at[v] == {ent.node_entity[v]} for v in inner.tolist())


def test_closed_edges_get_a_vertex_of_their_own():
    mesh = meshed(SAMPLES / "cylinder.step")
    ent = mesh_entities(mesh)
    # two circles, each bounding the side and one cap, closing on one point
    assert len(ent.curve_nodes) == 2 and len(ent.point_nodes) == 2
    for chain, (a, b) in zip(ent.curve_nodes, ent.curve_points):
        assert chain[0] == chain[-1] and a == b


@pytest.mark.parametrize("suffix", [".vtu", ".xdmf", ".inp"])
def test_meshio_reads_back_what_we_wrote(suffix, tmp_path):
    mesh = meshed(SAMPLES / "nist_ftc09_thinplate.stp")
    path = tmp_path / f"tp{suffix}"
    mesh.write(path)
    back = meshio.read(path)
    assert [c.type for c in back.cells] == ["quad"]
    np.testing.assert_array_equal(back.cells[0].data, mesh.quads)
    np.testing.assert_allclose(back.points, mesh.points, rtol=2e-9, atol=1e-12)
    if suffix == ".inp":
        faces = np.unique(mesh.face_ids)
        assert {f"face_{f}" for f in faces} <= set(back.cell_sets) & set(back.point_sets)
        for f in faces:
            sel = mesh.face_ids == f
            np.testing.assert_array_equal(back.cell_sets[f"face_{f}"][0], np.flatnonzero(sel))
            np.testing.assert_array_equal(back.point_sets[f"face_{f}"], np.unique(mesh.quads[sel]))
    else:
        np.testing.assert_array_equal(back.cell_data["face_id"][0], mesh.face_ids)


def test_inp_elements_coordinates_and_options(tmp_path):
    mesh = meshed(SAMPLES / "cube.step")
    path = tmp_path / "c.inp"
    mesh.write(path)
    text = path.read_text()
    assert "*ELEMENT, TYPE=S4, ELSET=EALL" in text and "CAX4P" not in text
    node_lines = text.split("*NODE, NSET=NALL\n")[1].split("*")[0].splitlines()
    assert len(node_lines) == len(mesh.points)
    # coordinates as %.9e: every field short enough for a solver's line
    assert all(re.fullmatch(r"\d+(, -?\d\.\d{9}e[+-]\d\d){3}", ln) for ln in node_lines)
    assert max(len(ln) for ln in text.splitlines()) <= 132
    for element in ("S4R", "M3D4", "SFM3D4"):
        mesh.write(path, element=element)
        assert f"*ELEMENT, TYPE={element}, ELSET=EALL" in path.read_text()
    with pytest.raises(OptionError, match="S4R"):
        mesh.write(tmp_path / "bad.inp", element="CAX4P")
    with pytest.raises(TypeError):
        mesh.write(tmp_path / "bad.msh", element="S4")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.inp"]


def _displacements(dat: Path) -> dict[int, np.ndarray]:
    out = {}
    for line in dat.read_text().splitlines():
        fields = line.split()
        if len(fields) == 4 and fields[0].isdigit():
            out[int(fields[0])] = np.array([float(x) for x in fields[1:]])
    return out


@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) is not installed")
def test_calculix_runs_a_static_shell_analysis_on_our_inp(tmp_path):
    mesh = meshed(SAMPLES / "bracket.step")
    mesh.write(tmp_path / "mesh.inp")
    fixed = int(mesh.face_ids[0])
    fixed_nodes = set(np.unique(mesh.quads[mesh.face_ids == fixed]).tolist())
    # the pressure goes on a face that shares no node with the fixed one
    loaded = next(f for f in np.unique(mesh.face_ids)
                  if not fixed_nodes & set(np.unique(mesh.quads[mesh.face_ids == f]).tolist()))
    (tmp_path / "job.inp").write_text(
        "*INCLUDE, INPUT=mesh.inp\n"
        "*MATERIAL, NAME=STEEL\n*ELASTIC\n210000., 0.3\n"
        "*SHELL SECTION, ELSET=EALL, MATERIAL=STEEL\n0.5\n"
        "*STEP\n*STATIC\n"
        f"*BOUNDARY\nface_{fixed}, 1, 6\n"
        f"*DLOAD\nface_{loaded}, P, 1.0\n"
        "*NODE PRINT, NSET=NALL\nU\n"
        "*END STEP\n"
    )
    env = dict(os.environ, OMP_NUM_THREADS="1")
    run = subprocess.run(["ccx", "-i", "job"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300, env=env)
    assert run.returncode == 0, run.stdout[-2000:]
    assert "*ERROR" not in run.stdout, run.stdout[-2000:]
    u = _displacements(tmp_path / "job.dat")
    assert sorted(u) == list(range(1, len(mesh.points) + 1))
    uu = np.array([u[k] for k in sorted(u)])
    assert np.all(np.isfinite(uu))
    size = np.linalg.norm(uu, axis=1)
    assert size.max() > 0
    # the fixed face's set held (to round-off: CalculiX expands shells into bricks and back)
    assert size[sorted(fixed_nodes)].max() <= 1e-12 * size.max()
