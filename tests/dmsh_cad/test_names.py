"""The CAD's names in the files: a STEP plate with a face ``top``, two faces ``inlet`` and the
solid ``plate`` meshed and written; Gmsh (in a process of its own) sees the physical groups,
the .inp has the sets, the .vtu the mapping; a STEP without names keeps ``face_<i>``; names
are made safe and unique per format."""

import re

import numpy as np
import pytest

pytest.importorskip("cadquery")
import meshio  # noqa: E402

import dmsh_cad  # noqa: E402
from dmsh_cad.groups import ABAQUS_NAME_MAX, face_groups, safe_name  # noqa: E402
from dmsh_cad.io import msh_physical_tags  # noqa: E402
from dmsh_cad.mesh import QuadMesh  # noqa: E402
from tests.dmsh_cad.test_io_clients import SAMPLES, gmsh_view  # noqa: E402
from tests.occ_bridge.test_names import write_named_step, write_pair_step  # noqa: E402

pytestmark = pytest.mark.occ
SIZE = 2.5  # coarse: a few dozen quads


@pytest.fixture(scope="module")
def plate(tmp_path_factory):
    path = write_named_step(tmp_path_factory.mktemp("named") / "plate.step")
    return dmsh_cad.mesh_step(path, size=SIZE, executor="serial")


def named_faces(mesh: QuadMesh, name: str) -> list[int]:
    return sorted(f for f, n in mesh.face_names.items() if n == name)


def test_the_mesh_carries_the_names(plate):
    assert sorted(plate.face_names.values()) == ["inlet", "inlet", "top"]
    assert plate.body_names == {"plate": tuple(range(6))}
    (top,) = named_faces(plate, "top")
    assert plate.points[np.unique(plate.quads[plate.face_ids == top]), 2] == pytest.approx(2)
    for f in named_faces(plate, "inlet"):
        xs = plate.points[np.unique(plate.quads[plate.face_ids == f]), 0]
        assert np.ptp(xs) == 0 and xs[0] in (0, 10)
    assert plate.faces_named("inlet") == tuple(named_faces(plate, "inlet"))
    assert plate.faces_named("plate") == tuple(range(6)) and plate.faces_named("nothing") == ()
    assert plate.scaled(2).face_names == plate.face_names  # a copy keeps them
    with pytest.raises(TypeError):
        plate.face_names[0] = "x"


def test_gmsh_sees_the_names_as_physical_groups(plate, tmp_path):
    path = tmp_path / "plate.msh"
    plate.write(path)
    seen = gmsh_view(path)
    assert not [m for m in seen["log"] if m.startswith("Error")], seen["log"]
    unnamed = sorted(set(range(6)) - set(plate.face_names))
    assert set(seen["groups"]) == {"top", "inlet", "plate", *(f"face_{f}" for f in unnamed)}
    inlet = named_faces(plate, "inlet")
    # one physical group holding both inlet surfaces (entity tag = face id + 1)
    dim, tag, ents = seen["groups"]["inlet"]
    assert dim == 2 and sorted(ents) == [f + 1 for f in inlet] and tag == inlet[0] + 1
    assert sorted(seen["groups"]["top"][2]) == [f + 1 for f in named_faces(plate, "top")]
    assert sorted(seen["groups"]["plate"][2]) == list(range(1, 7))
    for f in unnamed:
        assert seen["groups"][f"face_{f}"][1:] == (f + 1, [f + 1])
    assert sum(seen["quads"][f + 1] for f in inlet) == int(np.isin(plate.face_ids, inlet).sum())
    back = dmsh_cad.read(path)  # the faces come back whole, though two share a group
    np.testing.assert_array_equal(back.face_ids, plate.face_ids)
    np.testing.assert_array_equal(back.quads, plate.quads)


