"""The meshing environment: Gymnasium's checker, determinism, and a hand-played episode."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import agents.envs  # noqa: F401  (registers dmsh/QuadMesh-v0)
from agents.envs.mesh_env import MeshEnv
from agents.geometry.quality import scaled_jacobian


def test_check_env():
    check_env(gym.make("dmsh/QuadMesh-v0").unwrapped, skip_render_check=True)


def rollout(seed: int, steps: int = 60):
    env = MeshEnv()
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    trace = [obs]
    for _ in range(steps):
        a = (int(rng.integers(2)), rng.uniform(-1, 1, 2).astype(np.float32))
        obs, r, term, trunc, info = env.step(a)
        trace.append(np.r_[obs, r, float(term)])
        if term or trunc:
            break
    return trace


def test_two_rollouts_with_one_seed_are_identical():
    a, b = rollout(7), rollout(7)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_stitch_then_close_a_rectangle():
    env = MeshEnv()
    rect = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [1, 1], [0, 1.0]])
    obs, info = env.reset(seed=0, options={"loops": [rect]})
    assert info["mask"].tolist() == [True, True] and obs.shape == (19,)
    obs, r, term, trunc, info = env.step((0, np.zeros(2, dtype=np.float32)))
    assert term and info["finished"] and r > env.r_finish
    pts, quads = env.mesh()
    assert len(quads) == 2 and scaled_jacobian(pts, quads).min() == 1.0
    np.testing.assert_array_equal(pts[:6], rect)


def test_creation_places_a_valid_quad_and_keeps_the_count():
    env = MeshEnv()
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    circle = np.c_[np.cos(t), np.sin(t)]
    env.reset(seed=0, options={"loops": [circle], "target_size": 0.4})
    n0 = len(env.front)
    obs, r, term, trunc, info = env.step((1, np.array([0.0, 0.0], dtype=np.float32)))
    assert len(env.front) == n0 and len(env.quads) == 1 and not term
    pts, quads = env.mesh()
    assert scaled_jacobian(pts, quads).min() > 0
    # a zero radius is refused, counted, and leaves the front alone
    front = list(env.front)
    obs, r, term, trunc, info = env.step((1, np.array([-1.0, 0.0], dtype=np.float32)))
    assert env.total_failures == 1 and r == env.invalid_penalty and env.front == front


def test_expert_through_mesh_polygon():
    import pytest

    import dmsh_cad
    from tests.shapes import circle, square

    m = dmsh_cad.mesh_polygon(square(5), method="expert")
    assert m.info["blocks"][0]["method"] == "expert"
    m.validate()
    assert m.quality()["min"] > 0.9  # a square is rows of squares
    np.testing.assert_array_equal(m.points[:20, :2], square(5))
    with pytest.raises(dmsh_cad.MeshingError, match="simply connected"):
        dmsh_cad.mesh_polygon(circle(20, 2.0), [circle(8, 0.5)], method="expert")
    # "auto" does not call the expert: a square is a mapped grid
    assert dmsh_cad.mesh_polygon(square(5)).info["blocks"][0]["method"] == "mapped"


def test_the_fast_step_plays_the_episodes_it_played_before():
    """The environment's speed-ups (the region grown only where a quad is not inside it as it
    is, contains_xy for contains(Point), the three fan rays at once, the front's angles and
    lengths cached, the repair's means in floats) change no decision: six loops played by the
    shipped agent give the quads and step counts pinned before them. Pinned on a CPU without
    AVX-512 (numpy takes other kernels with it: tests/dmsh_cad/test_pinned.py). The pin is the
    shipped agent's: a new agent moves it (2026-12-22, the area-weighted phase-2 actor: steps
    [57, 200, 63, 118, 158, 523] -> [64, 206, 63, 110, 134, 468])."""
    import hashlib

    from tests.dmsh_cad.test_pinned import has_avx512

    if has_avx512():
        pytest.skip("pinned on a CPU without AVX-512")

    from agents.mesher.policy import default_policy, mesh_loops
    from dmsh_cad.io import read_domain
    from tests.shapes import circle, l_shape, radial, square

    policy = default_policy()
    if policy is None:
        pytest.skip("no shipped meshing agent")
    rng = np.random.default_rng(7)
    ang = np.sort(rng.uniform(0, 2 * np.pi, 40))
    root = Path(__file__).resolve().parents[2]
    loops = [circle(24), circle(40, 2.0), square(8), l_shape(6), radial(ang, 1 + 0.3 * np.sin(3 * ang)),
             read_domain(root / "samples/domains/star1.json")[0]]
    res = mesh_loops(loops, policy)
    h = hashlib.sha256(b"".join(np.ascontiguousarray(q, dtype=np.int64).tobytes() for _, q, _ in res)).hexdigest()[:16]
    assert [r["steps"] for _, _, r in res] == [64, 206, 63, 110, 134, 468]
    assert all(r["finished"] for _, _, r in res)
    assert h == "f22e9e17b7c11351"
