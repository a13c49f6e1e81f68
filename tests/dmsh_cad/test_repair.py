"""Local remeshing of poor quads (dmsh_cad.repair): the patch is cut out along mesh edges,
remeshed with its boundary kept, and only a better patch is kept."""

import numpy as np

from agents.geometry.quality import scaled_jacobian
from dmsh_cad.fallback import mesh_region
from dmsh_cad.mesh import QuadMesh
from dmsh_cad.repair import patch_loops, repair_patches


def grid(n: int):
    """An n x n grid of the unit square: boundary nodes first (counter-clockwise), then the
    interior ones; counter-clockwise quads."""
    ij = [(i, j) for j in range(n + 1) for i in range(n + 1)]
    on_b = [i in (0, n) or j in (0, n) for i, j in ij]
    ring = [(i, 0) for i in range(n)] + [(n, j) for j in range(n)] + [(n - i, n) for i in range(n)] + [(0, n - j) for j in range(n)]
    order = ring + [p for p, b in zip(ij, on_b) if not b]
    idx = {p: k for k, p in enumerate(order)}
    P = np.array(order, dtype=float) / n
    Q = np.array([[idx[(i, j)], idx[(i + 1, j)], idx[(i + 1, j + 1)], idx[(i, j + 1)]] for j in range(n) for i in range(n)])
    return P, Q, len(ring)


def mesher(p, loops):
    return mesh_region(p, loops, repair=False)


def test_patch_loops_of_a_ring_of_quads():
    P, Q, nb = grid(4)
    ring = np.array([k for k in range(len(Q)) if k not in (5, 6, 9, 10)])  # the 12 outer quads
    loops = patch_loops(P, Q[ring])
    assert loops is not None and len(loops) == 2
    assert len(loops[0]) == 16 and len(loops[1]) == 8  # the square's boundary, the hole's
    # two quads meeting at a node only: the boundary pinches there
    assert patch_loops(P, Q[[0, 5]]) is None


def test_a_poor_quad_is_mended_and_the_rest_kept():
    P, Q, nb = grid(8)
    P0 = P.copy()
    # pull one interior node almost onto its neighbour: the quads around it become poor
    k = int(Q[27][2])
    P[k] = P[k] + np.array([0.48, 0.45]) / 8
    before = scaled_jacobian(P, Q)
    assert 0 < before.min() < 0.3
    RP, RQ = repair_patches(P, Q, nb, 0.4, mesher)
    after = scaled_jacobian(RP, RQ)
    assert after.min() > before.min() + 0.2
    np.testing.assert_array_equal(RP[:nb], P0[:nb])  # the boundary kept, in order
    # conforming: every edge in one or two quads, the ones in one exactly the boundary's
    mesh = QuadMesh(RP, RQ)
    assert set(mesh.edge_use.tolist()) <= {1, 2}
    open_edges = {tuple(e) for e in np.sort(mesh.boundary_edges, axis=1).tolist()}
    assert open_edges == {(min(a, b), max(a, b)) for a, b in zip(range(nb), np.roll(np.arange(nb), -1))}
    # the quads far from the poor ones are the same
    far = [q for q in Q.tolist() if np.abs(P0[q].mean(axis=0) - P0[k]).max() > 0.45]
    kept = {tuple(q) for q in np.asarray(RP[RQ]).round(12).reshape(-1, 8).tolist()}
    assert all(tuple(np.asarray(P[q]).round(12).ravel().tolist()) in kept for q in far)


def test_nothing_poor_returns_the_mesh():
    P, Q, nb = grid(4)
    RP, RQ = repair_patches(P, Q, nb, 0.4, mesher)
    assert RP is P and RQ is Q
