"""Names from the CAD: STEP files with named faces and products (written here with CadQuery's
XCAF exporter), build123d labels, CadQuery assemblies, carried through a fragment; each name on
the face it was given to, checked by the face's geometry in this process."""

import warnings
from pathlib import Path

import numpy as np
import pytest

cq = pytest.importorskip("cadquery")
import occ_bridge as ob  # noqa: E402
from occ_bridge._names import real_name  # noqa: E402

pytestmark = pytest.mark.occ
DATA = Path(__file__).resolve().parents[1] / "data"


def write_named_step(
    path: Path, *, second: tuple[float, float, float] | None = None, located: bool = False
) -> Path:
    """A 10 x 8 x 2 plate as a STEP file with names: the solid ``plate``, its top face
    ``top``, its faces at x = 0 and x = 10 both ``inlet`` (CadQuery's ``exportStepMeta``).
    ``second``: the same part placed a second time there, as instance ``copy``; ``located``:
    the first one placed at (0, 0, 3) instead of the origin."""
    from cadquery.occ_impl.exporters.assembly import exportStepMeta

    # at the origin: CadQuery's exporter names the faces of unlocated solids only
    solid = cq.Solid.makeBox(10, 8, 2)
    faces = cq.Workplane().add(solid)
    assy = cq.Assembly(name="root")
    assy.add(solid, name="plate", loc=cq.Location((0, 0, 3)) if located else cq.Location())
    if second is not None:
        assy.add(solid, name="copy", loc=cq.Location(second))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "searching in subnodes": the faces are the child's
        assy.addSubshape(faces.faces(">Z").val(), name="top")
        assy.addSubshape(faces.faces("<X").val(), name="inlet")
        assy.addSubshape(faces.faces(">X").val(), name="inlet")
    assert exportStepMeta(assy, str(path))
    return path


def centre(model: ob.BRepModel, face: int) -> np.ndarray:
    """A point of a face: its surface at the middle of its UV box (a plane face of a box:
    the face's centre)."""
    u0, u1, v0, v1 = model.faces[face].uv_bounds
    return ob.uv_to_xyz(model, face, np.array([[(u0 + u1) / 2, (v0 + v1) / 2]]))[0]


def test_the_step_file_holds_the_names(tmp_path):
    text = write_named_step(tmp_path / "plate.step").read_text()
    assert text.count("ADVANCED_FACE('top'") == 1 and text.count("ADVANCED_FACE('inlet'") == 2
    assert "PRODUCT('plate'" in text


@pytest.mark.parametrize("isolated", [True, False])
def test_step_names_land_on_their_faces(tmp_path, isolated):
    named = ob.load_step_named(write_named_step(tmp_path / "plate.step"), isolated=isolated)
    model = ob.extract_model(named.shape, names=named.names)
    assert model.names == named.names
    assert sorted(named.names.faces.values()) == ["inlet", "inlet", "top"]
    assert named.names.bodies == {"plate": tuple(range(6))}
    for face, name in named.names.faces.items():
        normal = ob.face_mean_normal(model, face)
        if name == "top":
            np.testing.assert_allclose(normal, [0, 0, 1], atol=1e-9)
            assert centre(model, face)[2] == pytest.approx(2)
        else:  # the two ends along x
            assert abs(normal[0]) == pytest.approx(1)
            assert centre(model, face)[0] == pytest.approx(0 if normal[0] < 0 else 10)
    unnamed = set(range(len(model.faces))) - set(named.names.faces)
    assert len(unnamed) == 3  # the other faces have no entry


def test_the_forked_reader_hands_back_the_names_of_this_process_faces(tmp_path):
    """The child's indices are those of the shape it writes; after the BinTools round trip
    they are the same faces here (the same names, the same geometry)."""
    path = write_named_step(tmp_path / "two.step", second=(20, 0, 5), located=True)
    forked, here = ob.load_step_named(path), ob.load_step_named(path, isolated=False)
    assert forked.names == here.names
    a, b = ob.extract_model(forked.shape), ob.extract_model(here.shape)
    for face in range(len(a.faces)):
        np.testing.assert_allclose(centre(a, face), centre(b, face), atol=1e-9)


def test_a_part_placed_twice_names_each_instance_where_it_is(tmp_path):
    """One product used twice: its named face is one TShape at two placements; each
    instance's face is found by its placement, and each instance is a body of its own."""
    named = ob.load_step_named(
        write_named_step(tmp_path / "two.step", second=(20, 0, 5), located=True)
    )
    model = ob.extract_model(named.shape, names=named.names)
    assert set(named.names.bodies) == {"plate", "copy"}
    plate, copy = (set(named.names.bodies[k]) for k in ("plate", "copy"))
    assert len(plate) == len(copy) == 6 and not plate & copy
    tops = [f for f, n in named.names.faces.items() if n == "top"]
    assert len(tops) == 2
    where = {("plate" if f in plate else "copy"): centre(model, f) for f in tops}
    np.testing.assert_allclose(where["plate"], [5, 4, 5], atol=1e-9)  # z = 3 + 2
    np.testing.assert_allclose(where["copy"], [25, 4, 7], atol=1e-9)  # z = 5 + 2
    assert sum(n == "inlet" for n in named.names.faces.values()) == 4


