"""The 2D kernel, checked against hand computations and invariants."""

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

from agents.geometry import (
    angle_based_smooth,
    corner_jacobians,
    interior_angles,
    laplacian_smooth,
    loop_defects,
    optimize_nodes,
    oriented,
    points_in_region,
    pole_of_inaccessibility,
    quad_is_convex,
    quad_is_valid,
    resample_loop,
    scaled_jacobian,
    scaled_jacobian_3d,
    segments_intersect,
    self_intersections,
    signed_area,
    triangulate_region,
    untangle,
)
from tests.shapes import circle, square

SQ = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])


def grid(n: int):
    x, y = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    pts = np.c_[x.ravel(), y.ravel()]
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    quads = np.array(
        [[idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]] for i in range(n) for j in range(n)]
    )
    fixed = np.zeros(len(pts), bool)
    fixed[idx[0]] = fixed[idx[-1]] = fixed[idx[:, 0]] = fixed[idx[:, -1]] = True
    return pts, quads, fixed


def test_signed_area_and_orientation():
    assert signed_area(SQ) == 1.0
    cw, perm = oriented(SQ, ccw=False)
    assert signed_area(cw) == -1.0
    np.testing.assert_array_equal(cw, SQ[perm])


def test_interior_angles_of_an_l():
    L = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2.0]])
    ang = np.rad2deg(interior_angles(L))
    np.testing.assert_allclose(ang, [90, 90, 90, 270, 90, 90])
    np.testing.assert_allclose(np.rad2deg(interior_angles(L[::-1], ccw=False)), ang[::-1])


def test_segments_intersect_cases():
    a, b = np.array([0.0, 0]), np.array([2.0, 2])
    assert segments_intersect(a, b, np.array([0.0, 2]), np.array([2.0, 0]))
    assert not segments_intersect(a, b, np.array([3.0, 0]), np.array([4.0, 1]))
    # touching at an end point counts unless proper
    t0, t1 = np.array([2.0, 2]), np.array([3.0, 0])
    assert segments_intersect(a, b, t0, t1)
    assert not segments_intersect(a, b, t0, t1, proper=True)
    # vectorised over many pairs
    p0 = np.zeros((5, 2))
    p1 = np.ones((5, 2))
    q0 = np.c_[np.arange(5.0) - 1, np.ones(5)]
    q1 = np.c_[np.arange(5.0) - 1, np.zeros(5)]
    np.testing.assert_array_equal(segments_intersect(p0, p1, q0, q1), [False, True, True, False, False])


def test_self_intersections_and_defects():
    assert len(self_intersections(SQ)) == 0
    bow = np.array([[0, 0], [1, 1], [1, 0], [0, 1.0]])
    np.testing.assert_array_equal(self_intersections(bow), [[0, 2]])
    assert "self-intersects" in loop_defects(bow)[0]
    assert "zero-length" in loop_defects(np.array([[0, 0], [1, 0], [1, 0], [0, 1.0]]))[0]
    assert "at least 3" in loop_defects(SQ[:2])[0]
    assert loop_defects(np.array([[0, 0], [1, 0], [2, 0.0]]))  # collinear: folds back
    assert loop_defects(SQ) == []


def test_points_in_region_with_hole():
    region = shapely.Polygon(square(1, 4.0), [square(1, 2.0) + 1])
    pts = np.array([[0.5, 0.5], [2, 2], [5, 5], [0, 1]])
    np.testing.assert_array_equal(points_in_region(pts, region), [True, False, False, False])
    np.testing.assert_array_equal(points_in_region(pts, region, boundary=True), [True, False, False, True])


def test_quad_validity():
    assert quad_is_convex(SQ)
    assert not quad_is_convex(SQ[::-1])  # clockwise
    dart = np.array([[0, 0], [2, 0], [0.5, 0.5], [0, 2.0]])
    assert not quad_is_convex(dart)
    region = shapely.Polygon(square(1, 3.0))
    assert quad_is_valid(SQ, region)
    assert not quad_is_valid(SQ + 2.5, region)  # sticks out
    wall = (np.array([[0.5, -1.0]]), np.array([[0.5, 2.0]]))
    assert not quad_is_valid(SQ, region, edges=wall)
    assert quad_is_valid(SQ, region, edges=(wall[0] + [1.5, 0], wall[1] + [1.5, 0]))


def test_scaled_jacobian_by_hand():
    assert scaled_jacobian(SQ, np.array([[0, 1, 2, 3]]))[0] == pytest.approx(1.0)
    # a rhombus with 60 degree corners: sin(60)
    r = np.array([[0, 0], [1, 0], [1.5, np.sqrt(3) / 2], [0.5, np.sqrt(3) / 2]])
    assert scaled_jacobian(r, np.array([[0, 1, 2, 3]]))[0] == pytest.approx(np.sqrt(3) / 2)
    # the corner values of a trapezoid, by hand: 90, 90, 135 (sin = 0.707), 45
    t = np.array([[0, 0], [2, 0], [1, 1], [0, 1.0]])
    cj = corner_jacobians(t, np.array([[0, 1, 2, 3]]))[0]
    np.testing.assert_allclose(cj, [1.0, np.sin(np.pi / 4), np.sin(3 * np.pi / 4), 1.0])
    # inverted (clockwise) is negative
    assert scaled_jacobian(SQ, np.array([[3, 2, 1, 0]]))[0] == pytest.approx(-1.0)


