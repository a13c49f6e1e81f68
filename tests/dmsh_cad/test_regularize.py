"""Cavity remeshing (dmsh_cad.regularize): the two patterns on hand-made loops, a hand-made
irregular grid made regular again, and properties on fallback meshes of random polygons (still
all-quad, same boundary, conforming, no inverted quad, fewer irregular nodes, minimum kept)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.geometry.loops import signed_area
from agents.geometry.quality import scaled_jacobian
from dmsh_cad import fallback
from dmsh_cad.errors import MeshingError
from dmsh_cad.planar import mesh_polygon
from dmsh_cad.regularize import irregular_nodes, regularize, star_pattern
from tests.dmsh_cad.test_cleanup import (
    assert_same_boundary_conforming,
    rotated_grid,
    star,
    valences,
)
from tests.dmsh_cad.test_repair import grid


def polygon_loop(corners, per_side):
    """A counter-clockwise loop through ``corners`` with ``per_side[i]`` segments on side i."""
    pts = []
    for i, m in enumerate(per_side):
        a, b = np.asarray(corners[i], float), np.asarray(corners[(i + 1) % len(corners)], float)
        pts += [a + (b - a) * t / m for t in range(m)]
    return np.array(pts)


def test_star_pattern_of_a_triangle_has_one_three_valent_node():
    corners = [(0, 0), (1, 0), (0.5, math.sqrt(3) / 2)]
    pts = polygon_loop(corners, [4, 4, 4])
    types = np.zeros(len(pts), dtype=int)
    types[[0, 4, 8]] = 1
    P, Q = star_pattern(pts, types)
    np.testing.assert_array_equal(P[:12], pts)
    assert len(Q) == 3 * 2 * 2  # three 2 x 2 sectors
    val = valences(P, Q)
    assert sorted(val[12:].tolist()).count(3) == 1 and np.sum(val[12:] != 4) == 1
    assert scaled_jacobian(P, Q).min() > 0.5
    assert_same_boundary_conforming(P, Q, pts, 12)


def test_star_pattern_of_a_pentagon_has_one_five_valent_node():
    t = np.pi / 2 + 2 * np.pi * np.arange(5) / 5
    pts = polygon_loop(np.column_stack([np.cos(t), np.sin(t)]), [4] * 5)
    types = np.zeros(len(pts), dtype=int)
    types[::4] = 1
    P, Q = star_pattern(pts, types)
    assert len(Q) == 5 * 2 * 2
    val = valences(P, Q)
    assert np.sum(val[20:] == 5) == 1 and np.sum(val[20:] != 4) == 1
    assert scaled_jacobian(P, Q).min() > 0.5
    assert_same_boundary_conforming(P, Q, pts, 20)


def test_star_pattern_refuses_sides_without_a_solution():
    corners = [(0, 0), (1, 0), (0.5, 0.9)]
    for sides in ([3, 3, 3], [1, 1, 6]):  # half-integer separatrices; a side over the others
        pts = polygon_loop(corners, sides)
        types = np.zeros(len(pts), dtype=int)
        types[np.cumsum([0] + sides[:-1])] = 1
        with pytest.raises(MeshingError):
            star_pattern(pts, types)
    with pytest.raises(MeshingError):  # four corners: that is a mapped patch, not a star
        pts = polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)], [2, 2, 2, 2])
        types = np.zeros(8, dtype=int)
        types[::2] = 1
        star_pattern(pts, types)


def test_a_turned_edge_in_a_grid_is_remeshed_regular():
    P, Q, nb = rotated_grid()
    loops = [np.arange(nb)]
    assert len(irregular_nodes(P, Q, loops)) == 4
    RP, RQ, removed = regularize(P, Q, loops)
    assert removed == 4 and len(irregular_nodes(RP, RQ, loops)) == 0
    assert len(RQ) == 25
    assert_same_boundary_conforming(RP, RQ, P, nb)
    assert scaled_jacobian(RP, RQ).min() >= scaled_jacobian(P, Q).min()


def test_a_regular_mesh_comes_back_as_it_was():
    P, Q, nb = grid(6)
    RP, RQ, removed = regularize(P, Q, [np.arange(nb)])
    assert removed == 0 and RP is P and RQ is Q


def test_nothing_is_taken_that_fails_the_quality_guard(monkeypatch):
    # a replacement must keep its cavity's mean within MEAN_SLACK: asked to raise it by 1 (no
    # quad mesh can), nothing is taken and the mesh stays as it was
    import dmsh_cad.regularize as reg

    P, Q, nb = rotated_grid()
    monkeypatch.setattr(reg, "MEAN_SLACK", -1.0)
    RP, RQ, removed = regularize(P, Q, [np.arange(nb)])
    assert removed == 0
    np.testing.assert_array_equal(RQ, Q)
    np.testing.assert_array_equal(RP, P)


def irregular_count(P, Q, loops):
    return len(irregular_nodes(P, Q, loops))


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([24, 32, 40]))
def test_fallback_meshes_keep_their_boundary_minimum_and_lose_irregular_nodes(seed, n):
    pts = star(seed, n)
    if np.any(np.linalg.norm(pts - np.roll(pts, 1, 0), axis=1) < 0.05):
        return
    loops = [np.arange(n)]
    try:
        P, Q = fallback.mesh_region(pts, loops, cascade=False, repair=False)
    except MeshingError:
        return
    RP, RQ, removed = regularize(P, Q, loops)
    assert_same_boundary_conforming(RP, RQ, P, n)
    assert RQ.shape[1] == 4
    assert scaled_jacobian(RP, RQ).min() >= scaled_jacobian(P, Q).min() - 1e-12
    assert irregular_count(RP, RQ, loops) == irregular_count(P, Q, loops) - removed
    assert removed >= 0


def test_a_benchmark_domain_loses_irregular_nodes():
    # FreeMesh-RL's boundary9 (samples/domains): the fallback's mesh, then the remeshing
    path = Path(__file__).resolve().parents[2] / "samples" / "domains" / "boundary9.json"
    pts = np.array(json.loads(path.read_text()), dtype=float)
    if signed_area(pts) < 0:
        pts = pts[::-1].copy()
    loops = [np.arange(len(pts))]
    P, Q = fallback.mesh_region(pts, loops)
    RP, RQ, removed = regularize(P, Q, loops)
    before = irregular_count(P, Q, loops)
    assert removed >= 0.1 * before  # measured: 63 -> 52
    assert_same_boundary_conforming(RP, RQ, P, len(pts))
    assert scaled_jacobian(RP, RQ).min() >= scaled_jacobian(P, Q).min()
    assert scaled_jacobian(RP, RQ).mean() >= scaled_jacobian(P, Q).mean() - 0.005


def test_the_planar_pipeline_reports_what_it_removed():
    # a domain with holes: the fallback's blocks are remeshed, the block info says how much
    mesh = mesh_polygon(star(7, 40), holes=[0.2 * star(8, 16)], size=0.08, method="fallback")
    blocks = mesh.info["blocks"]
    assert all("regularized" in b for b in blocks)
    mesh.validate()
