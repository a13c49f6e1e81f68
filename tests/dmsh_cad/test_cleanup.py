"""Topological clean-up (dmsh_cad.cleanup) and the coarse recombination's augmenting paths:
each operation on a small hand-made case, then properties on fallback meshes."""

import json
import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.geometry.loops import signed_area
from agents.geometry.quality import scaled_jacobian
from dmsh_cad import cleanup, fallback
from dmsh_cad.cleanup import (
    KEEP_ABOVE,
    clean_up,
    clean_up_elements,
    ideal_valence,
    quadrangulations,
)
from dmsh_cad.mesh import QuadMesh
from tests.dmsh_cad.test_repair import grid


def valences(P, Q):
    e = np.unique(np.sort(np.stack([Q, np.roll(Q, -1, axis=1)], -1).reshape(-1, 2), axis=1), axis=0)
    return np.bincount(e.ravel(), minlength=len(P))


def square_loop(nb):
    return [np.arange(nb)]


def assert_same_boundary_conforming(P, Q, P0, nb):
    np.testing.assert_array_equal(P[:nb], P0[:nb])
    mesh = QuadMesh(P, Q)
    assert set(mesh.edge_use.tolist()) <= {1, 2}
    open_edges = {tuple(e) for e in np.sort(mesh.boundary_edges, axis=1).tolist()}
    assert open_edges == {(min(a, b), max(a, b)) for a, b in zip(range(nb), np.roll(np.arange(nb), -1))}
    assert scaled_jacobian(P, Q).min() > 0
    assert len(np.unique(Q)) == len(P)  # no node left unused


def irregular_interior(P, Q, nb):
    return int(np.sum(valences(P, Q)[nb:] != 4))


def test_quadrangulations_of_small_polygons():
    assert [len(quadrangulations(n)) for n in (4, 6, 8, 10)] == [1, 3, 12, 55]
    for div in quadrangulations(8):
        assert len(div) == 3
        # the quads tile the octagon: every side once, every diagonal twice
        edges = [tuple(sorted((q[i], q[(i + 1) % 4]))) for q in div for i in range(4)]
        sides = {tuple(sorted((i, (i + 1) % 8))) for i in range(8)}
        assert all(edges.count(s) == 1 for s in sides)
        assert all(edges.count(e) == 2 for e in set(edges) - sides)


def rotated_grid():
    """A 5 x 5 grid of the unit square whose interior edge between quads 6 and 7 is turned to
    one diagonal of their hexagon: four irregular nodes."""
    P, Q, nb = grid(5)
    a, b = [v for v in Q[6] if v in Q[7]]
    q1 = list(Q[6])
    while not (q1[0] == a and q1[1] == b) and not (q1[0] == b and q1[1] == a):
        q1 = q1[1:] + q1[:1]
    a, b, c, d = q1
    q2 = list(Q[7])
    while q2[0] != b:
        q2 = q2[1:] + q2[:1]
    _, _, e, f = q2
    Q = Q.copy()
    Q[6], Q[7] = [e, f, b, c], [c, d, a, e]
    return P.copy(), Q, nb


def test_a_rotated_edge_is_rotated_back():
    P, Q, nb = rotated_grid()
    assert irregular_interior(P, Q, nb) == 4
    RP, RQ = clean_up(P, Q, nb, square_loop(nb))
    assert irregular_interior(RP, RQ, nb) == 0
    assert len(RQ) == len(Q)
    assert_same_boundary_conforming(RP, RQ, P, nb)


def test_a_split_node_is_collapsed_back():
    P, Q, nb = grid(6)
    v = int(Q[14][2])  # an interior node
    p = P[v].copy()
    h = 1 / 6
    left, right = [int(u) for u in np.flatnonzero(np.all(np.isclose(P, p + [[-h, 0]]), 1) | np.all(np.isclose(P, p + [[h, 0]]), 1))]
    if P[left, 0] > P[right, 0]:
        left, right = right, left
    # split v into an upper and a lower node with a new quad (left, low, right, up) between
    up, low = v, len(P)
    P = np.vstack([P, p])
    P[up] = p + [0, 0.25 * h]
    P[low] = p - [0, 0.25 * h]
    Q = Q.copy()
    for k in range(len(Q)):
        if v in Q[k] and P[Q[k]].mean(axis=0)[1] < p[1]:
            Q[k][list(Q[k]).index(v)] = low
    Q = np.vstack([Q, [left, low, right, up]])
    assert irregular_interior(P, Q, nb) == 4
    RP, RQ = clean_up(P, Q, nb, square_loop(nb))
    assert irregular_interior(RP, RQ, nb) == 0
    assert len(RQ) == len(Q) - 1 and len(RP) == len(P) - 1
    assert_same_boundary_conforming(RP, RQ, P, nb)


def test_a_doublet_is_removed():
    P, Q, nb = grid(4)
    a, b, c, d = Q[5]
    n = len(P)
    P = np.vstack([P, P[[a, b, c, d]].mean(axis=0)])
    Q = np.vstack([np.delete(Q, 5, axis=0), [[a, b, c, n], [a, n, c, d]]])
    assert valences(P, Q)[n] == 2
    RP, RQ = clean_up(P, Q, nb, square_loop(nb))
    assert len(RP) == len(P) - 1 and len(RQ) == len(Q) - 1
    assert irregular_interior(RP, RQ, nb) == 0
    assert_same_boundary_conforming(RP, RQ, P, nb)