def test_inp_has_a_set_per_name(plate, tmp_path):
    path = tmp_path / "plate.inp"
    plate.write(path)
    text = path.read_text()
    sets = re.findall(r"^\*ELSET, ELSET=(\w+)$", text, flags=re.M)
    unnamed = sorted(set(range(6)) - set(plate.face_names))
    assert set(sets) == {"top", "inlet", "plate", *(f"face_{f}" for f in unnamed)}
    assert sets == [g.name for g in face_groups(plate, "abaqus")] and sets[-1] == "plate"
    back = meshio.read(path)
    inlet = named_faces(plate, "inlet")
    np.testing.assert_array_equal(
        back.cell_sets["inlet"][0], np.flatnonzero(np.isin(plate.face_ids, inlet))
    )
    in_inlet = np.isin(plate.face_ids, inlet)
    np.testing.assert_array_equal(back.point_sets["inlet"], np.unique(plate.quads[in_inlet]))
    np.testing.assert_array_equal(back.cell_sets["plate"][0], np.arange(len(plate.quads)))


def test_vtu_maps_names_for_paraview(plate, tmp_path):
    path = tmp_path / "plate.vtu"
    plate.write(path)
    back = meshio.read(path)
    np.testing.assert_array_equal(back.cell_data["face_id"][0], plate.face_ids)
    name_id = back.cell_data["name_id"][0]
    ids = {k[5:]: int(v[0]) for k, v in back.field_data.items() if k.startswith("name:")}
    assert set(ids) == {"top", "inlet"} and sorted(ids.values()) == [0, 1]
    for name, k in ids.items():
        np.testing.assert_array_equal(
            name_id == k, np.isin(plate.face_ids, named_faces(plate, name))
        )
    assert set(name_id[~np.isin(plate.face_ids, list(plate.face_names))].tolist()) == {-1}
    np.testing.assert_array_equal(back.field_data["body:plate"], np.arange(6))
    again = dmsh_cad.read(path)
    assert again.face_names == plate.face_names and again.body_names == plate.body_names


def test_a_step_without_names_keeps_face_i(tmp_path):
    mesh = dmsh_cad.mesh_step(SAMPLES / "cube.step", size=5.0, executor="serial")
    assert mesh.face_names == {} and mesh.body_names == {}
    mesh.write(tmp_path / "c.msh")
    mesh.write(tmp_path / "c.inp")
    mesh.write(tmp_path / "c.vtu")
    seen = gmsh_view(tmp_path / "c.msh")
    assert set(seen["groups"]) == {f"face_{f}" for f in range(6)}
    assert all(seen["groups"][f"face_{f}"][1:] == (f + 1, [f + 1]) for f in range(6))
    sets = re.findall(r"^\*ELSET, ELSET=(\w+)$", (tmp_path / "c.inp").read_text(), flags=re.M)
    assert sets == [f"face_{f}" for f in range(6)]
    back = meshio.read(tmp_path / "c.vtu")
    assert "name_id" not in back.cell_data and back.field_data == {}


def test_mesh_shape_takes_build123d_labels(tmp_path):
    bd = pytest.importorskip("build123d")
    box = bd.Box(10, 8, 2)
    box.label = "plate"
    lid = bd.Pos(0, 0, 6) * bd.Face.make_rect(4, 4)
    lid.label = "lid"
    mesh = dmsh_cad.mesh_shape(bd.Compound(children=[box, lid]), size=SIZE, executor="serial")
    (face,) = named_faces(mesh, "lid")
    assert mesh.points[np.unique(mesh.quads[mesh.face_ids == face]), 2] == pytest.approx(6)
    assert set(mesh.body_names) == {"plate"} and face not in mesh.body_names["plate"]
    mesh.write(tmp_path / "b.msh")
    seen = gmsh_view(tmp_path / "b.msh")
    assert {"lid", "plate"} <= set(seen["groups"]) and seen["groups"]["lid"][2] == [face + 1]


def test_fragment_carries_the_names_onto_the_mesh(tmp_path):
    mesh = dmsh_cad.mesh_step(
        write_pair_step(tmp_path / "pair.step"), size=SIZE, fragment=True, executor="serial"
    )
    contact = mesh.faces_named("contact")
    shared = set(mesh.body_names["big"]) & set(mesh.body_names["small"])
    assert len(contact) == 3 and len(shared) == 1 and shared <= set(contact)
    xs = mesh.points[np.unique(mesh.quads[np.isin(mesh.face_ids, contact)]), 0]
    assert xs == pytest.approx(10)
    mesh.write(tmp_path / "pair.inp")
    back = meshio.read(tmp_path / "pair.inp")
    np.testing.assert_array_equal(
        back.cell_sets["contact"][0], np.flatnonzero(np.isin(mesh.face_ids, contact))
    )


