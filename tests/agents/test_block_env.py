"""The block-decomposition environment (agents.envs.block_env) and its concave domains."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import shapely

from agents.block.domains import KINDS, concave_domain, concave_domains
from agents.envs.block_env import VECTOR_DIM, BlockEnv
from agents.geometry.loops import interior_angles
from agents.hole.domains import HoledDomain, holed_domain
from dmsh_cad.decompose import REFLEX_ANGLE, SPLIT_WEIGHTS, decompose


def play_expert(env, domain):
    obs, info = env.reset(options={"domain": domain})
    done, rewards = False, []
    while not done:
        obs, r, term, trunc, info = env.step(env.expert_action())
        rewards.append(r)
        done = term or trunc
    return info, rewards


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the vector's unbounded Box
        check_env(BlockEnv(image_size=32), skip_render_check=True)


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_is_a_valid_concave_domain_and_the_generator_is_seeded(kind):
    a = concave_domains(11, 3, kind)
    b = concave_domains(11, 3, kind)
    for d, e in zip(a, b):
        np.testing.assert_array_equal(d.points, e.points)
        assert d.n_holes == 0 and d.n_nodes % 2 == 0 and d.name == kind
        assert d.polygon().is_valid
        assert (interior_angles(d.points[d.loops[0]]) > REFLEX_ANGLE).any()


def test_the_expert_replays_the_decomposition_stage_and_the_blocks_are_even():
    env = BlockEnv(image_size=32)
    for d in concave_domains(5, 16):
        info, _ = play_expert(env, d)
        ref = decompose(d.points, d.loops, d.size, holes=False)
        assert sorted(tuple(sorted(c)) for c in info["cuts"]) == sorted(tuple(sorted(c)) for c in ref.cuts)
        xy, regions, ids = env.final_blocks()
        region = d.polygon()
        assert sum(shapely.Polygon(p[lp[0]]).area for p, lp in regions) == pytest.approx(region.area, rel=1e-9)
        assert all(sum(len(lp) for lp in loops) % 2 == 0 for _p, loops in regions)


def test_a_valid_step_is_rewarded_with_its_score_and_an_invalid_one_changes_nothing():
    d = holed_domain(np.array([(0, 0), (1, 0), (1, 0.4), (0.4, 0.4), (0.4, 1), (0, 1)]), [], 1 / 30, "L")
    env = BlockEnv(image_size=32, max_failures=2)
    env.reset(options={"domain": d})
    assert env.target is not None and env.reflex_left == 1
    # a ray straight back along an edge cuts nothing
    _, r, term, _, info = env.step(np.array([1.0], np.float32))
    assert not info["valid"] and r == env.invalid_penalty and not term and not info["cuts"]
    _, r, term, _, info = env.step(np.array([1.0], np.float32))  # the second failure: given up
    assert r == env.invalid_penalty + env.giveup_penalty and term and not info["success"]
    env.reset(options={"domain": d})
    split = env.expert_split()
    _, r, term, _, info = env.step(env.expert_action())
    assert info["valid"] and term and info["success"] and len(info["cuts"]) == 1
    assert r == pytest.approx(sum(SPLIT_WEIGHTS[k] * v for k, v in split.terms.items()))
    assert r == pytest.approx(split.score)


def test_the_observation_turns_with_the_domain():
    """The vector is rotation invariant and the local view is oriented on the bisector: a domain
    turned by 90 degrees looks the same from its reflex node."""
    base = concave_domain(np.random.default_rng(2), "L")
    turn = np.array([[0.0, -1.0], [1.0, 0.0]])
    turned = HoledDomain(base.points @ turn.T, base.loops, base.size, "L turned")
    env = BlockEnv(image_size=64)
    a, _ = env.reset(options={"domain": base})
    b, _ = env.reset(options={"domain": turned})
    assert a["vector"].shape == (VECTOR_DIM,) and a["image"].shape == (2, 64, 64)
    np.testing.assert_allclose(a["vector"], b["vector"], atol=1e-5)
    assert np.mean(a["image"][1] == b["image"][1]) > 0.97
    assert set(np.unique(a["image"][0])) <= {0, 96, 255}


def test_holed_or_odd_domains_are_refused():
    env = BlockEnv(image_size=32)
    ring = holed_domain(np.array([(0, 0), (1, 0), (1, 1), (0, 1)]), [np.array([(0.4, 0.4), (0.4, 0.6), (0.6, 0.6), (0.6, 0.4)])], 0.1)
    with pytest.raises(ValueError):
        env.reset(options={"domain": ring})


def test_drawn_domains_have_a_reflex_node_and_a_given_convex_one_ends_at_once():
    env = BlockEnv(image_size=32)
    env.reset(seed=3)
    for _ in range(30):
        _, info = env.reset()
        assert env.target is not None
    square = holed_domain(np.array([(0, 0), (1, 0), (1, 1), (0, 1)]), [], 0.1, "square")
    env.reset(options={"domain": square})
    _, r, term, trunc, info = env.step(np.zeros(1, np.float32))
    assert r == 0.0 and term and not trunc and info["success"]
    with pytest.raises(RuntimeError):
        env.step(np.zeros(1, np.float32))
