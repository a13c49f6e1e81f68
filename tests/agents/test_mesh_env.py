"""The meshing environment: Gymnasium's checker, determinism, and a hand-played episode."""

import gymnasium as gym
import numpy as np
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