def _mesh(face_names=None, body_names=None, faces=3):
    """``faces`` unit squares in a row, quad i on face i."""
    pts = [(x, y) for x in range(faces + 1) for y in (0, 1)]
    quads = [(2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1) for i in range(faces)]
    return QuadMesh(
        np.array(pts, float),
        quads,
        np.arange(faces),
        face_names=face_names or {},
        body_names=body_names or {},
    )


def test_names_made_safe_per_format():
    assert safe_name('in"let 1', "gmsh") == "in_let 1"
    assert safe_name("Einlaß (oben)", "abaqus") == "Einla_oben"
    assert safe_name("Öffnung-2", "abaqus") == "Offnung_2"
    assert safe_name("1st inlet", "abaqus") == "n_1st_inlet"
    assert safe_name("入口", "abaqus") == "name" and safe_name("入口", "gmsh") == "name"
    assert len(safe_name("x" * 200, "abaqus")) == ABAQUS_NAME_MAX
    assert safe_name("wall/left side", "field") == "wall_left_side"


def test_group_names_are_unique_and_face_i_is_kept():
    mesh = _mesh({0: "Top", 1: "top", 2: "face_1"}, faces=4)  # face 3 unnamed
    gmsh = {g.name: g.faces for g in face_groups(mesh, "gmsh")}
    assert gmsh == {"Top": (0,), "top": (1,), "face_1": (2,), "face_3": (3,)}
    abaqus = [(g.name, g.faces) for g in face_groups(mesh, "abaqus")]
    # case-insensitive there: "top" and the face called "face_1" get a suffix
    assert abaqus == [("Top", (0,)), ("top_2", (1,)), ("face_1", (2,)), ("face_3", (3,))]
    mesh = _mesh({0: "a", 1: "face_2"}, {"EALL": (0, 1, 2)})
    names = [g.name for g in face_groups(mesh, "abaqus")]
    assert names == ["a", "face_2_2", "face_2", "EALL_2"]  # face 2 keeps its own; EALL is ours
    long = _mesh({0: "x" * 90, 1: "x" * 95})
    assert [len(g.name) for g in face_groups(long, "abaqus")[:2]] == [80, 80]
    assert len({g.name for g in face_groups(long, "abaqus")}) == 3


def test_same_names_share_a_group_and_tags_keep_face_i():
    mesh = _mesh({0: "wall", 2: "wall"}, {"part": (0, 1, 2)})
    groups = face_groups(mesh, "gmsh")
    assert [(g.name, g.faces, g.kind) for g in groups] == [
        ("wall", (0, 2), "named"),
        ("face_1", (1,), "face"),
        ("part", (0, 1, 2), "body"),
    ]
    assert msh_physical_tags(groups) == [1, 2, 4]
    # a face not in the mesh (skipped) is in no group, an empty body is left out
    partial = QuadMesh(
        mesh.points,
        mesh.quads[:2],
        [0, 1],
        face_names={0: "wall", 2: "wall"},
        body_names={"gone": (2,), "part": (0, 1, 2)},
    )
    assert [(g.name, g.faces) for g in face_groups(partial, "gmsh")] == [
        ("wall", (0,)),
        ("face_1", (1,)),
        ("part", (0, 1)),
    ]


def test_bad_names_are_refused():
    with pytest.raises(dmsh_cad.MeshingError, match="face_names"):
        _mesh({-1: "x"})
    with pytest.raises(dmsh_cad.MeshingError, match="face_names"):
        _mesh({0: ""})
    with pytest.raises(dmsh_cad.MeshingError, match="body_names"):
        _mesh(body_names={"b": ("zero",)})


def test_info_lists_the_names(tmp_path):
    import subprocess
    import sys

    path = write_named_step(tmp_path / "plate.step")
    r = subprocess.run([sys.executable, "-m", "dmsh_cad", "info", str(path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "bodies: plate (6 faces)" in r.stdout
    assert r.stdout.count("name 'inlet'") == 2 and r.stdout.count("name 'top'") == 1
