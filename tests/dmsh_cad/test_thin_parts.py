"""Thin parts honour the requested size: a sheet edge's width (a 4-edge strip narrower than a
tenth of the size) refines across it, not along its long sides and the faces they bound; a
narrow gap inside a face still refines."""

import cadquery as cq
import pytest

import occ_bridge as ob
from dmsh_cad.sizing import _thickness, edge_segments, sheet_edge, strip_of
from dmsh_cad.surface import mesh_shape

pytestmark = pytest.mark.occ


def model_of(wp):
    return ob.extract_model(ob.load_shape(wp.val()))


def area(wp) -> float:
    return sum(f.area for f in model_of(wp).faces)


@pytest.mark.parametrize(
    "make, size",
    [
        (lambda: cq.Workplane().box(100, 100, 0.01), 5.0),  # sheet: 321,600 quads before
        # 0.02-wide flats between the fillets are sheet edges, and the caps' arcs on either side
        # of a 0.02 flat, 0.02 apart there, meet through it without turning: no thickness
        # (5.7x the quads before the smooth short-link rule)
        (lambda: cq.Workplane().box(10, 10, 10).edges("|Z").fillet(4.99), 0.7),
        # the case: one 4.99 fillet on a 10 mm edge, at the default size
        (lambda: cq.Workplane().box(10, 10, 10).edges("|Z and >X and >Y").fillet(4.99), None),
        # a bent sheet 0.15 thick: its two L-shaped profile faces are strips of six edges, not
        # sheet edges, so their width still refines the long edges (14x): not solved yet
        pytest.param(
            lambda: cq.Workplane("XZ").polyline([(0, 0), (50, 0), (50, 30), (49.85, 30), (49.85, 0.15), (0, 0.15)]).close().extrude(20),
            2.0,
            marks=pytest.mark.xfail(strict=True, reason="L-shaped profile strips still refine by their width"),
        ),
    ],
    ids=["plate-0.01", "fillets-4.99", "one-fillet-4.99", "bent-sheet-0.15"],
)
def test_thin_parts_get_about_area_over_size_squared_quads(make, size):
    wp = make()
    mesh = mesh_shape(wp, size=size, workers=1)
    mesh.validate(closed=True)
    expected = area(wp) / (size or model_of(wp).diagonal / 25) ** 2  # the default size
    assert 0.5 * expected <= len(mesh.quads) <= 2.0 * expected
    assert mesh.quality()["min"] > 0.3


def test_a_thin_strip_face_is_a_strip_and_does_not_shrink_its_long_sides():
    m = model_of(cq.Workplane().box(100, 100, 0.01))
    strips = [f for f in m.faces if strip_of(m, f) is not None]
    assert len(strips) == 4  # the four 100 x 0.01 sides; the two large faces are not strips
    n = edge_segments(m, 5.0)
    long = [e.index for e in m.edges if e.length > 50]
    assert all(n[e] == 20 for e in long)  # 100 / 5, not 100 / (1.5 * 0.01)


def test_a_narrow_gap_between_two_loops_is_still_thin():
    # a slot 0.5 from the plate's edge: the plate's edge is refined where it passes (not a strip)
    plate = cq.Workplane().box(60, 20, 2).faces(">Z").workplane().center(0, 10 - 0.5 - 1).slot2D(20, 2).cutThruAll()
    m = model_of(plate)
    pts = {e.index: ob.sample_edge(m, e.index, 64)[1] for e in m.edges if not e.degenerate}
    thick = _thickness(m, pts, 1.0)
    top = [e.index for e in m.edges if e.length == pytest.approx(60)]
    assert min(thick[e].min() for e in top) == pytest.approx(0.5, abs=0.1)


def test_sheet_edges_stay_whole_and_are_meshed_as_one_row():
    # a plate with a hole near one side: the top and bottom faces are cut alike, so both long
    # sides of the sheet's edge faces are broken alike and stay mapped; each 4-edge side face, and the hole's 0.05-high band (two circles and
    # its seam twice), is a sheet edge, meshed by one mapped row
    from dmsh_cad.layout import sheet_sides

    wp = cq.Workplane().box(60, 40, 0.05).faces(">Z").workplane().center(10, 5).hole(8)
    m = model_of(wp)
    sheets = [f.index for f in m.faces if sheet_edge(m, f, 4.0)]
    assert len(sheets) == 5 and len(sheet_sides(m, 4.0)) == 5
    mesh = mesh_shape(wp, size=4.0, workers=1)
    mesh.validate(closed=True)
    for b in mesh.info["blocks"]:
        if b["face"] in sheets:
            assert b["method"] == "mapped" and b["min_quality_3d"] > 0.9


def test_a_thin_rib_capped_by_a_short_edge_is_still_thin():
    # a T profile whose rib is 0.3 wide: the rib's sides meet its 0.3 cap at right angles, so
    # the cap joins nothing (unlike a flat between two tangent fillet arcs) and the rib is thin
    rib = cq.Workplane().polyline(
        [(0, 0), (20, 0), (20, 10), (10.15, 10), (10.15, 20), (9.85, 20), (9.85, 10), (0, 10)]
    ).close().extrude(5)
    m = model_of(rib)
    pts = {e.index: ob.sample_edge(m, e.index, 64)[1] for e in m.edges if not e.degenerate}
    thick = _thickness(m, pts, 2.0)
    sides = [e.index for e in m.edges if e.length == pytest.approx(10) and abs(pts[e.index][:, 0].mean() - 10) < 0.2]
    assert len(sides) >= 2
    assert max(thick[e].min() for e in sides) == pytest.approx(0.3, abs=0.05)


def test_fillet_arcs_either_side_of_a_short_flat_are_not_thin():
    m = model_of(cq.Workplane().box(10, 10, 10).edges("|Z").fillet(4.99))
    pts = {e.index: ob.sample_edge(m, e.index, 64)[1] for e in m.edges if not e.degenerate}
    thick = _thickness(m, pts, 0.7)
    arcs = [e.index for e in m.edges if e.length > 7]  # the quarter circles of the caps
    assert arcs and min(thick[e].min() for e in arcs) > 1.0