def test_scaled_jacobian_3d_matches_2d_when_flat_and_rotates():
    q = np.array([[0, 1, 2, 3]])
    t = np.array([[0, 0], [2, 0], [1, 1], [0, 1.0]])
    p3 = np.c_[t, np.zeros(4)]
    n = np.tile([0, 0, 1.0], (4, 1))
    assert scaled_jacobian_3d(p3, q, n)[0] == pytest.approx(scaled_jacobian(t, q)[0])
    assert scaled_jacobian_3d(p3, q, -n)[0] == pytest.approx(-corner_jacobians(t, q).max())
    # rotate the quad and its normals into a tilted plane: same value
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    assert scaled_jacobian_3d(p3 @ R.T, q, n @ R.T)[0] == pytest.approx(scaled_jacobian(t, q)[0])


def test_scaled_jacobian_3d_is_the_cross_product_formula_bit_for_bit():
    # the function spells np.cross and np.linalg.norm out by components for speed; the 3D
    # repair's choices depend on its last bits, so it must stay the same arithmetic
    rng = np.random.default_rng(3)
    for t in range(200):
        n, m = int(rng.integers(4, 40)), int(rng.integers(1, 30))
        P = rng.normal(size=(n, 3)) * 10 ** rng.uniform(-3, 3)
        Q = rng.integers(0, n, size=(m, 4))
        N = rng.normal(size=(n, 3))
        N /= np.linalg.norm(N, axis=1)[:, None]
        cn = N[Q] if t % 2 else N
        p = P[Q]
        e1, e2 = np.roll(p, -1, axis=1) - p, np.roll(p, 1, axis=1) - p
        crs = np.einsum("mkd,mkd->mk", np.cross(e1, e2), N[Q])
        den = np.linalg.norm(e1, axis=-1) * np.linalg.norm(e2, axis=-1)
        ref = np.where(den > 0, crs / np.where(den > 0, den, 1.0), -1.0).min(axis=1)
        assert np.array_equal(scaled_jacobian_3d(P, Q, cn), ref)


def test_laplacian_and_angle_smoothing_repair_a_perturbed_grid():
    pts, quads, fixed = grid(8)
    rng = np.random.default_rng(0)
    noisy = pts.copy()
    noisy[~fixed] += rng.uniform(-0.04, 0.04, (int((~fixed).sum()), 2))
    before = scaled_jacobian(noisy, quads)
    for fn in (laplacian_smooth, angle_based_smooth):
        out = fn(noisy, quads, fixed, iterations=20)
        np.testing.assert_array_equal(out[fixed], noisy[fixed])
        after = scaled_jacobian(out, quads)
        assert after.min() > before.min() and after.mean() > before.mean()
        assert after.min() > 0.9


def test_untangle_fixes_an_inverted_node():
    pts, quads, fixed = grid(4)
    bad = pts.copy()
    centre = np.argmin(np.linalg.norm(pts - 0.5, axis=1))
    bad[centre] = [0.7, 0.92]  # folds two quads over
    assert scaled_jacobian(bad, quads).min() < 0
    out = untangle(bad, quads, fixed)
    assert scaled_jacobian(out, quads).min() > 0
    np.testing.assert_array_equal(out[fixed], bad[fixed])


def test_optimize_nodes_raises_the_minimum_of_a_perturbed_grid():
    pts, quads, fixed = grid(8)
    rng = np.random.default_rng(1)
    noisy = pts.copy()
    noisy[~fixed] += rng.uniform(-0.06, 0.06, (int((~fixed).sum()), 2))
    before = scaled_jacobian(noisy, quads)
    out = optimize_nodes(noisy, quads, fixed, below=1.0)
    np.testing.assert_array_equal(out[fixed], noisy[fixed])
    after = scaled_jacobian(out, quads)
    assert after.min() > max(0.9, before.min())


