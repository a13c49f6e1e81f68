"""planar.polish: the last node optimisation of the unstructured methods' meshes.

It moves only free nodes, keeps every quad valid and the block's minimum where it was, and a
block comes out of a batch as it comes out alone, bit for bit (the meshes must not depend on
which blocks a worker was given)."""

from __future__ import annotations

import numpy as np
import pytest

import dmsh_cad
from agents.geometry.quality import scaled_jacobian
from agents.geometry.smoothing import column_sum
from dmsh_cad import planar, slide
from dmsh_cad.planar import polish, prepare_region, run_methods
from tests.dmsh_cad.test_fallback import check_mesh
from tests.shapes import circle, l_shape, polyline, square

SHAPES = [
    (square(12, 3.0), [circle(16, 0.6, (1.5, 1.5))[::-1]]),
    (l_shape(6), []),
    (polyline([(0, 0), (5, 0), (5, 1), (1, 3), (0, 3)], 5), []),
]


def unpolished(outer, holes, method: str):
    """``(xy, quads, block, n_boundary)`` of ``method`` with polishing off."""
    points, loops = prepare_region(outer, holes)
    old = planar.POLISH_SWEEPS
    planar.POLISH_SWEEPS = 0
    try:
        xy, quads, block = run_methods(points, loops, [method])
    finally:
        planar.POLISH_SWEEPS = old
    return xy, quads, block, len(points)


@pytest.mark.parametrize("k", range(len(SHAPES)))
def test_polish_moves_only_free_nodes_and_keeps_the_minimum(k):
    outer, holes = SHAPES[k]
    xy, quads, block, nb = unpolished(outer, holes, "fallback")
    ((new, q2, b2),) = polish([(xy, quads, block)], [nb], sweeps=2)
    np.testing.assert_array_equal(q2, quads)
    np.testing.assert_array_equal(new[:nb], xy[:nb])  # boundary nodes exactly where they were
    sj = scaled_jacobian(new, quads)
    assert sj.min() >= block["min_quality"]
    assert b2["min_quality"] == pytest.approx(sj.min()) and b2["mean_quality"] == pytest.approx(sj.mean())
    assert b2["polish_seconds"] >= 0
    check_mesh(dmsh_cad.QuadMesh(new, quads), outer, holes)  # valid, same boundary, same area


def test_polish_raises_the_mean_of_a_fallback_mesh():
    outer, holes = SHAPES[0]
    xy, quads, block, nb = unpolished(outer, holes, "fallback")
    ((new, _, b2),) = polish([(xy, quads, block)], [nb], sweeps=2)
    assert b2["mean_quality"] > block["mean_quality"] + 1e-3
    assert np.abs(new - xy).max() > 0


def test_a_block_polished_in_a_batch_is_the_block_polished_alone():
    meshes = [unpolished(o, h, "fallback") for o, h in SHAPES]
    meshes += [unpolished(*SHAPES[1], "submap")] + [unpolished(o, h, "agent") for o, h in SHAPES[1:]]
    alone = [polish([(xy, q, b)], [nb])[0] for xy, q, b, nb in meshes]
    together = polish([(xy, q, b) for xy, q, b, _ in meshes], [nb for *_, nb in meshes])
    for (x1, q1, b1), (x2, q2, b2) in zip(alone, together):
        np.testing.assert_array_equal(x1, x2)
        np.testing.assert_array_equal(q1, q2)
        assert b1["min_quality"] == b2["min_quality"] and b1["mean_quality"] == b2["mean_quality"]


def test_polish_gives_a_mesh_back_unchanged_where_its_minimum_would_fall():
    outer, holes = SHAPES[1]
    xy, quads, block, nb = unpolished(outer, holes, "fallback")
    claimed = dict(block, min_quality=2.0)  # no mesh reaches it: every result is "worse"
    ((new, q2, b2),) = polish([(xy, quads, claimed)], [nb])
    assert new is xy and q2 is quads and b2["min_quality"] == 2.0


def test_polish_off_is_the_identity():
    outer, holes = SHAPES[0]
    xy, quads, block, nb = unpolished(outer, holes, "fallback")
    ((new, _, b2),) = polish([(xy, quads, block)], [nb], sweeps=0)
    assert new is xy and b2 is block


def test_auto_polishes_its_unstructured_blocks():
    outer, holes = SHAPES[0]
    points, loops = prepare_region(outer, holes)
    xy, quads, block = run_methods(points, loops, ["fallback"])
    assert "polish_seconds" in block
    raw = unpolished(outer, holes, "fallback")
    assert block["mean_quality"] > raw[2]["mean_quality"]


def test_column_sum_ignores_padding_bit_for_bit():
    rng = np.random.default_rng(3)
    a = rng.random((50, 7, 11))
    padded = np.concatenate([a, np.zeros((50, 7, 5))], axis=2)
    np.testing.assert_array_equal(column_sum(a, 2), column_sum(padded, 2))
    np.testing.assert_allclose(column_sum(a, 2), a.sum(axis=2), rtol=1e-14)
    small = rng.random((9, 5))  # under eight terms numpy adds left to right too
    np.testing.assert_array_equal(column_sum(small, 1), small.sum(axis=1))


@pytest.mark.occ
def test_the_lift_undoes_a_polish_that_lowers_the_minimum_on_the_surface(monkeypatch):
    """The bearing shaft's face 13 (a fallback block in a UV frame): polished, its planar
    minimum rises 0.499 -> 0.501 and takes its worst quad out of the 3D repair's reach (below
    0.5), so on the surface it would fall 0.511 -> 0.501; the lift keeps the unpolished one."""
    pytest.importorskip("OCP")
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "tests/data/mechanism_assembly_support_bearing_shaft.stp"
    # the lift's choice, on the mesh as assembled: the smoothing across face edges after it
    # (dmsh_cad.slide) moves the nodes of both meshes again (0.604 polished, 0.607 not)
    monkeypatch.setattr(slide, "SLIDE_SWEEPS", 0)
    polished = dmsh_cad.mesh_step(path, workers=1, decompose="none")
    monkeypatch.setattr(planar, "POLISH_SWEEPS", 0)
    raw = dmsh_cad.mesh_step(path, workers=1, decompose="none")
    assert polished.quality()["min"] >= raw.quality()["min"]
    undone = [b for b in polished.info["blocks"] if "polish" in b]
    assert undone and all(b["polish"].startswith("undone") for b in undone)
    assert not any("unpolished" in b for b in polished.info["blocks"])  # no arrays in the report
