"""Generated holed domains (valid, apart, even, seeded, varied), their file format, and the
blocks ``python -m agents.dump_blocks`` takes from a STEP model."""

from pathlib import Path

import numpy as np
import pytest
import shapely

from agents.envs.hole_env import HoleEnv
from agents.geometry.loops import signed_area
from agents.hole.domains import (
    HOLE_KINDS,
    MAX_HOLES,
    MIN_GAP,
    OUTER_KINDS,
    generated_domain,
    generated_domains,
    load_domains,
    save_domains,
)

ROOT = Path(__file__).resolve().parents[2]
DOMAINS = generated_domains(11, 60)


@pytest.mark.parametrize("k", range(0, 60, 3))
def test_generated_domains_are_valid_and_apart(k):
    d = DOMAINS[k]
    h = d.size
    assert 1 <= d.n_holes <= MAX_HOLES
    assert d.n_nodes % 2 == 0
    assert d.n_nodes == len(d.points)  # every point is a boundary node, used once
    np.testing.assert_array_equal(np.sort(np.concatenate(d.loops)), np.arange(len(d.points)))
    outer = shapely.Polygon(d.points[d.loops[0]])
    assert outer.is_valid and signed_area(d.points[d.loops[0]]) > 0
    holes = [shapely.Polygon(d.points[lp]) for lp in d.loops[1:]]
    for i, (lp, hp) in enumerate(zip(d.loops[1:], holes)):
        assert hp.is_valid and signed_area(d.points[lp]) < 0
        assert outer.contains(hp)
        assert hp.exterior.distance(outer.exterior) >= 0.9 * MIN_GAP * h
        for j in range(i):
            assert hp.distance(holes[j]) >= 0.9 * MIN_GAP * h
    assert d.polygon().is_valid
    for lp in d.loops:
        seg = np.linalg.norm(np.roll(d.points[lp], -1, axis=0) - d.points[lp], axis=1)
        assert seg.min() > 0.25 * h and seg.max() < 2.0 * h  # resampled at about h


def test_generated_domains_are_varied():
    outer = {d.name.split("/")[0] for d in DOMAINS}
    holes = {k for d in DOMAINS for k in d.name.split("/")[1].split("+")}
    assert outer == set(OUTER_KINDS)
    assert holes == set(HOLE_KINDS)
    counts = [d.n_holes for d in DOMAINS]
    assert min(counts) == 1 and max(counts) >= 6
    near_wall = near_hole = 0
    for d in DOMAINS:
        rings = [shapely.LinearRing(d.points[lp]) for lp in d.loops]
        near_wall += any(r.distance(rings[0]) < 2.6 * d.size for r in rings[1:])
        near_hole += any(
            rings[i].distance(rings[j]) < 2.6 * d.size
            for i in range(1, len(rings))
            for j in range(1, i)
        )
    assert near_wall >= 10 and near_hole >= 10
    sizes = [shapely.Polygon(d.points[lp]).area / d.size**2 for d in DOMAINS for lp in d.loops[1:]]
    assert min(sizes) < 10 and max(sizes) > 100  # holes from a few elements to many


def test_same_seed_same_domain():
    a, b = generated_domain(np.random.default_rng(42)), generated_domain(np.random.default_rng(42))
    assert a.name == b.name and a.size == b.size
    np.testing.assert_array_equal(a.points, b.points)
    assert len(a.loops) == len(b.loops)
    for x, y in zip(a.loops, b.loops):
        np.testing.assert_array_equal(x, y)
    c = generated_domain(np.random.default_rng(43))
    assert c.points.shape != a.points.shape or not np.array_equal(c.points, a.points)


def test_save_and_load_keep_every_array(tmp_path):
    domains = DOMAINS[:4]
    path = tmp_path / "d.npz"
    save_domains(path, domains, source="test")
    back = load_domains(path)
    assert len(back) == len(domains)
    for a, b in zip(domains, back):
        assert a.name == b.name and a.size == b.size and b.corner is None
        np.testing.assert_array_equal(a.points, b.points)
        assert len(a.loops) == len(b.loops)
        for x, y in zip(a.loops, b.loops):
            np.testing.assert_array_equal(x, y)


@pytest.mark.occ
def test_dump_blocks_of_the_bracket(tmp_path):
    pytest.importorskip("OCP")
    from agents.dump_blocks import main

    out = tmp_path / "bracket.npz"
    assert (
        main([str(ROOT / "samples" / "step" / "bracket.step"), "-o", str(out), "--holed-only"]) == 0
    )
    domains = load_domains(out)
    assert len(domains) >= 3 and all(d.n_holes >= 1 for d in domains)
    env = HoleEnv()
    for d in domains:
        assert d.n_nodes % 2 == 0 and d.corner is not None and d.corner.any()
        assert d.name.startswith("bracket:face")
        env.reset(options={"domain": d})
        while True:
            *_, term, trunc, info = env.step(env.expert_action())
            if term or trunc:
                break
        assert term and info["success"]