def test_placeholder_names_are_no_names():
    for junk in (
        "",
        "  ",
        "NONE",
        "SOLID",
        "COMPOUND",
        "=>[0:1:1:2]",
        "NAUO1",
        "Open CASCADE STEP translator 7.9 1",
        "Open_CASCADE_STEP_translator_7.3_2",
        "6f1d2c3e-1a2b-11ee-8c90-0242ac120002",
        None,
        3,
    ):
        assert real_name(junk) is None, junk
    assert real_name(" inlet ") == "inlet" and real_name("Solid1") == "Solid1"


def test_steps_without_names_give_none_and_product_names_are_bodies(tmp_path):
    plain = tmp_path / "plain.step"
    cq.exporters.export(cq.Workplane().box(3, 2, 1), str(plain))
    assert ob.load_step_named(plain).names == ob.ShapeNames()  # OCC's placeholder product name
    asm = ob.load_step_named(DATA / "mechanism_assembly_support_bearing_shaft.stp")
    bodies = asm.names.bodies
    assert set(bodies) == {"Support_1", "Bearing_2", "Shaft_3"} and not asm.names.faces
    faces = [f for fs in bodies.values() for f in fs]
    assert sorted(faces) == list(
        range(len(ob.extract_model(asm.shape).faces))
    )  # each face in one body


def test_build123d_labels_name_faces_and_bodies():
    bd = pytest.importorskip("build123d")
    plate = bd.Box(10, 8, 2)
    plate.label = "plate"
    lid = bd.Pos(0, 0, 6) * bd.Face.make_rect(4, 4)
    lid.label = "lid"
    named = ob.load_shape_named(bd.Compound(children=[plate, lid]))
    model = ob.extract_model(named.shape, names=named.names)
    ((face, name),) = named.names.faces.items()
    assert name == "lid"
    np.testing.assert_allclose(centre(model, face), [0, 0, 6], atol=1e-9)
    assert named.names.bodies == {"plate": tuple(f for f in range(7) if f != face)}
    with bd.BuildPart() as part:
        bd.Box(3, 3, 3)
    part.part.label = "cube"
    assert ob.load_shape_named(part).names.bodies == {"cube": tuple(range(6))}
    assert ob.load_shape_named(cq.Workplane().box(1, 1, 1)).names == ob.ShapeNames()


def test_cadquery_assembly_parts_and_subshape_names():
    solid = cq.Solid.makeBox(10, 8, 2)
    assy = cq.Assembly(name="root")
    assy.add(solid, name="left")
    assy.add(solid, name="right", loc=cq.Location((20, 0, 0)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assy.addSubshape(cq.Workplane().add(solid).faces(">Z").val(), name="top")  # goes to "left"
    named = ob.load_shape_named(assy)
    model = ob.extract_model(named.shape, names=named.names)
    assert set(named.names.bodies) == {"left", "right"} and len(model.faces) == 12
    ((face, name),) = named.names.faces.items()
    assert name == "top" and face in named.names.bodies["left"]
    np.testing.assert_allclose(centre(model, face), [5, 4, 2], atol=1e-9)


def write_pair_step(path: Path) -> Path:
    """Two boxes touching along x = 10 as a STEP file: ``big`` (10 x 8 x 2), whose face there
    is ``contact``, and ``small`` (5 x 4 x 2) against the middle of it."""
    from cadquery.occ_impl.exporters.assembly import exportStepMeta

    big = cq.Solid.makeBox(10, 8, 2)
    assy = cq.Assembly(name="root")
    assy.add(big, name="big")
    assy.add(cq.Solid.makeBox(5, 4, 2), name="small", loc=cq.Location((10, 2, 0)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assy.addSubshape(cq.Workplane().add(big).faces(">X").val(), name="contact")
    assert exportStepMeta(assy, str(path))
    return path


def test_names_follow_a_fragment(tmp_path):
    """The named face on the contact is cut where the other box touches it and every piece
    keeps its name; the shared face is in both bodies."""
    named = ob.load_step_named(write_pair_step(tmp_path / "pair.step"))
    cut = ob.fragment_named(named)
    model = ob.extract_model(cut.shape, names=cut.names)
    contact = sorted(f for f, n in cut.names.faces.items() if n == "contact")
    assert len(contact) >= 2  # the named face, cut where the small box touches it
    shared = set(cut.names.bodies["big"]) & set(cut.names.bodies["small"])
    assert len(shared) == 1 and shared <= set(contact)
    for f in contact:
        assert centre(model, f)[0] == pytest.approx(10)
    assert sum(model.faces[f].area for f in contact) == pytest.approx(16)


def test_names_for_faces_a_shape_lacks_are_refused():
    shape = ob.load_shape(cq.Workplane().box(1, 1, 1))
    with pytest.raises(ob.OccError, match="faces the shape does not have"):
        ob.extract_model(shape, names=ob.ShapeNames(faces={6: "x"}))