def test_two_triangles_joined_through_a_quad():
    # a triangle, a quad, a triangle in a row: their hexagon is re-divided into two quads
    t = np.deg2rad(180 + 60 * np.arange(6))  # a regular hexagon, counter-clockwise from the left
    P = np.column_stack([np.cos(t), np.sin(t)])
    elems = [[0, 1, 5], [1, 2, 4, 5], [2, 3, 4]]
    fixed = np.ones(len(P), dtype=bool)
    ideal = np.full(len(P), 2)
    RP, out, alive = clean_up_elements(P, elems, fixed, ideal)
    assert sorted(len(e) for e in out) == [4, 4]
    assert alive.all()
    assert scaled_jacobian(RP, np.array(out)).min() > 0.5
    edges = [tuple(sorted((e[i], e[(i + 1) % 4]))) for e in out for i in range(4)]
    sides = {tuple(sorted((i, (i + 1) % 6))) for i in range(6)}
    assert all(edges.count(s) == 1 for s in sides)


def test_augmenting_path_rematches_a_strip_of_triangles():
    # the dual of four triangles in a strip is a path 0-1-2-3; greedy took the middle pair
    mate = np.array([-1, 2, 1, -1])
    fallback._augment(mate, [[1], [0, 2], [1, 3], [2]], depth=4)
    assert mate.tolist() == [1, 0, 3, 2]


def star(seed: int, n: int):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 2 * math.pi, n))
    t += np.linspace(0, 0.3, n)  # keep the angles apart
    t = np.sort(t % (2 * math.pi))
    r = rng.uniform(0.6, 1.0, n)
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([24, 32, 40]))
def test_clean_up_of_fallback_meshes_keeps_the_boundary_and_the_minimum(seed, n):
    pts = star(seed, n)
    if np.any(np.linalg.norm(pts - np.roll(pts, 1, 0), axis=1) < 0.05):
        return
    loops = [np.arange(n)]
    old = fallback.CLEAN_COARSE
    fallback.CLEAN_COARSE = False
    try:
        P, Q = fallback.mesh_region(pts, loops, cascade=False, repair=False)
    except Exception:
        return
    finally:
        fallback.CLEAN_COARSE = old
    RP, RQ = clean_up(P, Q, n, loops)
    assert_same_boundary_conforming(RP, RQ, P, n)
    assert scaled_jacobian(RP, RQ).min() >= min(scaled_jacobian(P, Q).min(), KEEP_ABOVE) - 1e-9
    # irregular nodes, the boundary's counted against their ideal valence, are never more
    ideal = ideal_valence(pts, loops, n)
    def irregular(P, Q):
        val = valences(P, Q)
        return int(np.sum(val[n:] != 4) + np.sum(val[:n] != ideal))

    assert irregular(RP, RQ) <= irregular(P, Q)


def test_cleaned_coarse_mesh_leaves_fewer_irregular_nodes():
    # a real benchmark domain (FreeMesh-RL boundary9, in samples/domains): the fallback with
    # and without the clean-up of its coarse mesh
    path = Path(__file__).resolve().parents[2] / "samples" / "domains" / "boundary9.json"
    pts = np.array(json.loads(path.read_text()), dtype=float)
    if signed_area(pts) < 0:
        pts = pts[::-1].copy()
    loops = [np.arange(len(pts))]
    old = fallback.CLEAN_COARSE
    try:
        fallback.CLEAN_COARSE = False
        P0, Q0 = fallback.mesh_region(pts, loops)
        fallback.CLEAN_COARSE = True
        P1, Q1 = fallback.mesh_region(pts, loops)
    finally:
        fallback.CLEAN_COARSE = old
    n = len(pts)
    share0 = irregular_interior(P0, Q0, n) / (len(P0) - n)
    share1 = irregular_interior(P1, Q1, n) / (len(P1) - n)
    assert share1 < 0.7 * share0
    assert scaled_jacobian(P1, Q1).mean() >= scaled_jacobian(P0, Q0).mean()


def test_the_memory_of_failed_attempts_changes_no_mesh(monkeypatch):
    # an attempt that failed is skipped while nothing within its reach changes; with the
    # memory switched off every attempt is made again, and the meshes must be the same
    path = Path(__file__).resolve().parents[2] / "samples" / "domains" / "boundary9.json"
    pts = np.array(json.loads(path.read_text()), dtype=float)
    if signed_area(pts) < 0:
        pts = pts[::-1].copy()
    loops = [np.arange(len(pts))]
    skipped = []
    remember = cleanup._Mesh.unchanged_since

    def counting(self, key, start, reach):
        out = remember(self, key, start, reach)
        skipped.append(out)
        return out

    monkeypatch.setattr(cleanup._Mesh, "unchanged_since", counting)
    P1, Q1 = fallback.mesh_region(pts, loops)
    assert any(skipped)  # the memory did skip attempts here
    monkeypatch.setattr(cleanup._Mesh, "unchanged_since", lambda self, key, start, reach: False)
    P0, Q0 = fallback.mesh_region(pts, loops)
    np.testing.assert_array_equal(P1, P0)
    np.testing.assert_array_equal(Q1, Q0)
