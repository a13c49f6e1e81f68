"""Block decomposition: invariants of the blocks and cuts, on shapes made in code."""

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.geometry.loops import interior_angles, signed_area
from dmsh_cad import decompose as dc
from dmsh_cad.errors import GeometryError, OptionError
from dmsh_cad.planar import prepare_region

H = 0.1


def polyline(corners, h=H) -> np.ndarray:
    """A closed polygon through ``corners`` with nodes about h apart (corners kept)."""
    out = []
    for a, b in zip(corners, corners[1:] + corners[:1]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        m = max(1, int(round(np.linalg.norm(b - a) / h)))
        out.append(a + (b - a) * (np.arange(m) / m)[:, None])
    return np.concatenate(out)


def hole(c, r, h=H, phase=0.0) -> np.ndarray:
    """A clockwise circle of an even number of nodes about h apart."""
    n = 2 * max(3, int(round(np.pi * r / h)))
    t = phase - np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)])


def rect(w, h_):
    return [(0, 0), (w, 0), (w, h_), (0, h_)]


def check(points, loops, d: dc.Decomposition, size=H):
    """The invariants every decomposition keeps; returns the blocks as shapely polygons."""
    region = shapely.Polygon(points[loops[0]], [points[lp] for lp in loops[1:]])
    polys = []
    for blk in d.blocks:
        assert signed_area(points[blk[0]]) > 0, "outer loop not counter-clockwise"
        assert all(signed_area(points[lp]) < 0 for lp in blk[1:]), "hole not clockwise"
        nodes = np.concatenate(blk)
        assert len(np.unique(nodes)) == len(nodes), "a node twice on one block"
        poly = shapely.Polygon(points[blk[0]], [points[lp] for lp in blk[1:]])
        assert poly.is_valid, shapely.is_valid_reason(poly)
        polys.append(poly)
    assert len(d.kinds) == len(d.blocks)
    assert sum(p.area for p in polys) == pytest.approx(region.area, rel=1e-9)
    union = shapely.union_all(polys)
    assert union.symmetric_difference(region).area < 1e-9 * region.area
    # a node ends one cut at most; each cut is walked once each way, by two blocks
    ends = [n for cut in d.cuts for n in cut]
    assert len(ends) == len(set(ends))
    steps = {}
    for b, blk in enumerate(d.blocks):
        for lp in blk:
            for x, y in zip(lp.tolist(), np.roll(lp, -1).tolist()):
                steps.setdefault((x, y), []).append(b)
    for a, b in d.cuts:
        assert len(steps.get((a, b), [])) == 1 and len(steps.get((b, a), [])) == 1
        assert steps[(a, b)] != steps[(b, a)]
    # each cut is straight, inside, at least h long, meets the boundary at its ends only
    lines = [shapely.LineString(points[list(cut)]) for cut in d.cuts]
    for cut, line in zip(d.cuts, lines):
        assert line.length >= dc.MIN_CUT_LENGTH * size - 1e-12
        assert region.contains(line.interpolate(0.5, normalized=True))
        touch = line.intersection(region.boundary)
        assert shapely.get_num_geometries(touch) == 2, (cut, touch)
    for k, line in enumerate(lines):
        assert not any(line.intersects(other) for other in lines[k + 1 :])
    # no angle under 30 degrees where a cut ends
    cut_nodes = set(ends)
    for blk in d.blocks:
        for lp in blk:
            ang = interior_angles(points[lp])
            at = np.isin(lp, list(cut_nodes))
            assert np.all(ang[at] >= dc.MIN_END_ANGLE - 1e-9), np.rad2deg(ang[at]).min()
    return polys


def wall_deviation(points, loops, node, other) -> float:
    """Degrees between the cut node -> other and the normal of the input wall at node."""
    for lp in loops:
        k = np.flatnonzero(lp == node)
        if len(k):
            k = int(k[0])
            t = points[lp[(k + 1) % len(lp)]] - points[lp[k - 1]]
            d = points[other] - points[node]
            cos = abs(np.dot(t, d)) / (np.linalg.norm(t) * np.linalg.norm(d))
            return float(np.rad2deg(np.arcsin(min(cos, 1.0))))
    raise AssertionError("node not on the input")


