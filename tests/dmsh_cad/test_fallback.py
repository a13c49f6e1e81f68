"""The fallback mesher must finish on every valid even region, holes allowed."""

import numpy as np
import pytest
from hypothesis import given, settings

import dmsh_cad
from tests.shapes import (
    circle,
    convex,
    l_shape,
    polygon_area,
    sliver,
    square,
    star_shaped,
    with_holes,
)


def check_mesh(mesh: dmsh_cad.QuadMesh, outer, holes=()):
    """The invariants every planar mesh must satisfy."""
    loops = [np.asarray(outer, float)] + [np.asarray(h, float) for h in holes]
    n = sum(len(lp) for lp in loops)
    assert mesh.quads.shape[1] == 4 and len(mesh.quads) > 0
    # the given boundary nodes are the first nodes, unchanged
    np.testing.assert_array_equal(mesh.points[:n, :2], np.concatenate(loops))
    # every boundary edge once, every other edge twice, and the boundary is the input's
    use = dict(zip(map(tuple, mesh.edges), mesh.edge_use))
    assert max(use.values()) <= 2
    want, start = set(), 0
    for lp in loops:
        ids = np.arange(start, start + len(lp))
        start += len(lp)
        want |= {tuple(sorted((int(a), int(b)))) for a, b in zip(ids, np.roll(ids, -1))}
    got = {e for e, c in use.items() if c == 1}
    assert got == want
    sj = mesh.scaled_jacobian()
    assert sj.min() > 0, f"inverted quad, min scaled Jacobian {sj.min()}"
    p = mesh.points[:, :2][mesh.quads]
    x, y = p[..., 0], p[..., 1]
    area = 0.5 * (x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y).sum()
    assert area == pytest.approx(polygon_area(outer, holes), rel=1e-9)
    mesh.validate()
    return sj


def test_unit_square_is_mostly_perfect():
    sj = check_mesh(dmsh_cad.mesh_polygon(square(4), method="fallback"), square(4))
    assert sj.mean() > 0.95


def test_single_convex_quad_is_kept():
    q = np.array([[0, 0], [1, 0], [1.2, 1], [0, 1.0]])
    m = dmsh_cad.mesh_polygon(q, method="fallback")
    assert len(m.quads) == 1
    check_mesh(m, q)


def test_l_shape_quality():
    sj = check_mesh(dmsh_cad.mesh_polygon(l_shape(5), method="fallback"), l_shape(5))
    assert sj.min() > 0.5 and sj.mean() > 0.85


def test_annulus():
    outer, hole = circle(48, 1.0), circle(24, 0.4)[::-1]
    sj = check_mesh(dmsh_cad.mesh_polygon(outer, [hole], method="fallback"), outer, [hole])
    assert sj.min() > 0.4


@pytest.mark.parametrize("n_hole", [4, 5, 7])
def test_tiny_and_odd_holes(n_hole):
    outer = circle(40 + (n_hole % 2), 1.0)
    hole = circle(n_hole, 0.2, (0.1, -0.2))
    check_mesh(dmsh_cad.mesh_polygon(outer, [hole], method="fallback"), outer, [hole])


@given(star_shaped())
def test_star_shaped(outer):
    check_mesh(dmsh_cad.mesh_polygon(outer, method="fallback"), outer)


@given(star_shaped(rmin=0.05, max_n=60))
def test_spiky(outer):
    check_mesh(dmsh_cad.mesh_polygon(outer, method="fallback"), outer)


@given(convex())
def test_convex(outer):
    check_mesh(dmsh_cad.mesh_polygon(outer, method="fallback"), outer)


@given(sliver())
def test_slivers(outer):
    check_mesh(dmsh_cad.mesh_polygon(outer, method="fallback"), outer)


@given(with_holes())
def test_holes(region):
    outer, holes = region
    check_mesh(dmsh_cad.mesh_polygon(outer, holes, method="fallback"), outer, holes)


@given(star_shaped(min_n=300, max_n=600, smooth_only=True))
def test_very_fine(outer):
    check_mesh(dmsh_cad.mesh_polygon(outer, method="fallback"), outer)


@settings(max_examples=8)
@given(star_shaped(max_n=60, smooth_only=True))
def test_auto_keeps_the_invariants_with_the_agent_first(outer):
    """"auto" (mapped grid, submap, agent, fallback, by quality) gives a mesh with the same invariants."""
    m = dmsh_cad.mesh_polygon(outer)
    check_mesh(m, outer)
    assert m.info["blocks"][0]["method"] in dmsh_cad.planar.AUTO_ORDER