def test_optimize_nodes_searches_only_independent_nodes_together():
    """Nodes searched at once share no quad, so each one's search sees fixed neighbours: the
    vectorised search equals the one-node search node by node."""
    from agents.geometry.smoothing import independent_groups, node_quads

    pts, quads, fixed = grid(6)
    ptr, idx = node_quads(len(pts), quads)
    free = np.flatnonzero(~fixed)
    groups = independent_groups(free, quads, ptr, idx)
    assert sorted(np.concatenate(groups).tolist()) == free.tolist()
    for g in groups:
        owners = [set(idx[ptr[i] : ptr[i + 1]].tolist()) for i in g]
        assert all(not (a & b) for k, a in enumerate(owners) for b in owners[k + 1 :])
    rng = np.random.default_rng(2)
    noisy = pts.copy()
    noisy[~fixed] += rng.uniform(-0.05, 0.05, (len(free), 2))
    together = optimize_nodes(noisy, quads, fixed, nodes=groups[0], sweeps=1)
    for i in groups[0]:
        alone = optimize_nodes(noisy, quads, fixed, nodes=np.array([i]), sweeps=1)
        np.testing.assert_allclose(together[i], alone[i], rtol=0, atol=1e-12)


def test_ring_quality_of_some_rows_is_those_rows_bit_for_bit():
    """The compass search evaluates only the nodes still searching (rows): their values must be
    those of the whole group's evaluation exactly, so the search moves nodes as before."""
    from agents.geometry.smoothing import _Rings, independent_groups, node_quads

    pts, quads, fixed = grid(9)
    rng = np.random.default_rng(3)
    pts = pts + rng.uniform(-0.04, 0.04, pts.shape) * ~fixed[:, None]
    ptr, idx = node_quads(len(pts), quads)
    group = independent_groups(np.flatnonzero(~fixed), quads, ptr, idx)[0]
    rings = _Rings(pts, quads, ptr, idx, group)
    X = pts[group][:, None, :] + rng.normal(scale=0.02, size=(len(group), 8, 2))
    rows = np.array([0, 2, 3, len(group) - 1])
    np.testing.assert_array_equal(rings.quality(X[rows], rows), rings.quality(X)[rows])


def test_pole_of_inaccessibility():
    p, r = pole_of_inaccessibility(square(1, 2.0))
    np.testing.assert_allclose(p, [1, 1], atol=1e-2)
    assert r == pytest.approx(1.0, abs=1e-2)
    p, r = pole_of_inaccessibility(circle(64, 3.0), [circle(32, 1.0)])
    assert 1.8 < np.linalg.norm(p) < 2.2


def test_resample_keeps_corners():
    L = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2.0]])
    r = resample_loop(L, 0.25)
    for c in L:
        assert np.min(np.linalg.norm(r - c, axis=1)) < 1e-12
    le = np.linalg.norm(np.roll(r, -1, 0) - r, axis=1)
    np.testing.assert_allclose(le, 0.25)


@given(st.integers(8, 80), st.floats(0.05, 0.3))
def test_triangulation_keeps_boundary_and_area(n, h):
    outer = circle(n, 1.0)
    hole = circle(max(3, n // 3), 0.4)[::-1]
    pts = np.r_[outer, hole]
    loops = [np.arange(n), np.arange(n, len(pts))]
    P, T = triangulate_region(pts, loops, size=lambda x: np.full(len(x), h))
    np.testing.assert_array_equal(P[: len(pts)], pts)
    a = P[T]
    area = 0.5 * ((a[:, 1, 0] - a[:, 0, 0]) * (a[:, 2, 1] - a[:, 0, 1]) - (a[:, 1, 1] - a[:, 0, 1]) * (a[:, 2, 0] - a[:, 0, 0]))
    assert area.min() > 0
    assert area.sum() == pytest.approx(abs(signed_area(outer)) - abs(signed_area(hole)), rel=1e-9)
    # every boundary edge is an edge of the triangulation
    e = {tuple(sorted(x)) for t in T for x in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    for lp in loops:
        for a_, b_ in zip(lp, np.roll(lp, -1)):
            assert tuple(sorted((a_, b_))) in e


def test_roll_is_numpy_roll():
    from agents.geometry.loops import roll

    rng = np.random.default_rng(0)
    for shape, axis in [((7, 2), 0), ((5, 4, 2), 1), ((9,), 0), ((1, 2), 0)]:
        a = rng.normal(size=shape)
        for s in (-2, -1, 0, 1, 2, 5):
            np.testing.assert_array_equal(roll(a, s, axis), np.roll(a, s, axis=axis))


def test_irregular_share_counts_interior_valence():
    from agents.geometry.quality import irregular_share

    # a 3x3 grid of quads: 4 interior nodes, all of valence 4
    ids = np.arange(16).reshape(4, 4)
    grid = np.array([[ids[i, j], ids[i, j + 1], ids[i + 1, j + 1], ids[i + 1, j]] for i in range(3) for j in range(3)])
    assert irregular_share(grid) == 0.0
    # three quads around a node of valence 3 (a triangle split into quads): its one interior
    # node is irregular
    tri = np.array([[0, 1, 6, 5], [1, 2, 3, 6], [6, 3, 4, 5]])
    assert irregular_share(tri) == 1.0
    # a closed cube of six quads: no boundary, every node of valence 3
    cube = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
    assert irregular_share(cube) == 1.0
    assert irregular_share(np.zeros((0, 4), dtype=int)) == 0.0