def test_square_with_a_centred_hole():
    points, loops = prepare_region(polyline(rect(2, 2)), [hole((1, 1), 0.4)])
    d = dc.decompose(points, loops, H)
    polys = check(points, loops, d)
    assert len(d.blocks) == 2 and all(len(b) == 1 for b in d.blocks)
    assert d.kinds == ("hole cut", "hole cut") and len(d.cuts) == 2
    for a, b in d.cuts:
        assert wall_deviation(points, loops, a, b) <= 15
        assert wall_deviation(points, loops, b, a) <= 15
    assert polys[0].area == pytest.approx(polys[1].area, rel=0.05)  # the two opposite halves


def test_grid_of_four_holes_is_all_simply_connected():
    holes = [hole((x, y), 0.35) for x in (1, 2) for y in (1, 2)]
    points, loops = prepare_region(polyline(rect(3, 3)), holes)
    d = dc.decompose(points, loops, H)
    check(points, loops, d)
    assert all(len(b) == 1 for b in d.blocks)


def test_two_holes_close_together_and_near_a_wall():
    holes = [hole((1.0, 0.6), 0.3), hole((1.75, 0.6), 0.3)]  # 1.5 h apart, 3 h off the wall
    points, loops = prepare_region(polyline(rect(3, 2)), holes)
    d = dc.decompose(points, loops, H)
    check(points, loops, d)
    assert all(len(b) == 1 for b in d.blocks)


@pytest.mark.parametrize(
    "corners",
    [
        [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)],  # L
        [(1, 0), (2, 0), (2, 2), (3, 2), (3, 3), (0, 3), (0, 2), (1, 2)],  # T
        [
            (0, 0),
            (5, 0),
            (5, 3),
            (4, 3),
            (4, 1),
            (3, 1),
            (3, 3),
            (2, 3),
            (2, 1),
            (1, 1),
            (1, 3),
            (0, 3),
        ],  # comb
    ],
    ids=["L", "T", "comb"],
)
def test_reflex_corners_are_split_away(corners):
    points, loops = prepare_region(polyline(corners))
    n_reflex = int(np.sum(interior_angles(points[loops[0]]) > np.pi + 1e-9))
    d = dc.decompose(points, loops, H)
    check(points, loops, d)
    assert 1 <= len(d.cuts) <= n_reflex
    assert set(d.kinds) == {"split"}
    for blk in d.blocks:
        assert np.all(interior_angles(points[blk[0]]) <= np.pi + 1e-9)


def test_l_shape_is_one_clean_split():
    points, loops = prepare_region(polyline([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]))
    d = dc.decompose(points, loops, H)
    check(points, loops, d)
    ((a, b),) = d.cuts
    assert np.allclose(points[a], (1, 1))  # from the reflex corner, along an edge extension
    assert np.allclose(points[b], (1, 0)) or np.allclose(points[b], (0, 1))


def test_a_hole_with_no_room_for_a_cut_stays():
    # a ring half an element wide
    outer = hole((0, 0), 1.0)[::-1]
    points, loops = prepare_region(outer, [hole((0, 0), 0.95, phase=0.05)])
    d = dc.decompose(points, loops, H)
    check(points, loops, d)
    assert d.cuts == () and d.kinds == ("whole",) and len(d.blocks[0]) == 2


def test_a_hole_near_a_wall_is_cut_where_there_is_room():
    points, loops = prepare_region(polyline(rect(2, 2)), [hole((1, 0.45), 0.4)])  # 0.5 h gap
    d = dc.decompose(points, loops, H)
    check(points, loops, d)
    on_hole = np.isin(np.arange(len(points)), loops[1])
    gap_hole = on_hole & (points[:, 1] < 0.15)  # the two walls of the gap
    gap_wall = ~on_hole & (points[:, 1] == 0) & (np.abs(points[:, 0] - 1) < 0.3)
    assert not any(gap_hole[[a, b]].any() and gap_wall[[a, b]].any() for a, b in d.cuts)


def test_corners_are_avoided():
    points, loops = prepare_region(polyline(rect(2, 2)), [hole((1, 1), 0.4)])
    free = dc.decompose(points, loops, H)
    corner = np.zeros(len(points), bool)
    for _, b in free.cuts:  # make each wall end of the free choice a node next to a CAD vertex
        corner[loops[0][(np.flatnonzero(loops[0] == b)[0] + 1) % len(loops[0])]] = True
    d = dc.decompose(points, loops, H, corner=corner)
    check(points, loops, d)
    near = np.linalg.norm(points[:, None] - points[corner][None], axis=2).min(axis=1)
    assert corner.sum() == 2 and d.cuts != free.cuts
    for end in np.ravel(d.cuts):
        assert near[end] >= dc.CORNER_NEAR * H or corner[end]