@pytest.mark.xfail(strict=True, reason="known: a bent sliver of 4 long segments and 3 short ones is too coarse for the fallback's coarse boundary (found by hypothesis on 2026-12-15; fails the same before the stages refactor)")
def test_coarse_bent_sliver():
    outer = np.array([[0, 0], [0.25, 0.198873782], [0.5, 0.28125], [0.75, 0.198873782], [1, 3.44431912e-17],
                      [1, 0.0172413793], [1, 0.0344827586], [0.75, 0.233356541], [0.5, 0.315732759],
                      [0.25, 0.233356541], [0, 0.0344827586], [0, 0.0172413793]])
    check_mesh(dmsh_cad.mesh_polygon(outer, method="fallback"), outer)


# ------------------------------------------------------------------------------------------
# the nested coarse level
# ------------------------------------------------------------------------------------------
from agents.geometry.quality import irregular_share, scaled_jacobian  # noqa: E402
from dmsh_cad import fallback  # noqa: E402


@pytest.mark.parametrize("n_outer, n_hole", [(96, 48), (63, 33), (81, 27)])
def test_nested_coarse_level_is_more_structured(n_outer, n_hole):
    """A coarse level meshed by the fallback itself quarters the irregular nodes' density; odd
    loops (a coarse total to be made even by re-splitting one loop) included."""
    outer, hole = circle(n_outer, 1.0), circle(n_hole, 0.45, (0.1, 0.0))[::-1]
    pts = np.vstack([outer, hole])
    loops = [np.arange(n_outer), np.arange(n_outer, n_outer + n_hole)]
    P0, Q0 = fallback.mesh_region(pts, loops, nest=0)
    P1, Q1 = fallback._attempt(pts, loops, False, "greedy", 12, 1)  # the nested variant itself
    m = dmsh_cad.QuadMesh(np.column_stack([P1, np.zeros(len(P1))]), Q1)
    sj = check_mesh(m, outer, [hole])
    assert sj.min() > 0.3
    # against the flat greedy variant (a recombined triangulation, no clean-up)
    _, Qg = fallback._attempt(pts, loops, False, "greedy", 12, 0)
    assert irregular_share(Q1) < 0.1 < irregular_share(Qg)
    # the cascade keeps it where its minimum is good or close enough to the plain variant's
    q0, q1 = scaled_jacobian(P0, Q0).min(), sj.min()
    keep = q1 >= fallback.NEST_ACCEPT or q1 >= fallback.NEST_KEEP * q0
    P2, Q2 = fallback.mesh_region(pts, loops, nest=1)
    np.testing.assert_array_equal(Q2, Q1 if keep else Q0)


@pytest.mark.parametrize("n", range(6, 31))
def test_partition_with_a_fixed_parity(n):
    pts = circle(n)
    for parity in (0, 1):
        segs = fallback._partition(pts, parity=parity)
        if segs is None:
            continue
        assert len(segs) % 2 == parity and len(segs) >= 3
        assert sum(c for _, c in segs) == n and {c for _, c in segs} <= {2, 3}
        starts = [s for s, _ in segs]
        assert all((a + c) % n == b for (a, c), b in zip(segs, starts[1:] + starts[:1]))
    # one of the two parities always exists for n >= 6
    assert any(fallback._partition(pts, parity=p) is not None for p in (0, 1))


def _grid_elems():
    """A 4 x 3 grid of coarse quads, node (i, j) -> 5 * j + i, every edge of count 2."""
    P = np.array([[i, j] for j in range(4) for i in range(5)], float)
    elems = [[5 * j + i, 5 * j + i + 1, 5 * (j + 1) + i + 1, 5 * (j + 1) + i] for j in range(3) for i in range(4)]
    count = {fallback._ekey(a, b): 2 for e in elems for a, b in zip(e, e[1:] + e[:1])}
    return P, elems, count


def _bent(elems, count):
    out = 0
    for e in elems:
        c = [count[fallback._ekey(a, b)] for a, b in zip(e, e[1:] + e[:1])]
        out += c[0] != c[2] or c[1] != c[3]
    return out


@pytest.mark.parametrize("odd, bent", [(((5, 10), (9, 14)), 0), (((0, 5), (18, 19)), 1), (((0, 1), (14, 19)), 1)])
def test_parity_paths_go_straight_through_quads(odd, bent):
    """Odd boundary edges are paired by a path that turns as rarely as it can: facing each other
    across a row of quads, no quad is left with unequal opposite sides (to be split into
    triangles); from a side of a corner quad to a side of the opposite corner one, one (a
    shortest path that ignores turns may take three)."""
    P, elems, count = _grid_elems()
    for a, b in odd:
        count[fallback._ekey(a, b)] = 3
    fallback._fix_parity(elems, count, P)
    assert _bent(elems, count) == bent
    for e in elems:
        assert sum(count[fallback._ekey(a, b)] for a, b in zip(e, e[1:] + e[:1])) % 2 == 0
