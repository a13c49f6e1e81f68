"""Touching and overlapping bodies (issue 11, item 6): ``fragment=True`` cuts them along one
another in the CAD kernel, so that their interface is one set of faces meshed once and shared;
without it the interface is meshed once per body, and ``info["coincident_nodes"]`` and the CLI
summary say how many nodes were left apart."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("OCP")

import cadquery as cq  # noqa: E402

import occ_bridge as ob  # noqa: E402
from dmsh_cad import cli  # noqa: E402
from dmsh_cad.errors import OptionError  # noqa: E402
from dmsh_cad.surface import mesh_shape  # noqa: E402

pytestmark = pytest.mark.occ


def box(x, y, z, at=(0, 0, 0)):
    return cq.Workplane().box(x, y, z, centered=False).translate(at).val()


def pair(other) -> cq.Compound:
    return cq.Compound.makeCompound([box(10, 10, 10), other])


def nodes_on_plane_x(mesh, x: float, face_ids) -> set[int]:
    """The nodes, on the plane ``x``, of the quads of the faces ``face_ids``."""
    sel = np.isin(mesh.face_ids, list(face_ids))
    ids = np.unique(mesh.quads[sel])
    return {int(i) for i in ids if abs(mesh.points[i, 0] - x) < 1e-9}


def faces_off_plane(mesh, x: float) -> list[set[int]]:
    """The faces of each body (by which side of the plane ``x`` their quads' centres lie),
    leaving out the faces lying on the plane."""
    c = mesh.points[mesh.quads].mean(axis=1)[:, 0]
    left = set(np.unique(mesh.face_ids[c < x - 1e-6]).tolist())
    right = set(np.unique(mesh.face_ids[c > x + 1e-6]).tolist())
    return [left, right]


def test_touching_boxes_share_their_interface_when_fragmented():
    shape = pair(box(10, 10, 10, at=(10, 0, 0)))
    apart = mesh_shape(shape, size=2.0, workers=1).validate()
    joined = mesh_shape(shape, size=2.0, workers=1, fragment=True).validate(closed=True)
    # apart: twelve faces, two on x = 10, with 6 x 6 coincident pairs of nodes
    assert len(np.unique(apart.face_ids)) == 12
    assert apart.info["coincident_nodes"] == 72
    assert apart.info["fragment"] is False
    # joined: the interface is one face, its nodes are those of both bodies' side faces
    assert len(np.unique(joined.face_ids)) == 11
    assert joined.info["coincident_nodes"] == 0
    assert joined.info["fragment"] is True and joined.info["timings"]["fragment"] >= 0
    left, right = faces_off_plane(joined, 10.0)
    assert nodes_on_plane_x(joined, 10.0, left) == nodes_on_plane_x(joined, 10.0, right)
    assert len(joined.quads) == len(apart.quads) - 25  # the interface's 5 x 5 quads once
    assert joined.quality()["min"] > 0.99


def test_a_small_box_on_a_face_is_sewn_into_it():
    """Non-matching interface: the small box's face lies inside the large one's; fragmented,
    the large face gets a hole where the small box stands, the interface is one face, and the
    small box's side faces end on nodes of the plane faces."""
    shape = pair(box(4, 4, 4, at=(10.5, 3.25, 3.25)))
    apart = mesh_shape(shape, size=1.0, workers=1).validate()
    joined = mesh_shape(shape, size=1.0, workers=1, fragment=True).validate(closed=True)
    assert len(np.unique(apart.face_ids)) == 12
    assert len(np.unique(joined.face_ids)) == 12  # x = 10.5 is not a face of the large box
    shape = pair(box(4, 4, 4, at=(10, 3, 3)))
    joined = mesh_shape(shape, size=1.0, workers=1, fragment=True).validate(closed=True)
    faces = set(np.unique(joined.face_ids).tolist())
    left, right = faces_off_plane(joined, 10.0)
    on_plane = faces - left - right
    assert len(faces) == 12 and len(on_plane) == 2  # the interface, and the rest with a hole
    ends = nodes_on_plane_x(joined, 10.0, right)
    assert len(ends) == 16  # 4 sides x 4 segments
    a, b = (nodes_on_plane_x(joined, 10.0, {f}) for f in on_plane)
    assert ends == a & b  # the loop around the interface: shared by both plane faces and the box
    assert joined.info["coincident_nodes"] == 0


def test_overlapping_boxes_become_three_solids():
    shape = pair(box(10, 10, 10, at=(5, 5, 0)))
    mesh = mesh_shape(shape, size=2.0, workers=1, fragment=True).validate(closed=True)
    shells = ob.extract_model(ob.fragment(shape.wrapped))
    assert len(shells.faces) == len(np.unique(mesh.face_ids)) == 18
    assert mesh.info["coincident_nodes"] == 0


def test_one_body_is_left_as_it_is():
    b = box(3, 2, 1)
    assert ob.fragment(b.wrapped).IsSame(b.wrapped)


def test_fragment_must_be_a_bool():
    with pytest.raises(OptionError, match="fragment"):
        mesh_shape(box(1, 1, 1), fragment="yes")


def test_cli_says_what_was_left_apart_and_fragment_shares_it(tmp_path, capsys):
    step = tmp_path / "two.step"
    pair(box(10, 10, 10, at=(10, 0, 0))).exportStep(str(step))
    assert cli.main(["mesh", str(step), "--size", "2", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "72 coincident nodes left apart" in out and "--fragment" in out
    msh = tmp_path / "two.msh"
    assert cli.main(["mesh", str(step), "--size", "2", "--workers", "1", "--fragment", "-o", str(msh)]) == 0
    out = capsys.readouterr().out
    assert "coincident" not in out
    pytest.importorskip("gmsh")
    # Gmsh in a process of its own: its wheel's OpenCASCADE beside ours (OCP) can crash one process
    code = "import sys, gmsh; gmsh.initialize(['-v', '0']); gmsh.open(sys.argv[1]); print(len(gmsh.model.getEntities(2))); gmsh.finalize()"
    r = subprocess.run([sys.executable, "-c", code, str(msh)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.split()[-1] == "11", (r.returncode, r.stdout[-500:], r.stderr[-1000:])