def test_lazy_check_chooses_as_the_full_check():
    holes = [hole((1.0, 0.8), 0.3), hole((2.2, 1.3), 0.45), hole((1.2, 2.0), 0.25)]
    points, loops = prepare_region(polyline(rect(3.2, 2.6)), holes)
    for k in (1, 2, 3):
        lazy = dc.hole_cut_candidates(points, loops, k, H)
        full = dc.hole_cut_candidates(points, loops, k, H, check_all=True)
        assert all(c.checked for c in full)
        best = dc.choose_hole_cut(full)
        assert dc.choose_hole_cut(lazy).cuts == best.cuts
        exact = {c.cuts: c.score for c in full}
        for c in lazy:  # an unchecked candidate's score bounds its exact score
            assert exact[c.cuts] <= c.score + 1e-9
        one = dc.evaluate_hole_cut(points, loops, k, H, best.theta)
        assert one.valid and one.cuts == best.cuts and one.score == pytest.approx(best.score)


def test_split_candidates_and_one_action():
    points, loops = prepare_region(polyline([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]))
    v = int(np.flatnonzero(np.all(np.isclose(points, (1, 1)), axis=1))[0])
    cands = dc.reflex_split_candidates(points, loops[0], v, H, check_all=True)
    best = dc.choose_split(cands)
    assert best.terms["orthogonality"] == pytest.approx(1.0) and best.terms["progress"] == 1
    assert [c.score for c in cands] == sorted((c.score for c in cands), reverse=True)
    again = dc.evaluate_split(points, loops[0], v, H, best.a0)
    assert again.cut == best.cut and again.valid
    assert all(c.reason for c in cands if not c.valid)


def test_apply_cuts_refuses_slits_and_shared_nodes():
    points, loops = prepare_region(polyline(rect(2, 2)), [hole((1, 1), 0.4)])
    a, b = int(loops[1][0]), int(loops[0][10])
    with pytest.raises(GeometryError, match="separates nothing"):
        dc.apply_cuts(points, loops, [(a, b)])
    with pytest.raises(GeometryError, match="one cut only"):
        dc.apply_cuts(points, loops, [(a, b), (a, int(loops[0][30]))])


def test_stages_can_be_left_out_and_results_are_frozen():
    points, loops = prepare_region(
        polyline([(0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3)]), [hole((2.0, 0.5), 0.25)]
    )
    none = dc.decompose(points, loops, H, holes=False, reflex=False)
    assert none.cuts == () and none.kinds == ("whole",)
    only_reflex = dc.decompose(points, loops, H, holes=False)
    # the block kept its hole (no hole stage): the reflex corner is still split, the split
    # runs from the outer loop to the outer loop and the hole lies in one of the two blocks
    check(points, loops, only_reflex)
    assert len(only_reflex.cuts) == 1 and only_reflex.kinds == ("split", "split")
    outer = set(loops[0].tolist())
    assert set(only_reflex.cuts[0]) <= outer
    assert sorted(len(b) for b in only_reflex.blocks) == [1, 2]
    d = dc.decompose(points, loops, H)
    check(points, loops, d)
    assert "hole cut" in d.kinds
    with pytest.raises(ValueError):
        d.blocks[0][0][0] = 1


def test_a_block_whose_hole_has_no_cut_is_still_split_at_its_reflex_corners():
    """A plate with a tab and a small hole, the hole left uncut (as one with no valid dual-ray
    cut is: the stage left out here): the tab's reflex corners are split, no split ends on the
    hole, and the hole stays whole in one block."""
    outline = [(0, 0), (4, 0), (4, 1), (4.5, 1), (4.5, 2), (4, 2), (4, 3), (0, 3)]
    points, loops = prepare_region(polyline(outline), [hole((0.25, 2.75), 0.1)])
    d = dc.decompose(points, loops, H, holes=False)
    check(points, loops, d)
    assert "split" in d.kinds
    hole_nodes = set(loops[1].tolist())
    assert not any(a in hole_nodes or b in hole_nodes for a, b in d.cuts)
    assert sum(len(b) == 2 for b in d.blocks) == 1


def test_bad_arguments():
    points, loops = prepare_region(polyline(rect(2, 2)))
    with pytest.raises(OptionError):
        dc.decompose(points, loops, 0.0)
    with pytest.raises(OptionError):
        dc.decompose(points, loops, H, reflex_angle=np.pi / 2)
    with pytest.raises(OptionError):
        dc.decompose(points, loops, H, corner=np.zeros(3, bool))
    with pytest.raises(GeometryError):
        dc.decompose(points[:, :1], loops, H)
    with pytest.raises(OptionError):
        dc.hole_cut_candidates(points, loops, 1, H)
    with pytest.raises(GeometryError, match="counter-clockwise"):
        dc.decompose(points, [loops[0][::-1]], H)


def test_an_agent_action_that_breaks_a_rule_says_which():
    points, loops = prepare_region(polyline(rect(2, 2)), [hole((1, 1), 0.4)])
    near = dc.evaluate_hole_cut(points, loops, 1, H, (0.0, np.deg2rad(2.0)))
    assert not near.valid and near.reason
    good = dc.evaluate_hole_cut(points, loops, 1, H, (0.0, np.pi))
    assert good.valid and good.checked and good.target == 0


@st.composite
def holed_plates(draw):
    """A rectangle with 1-4 circular holes, a margin from the walls and from each other."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    w, h_ = draw(st.floats(1.5, 4.0)), draw(st.floats(1.5, 3.0))
    want = draw(st.integers(1, 4))
    holes, placed = [], []
    for _ in range(200):
        if len(holes) == want:
            break
        r = rng.uniform(0.15, 0.5)
        c = rng.uniform([r + 0.2, r + 0.2], [w - r - 0.2, h_ - r - 0.2])
        if c[0] < r + 0.2 or c[1] < r + 0.2:  # the plate is too small for this radius
            continue
        if all(np.linalg.norm(c - c2) > r + r2 + 0.2 for c2, r2 in placed):
            placed.append((c, r))
            holes.append(hole(c, r, phase=rng.uniform(0, 2 * np.pi)))
    return prepare_region(polyline(rect(round(w, 1), round(h_, 1))), holes)


@settings(max_examples=25, deadline=None)
@given(holed_plates())
def test_random_holed_plates(region):
    points, loops = region
    d = dc.decompose(points, loops, H)
    check(points, loops, d)


def test_kept_cuts_merge_the_blocks_of_the_dropped_ones():
    """dmsh_cad.layout.kept_cuts: only the cuts kept are made; a hole cut whose partner is
    dropped goes too (it would be a slit); blocks made as before keep their kind."""
    from dmsh_cad.layout import kept_cuts

    holes = [hole((x, 1), 0.35) for x in (1, 2, 3)]
    points, loops = prepare_region(polyline(rect(4, 2)), holes)
    d = dc.decompose(points, loops, H, reflex=False)
    assert len(d.cuts) >= 4 and all(len(b) == 1 for b in d.blocks)
    total = shapely.Polygon(points[loops[0]], [points[lp] for lp in loops[1:]]).area

    def area(blocks):
        return sum(shapely.Polygon(points[b[0]], [points[lp] for lp in b[1:]]).area for b in blocks)

    # every cut kept: the same blocks
    cuts, blocks, kinds = kept_cuts(points, loops, d.cuts, d.blocks, d.kinds, frozenset(d.cuts))
    assert cuts == d.cuts and kinds == d.kinds and len(blocks) == len(d.blocks)
    # the cuts touching the first hole's loop kept, one of them reversed: the other holes stay
    # holes of one remainder block, and no cut is a slit
    first = set(loops[1].tolist())
    keep = [c for c in d.cuts if c[0] in first or c[1] in first]
    keep_set = frozenset([keep[0][::-1], *keep[1:]])
    cuts, blocks, kinds = kept_cuts(points, loops, d.cuts, d.blocks, d.kinds, keep_set)
    assert set(cuts) <= set(keep) and cuts
    assert area(blocks) == pytest.approx(total)
    assert sum(len(b) - 1 for b in blocks) == 2  # the two other holes, uncut
    assert "hole cut" in kinds
    # one cut alone (every cut here ends on a hole): a slit, so nothing is cut
    cuts, blocks, kinds = kept_cuts(points, loops, d.cuts, d.blocks, d.kinds, frozenset(d.cuts[:1]))
    assert cuts == () and kinds == ("whole",) and len(blocks) == 1 and len(blocks[0]) == len(loops)
