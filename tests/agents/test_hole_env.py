"""The hole-decomposition environment: Gymnasium's checker, episodes the geometric chooser plays
(against the decomposition stage itself), the views, the reward terms, invalid actions and
determinism."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import shapely
from gymnasium.utils.env_checker import check_env

import agents.envs  # noqa: F401  (registers dmsh/HoleCut-v0)
from agents.dump_blocks import dump_blocks
from agents.envs.hole_env import REWARD_WEIGHTS, TERMS, HoleEnv, angles_to_action, render_views
from agents.hole.domains import HoledDomain, generated_domains, holed_domain
from dmsh_cad.decompose import decompose

ROOT = Path(__file__).resolve().parents[2]


def circle(x, y, r, n=48):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.c_[x + r * np.cos(t), y + r * np.sin(t)]


def plate() -> HoledDomain:
    """A 10 x 6 plate with four bolt holes near its corners and a bore in the middle."""
    holes = [
        circle(1.5, 1.5, 0.6),
        circle(8.5, 1.5, 0.6),
        circle(1.5, 4.5, 0.6),
        circle(8.5, 4.5, 0.6),
        circle(5.0, 3.0, 1.3),
    ]
    return holed_domain([(0, 0), (10, 0), (10, 6), (0, 6)], holes, 0.3, "plate")


DOMAINS = {"plate": plate(), **{f"generated{k}": d for k, d in enumerate(generated_domains(1, 3))}}


def test_check_env():
    check_env(gym.make("dmsh/HoleCut-v0").unwrapped, skip_render_check=True)


def play_expert(env: HoleEnv, domain: HoledDomain):
    env.reset(options={"domain": domain})
    rewards, infos = [], []
    while True:
        obs, r, term, trunc, info = env.step(env.expert_action())
        assert env.observation_space.contains(obs)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            return rewards, infos, term, trunc


@pytest.mark.parametrize("name", list(DOMAINS))
def test_expert_episode_leaves_even_simply_connected_blocks(name):
    domain = DOMAINS[name]
    assert domain.n_holes >= 1
    env = HoleEnv()
    env.reset(options={"domain": domain})
    chosen = env.expert_cut()
    rewards, infos, term, trunc = play_expert(env, domain)
    assert term and not trunc
    assert infos[0]["theta"] == chosen.theta  # the float32 action replays the chooser's angles
    assert infos[-1]["success"] and infos[-1]["holes_left"] == 0
    assert len(infos) == domain.n_holes  # one valid cut per hole, no retries
    assert all(info["valid"] for info in infos)
    # one cutting implementation: the episode makes the decomposition stage's cuts
    ref = decompose(domain.points, list(domain.loops), domain.size, reflex=False)
    assert env.cuts == list(ref.cuts)
    # parity by the interval program: every block even, the given nodes kept
    xy, regions, ids = env.final_blocks()
    np.testing.assert_array_equal(xy[: len(domain.points)], domain.points)
    assert len(regions) == len(env.blocks) == domain.n_holes + 1
    area = 0.0
    for (pts, loops), gid in zip(regions, ids):
        assert len(loops) == 1
        assert len(loops[0]) % 2 == 0 and len(loops[0]) >= 4
        poly = shapely.Polygon(pts[loops[0]])
        assert poly.is_valid and poly.exterior.is_ccw
        np.testing.assert_array_equal(pts, xy[gid])
        area += poly.area
    assert area == pytest.approx(domain.polygon().area, rel=1e-9)
    for r, info in zip(rewards, infos):
        assert np.isfinite(r)
        assert set(info["terms"]) == set(TERMS)
        assert all(np.isfinite(v) for v in info["terms"].values())
        assert sum(info["terms"].values()) == pytest.approx(r)
        assert info["terms"]["invalid"] == 0 and info["terms"]["giveup"] == 0
        assert len(info["new_blocks"]) == 2
        for q in info["new_blocks"]:
            assert 0 < q["convexity"] <= 1 and 0 < q["aspect"] <= 1 and -1 <= q["angle"] <= 1


def test_rays_closer_than_15_degrees_are_penalised():
    env = HoleEnv()
    env.reset(options={"domain": plate()})
    good = env.expert_action()
    _, r_good, *_, info_good = env.step(good)
    assert info_good["valid"]
    assert info_good["terms"]["separation"] > -0.01  # the chooser's rays are far apart
    env.reset(options={"domain": plate()})
    theta = float(np.pi * good[0])
    _, r_close, *_, info_close = env.step(angles_to_action([theta, theta + np.deg2rad(4.0)]))
    assert info_close["terms"]["separation"] < -0.95 * REWARD_WEIGHTS["separation"]
    assert r_close < r_good - REWARD_WEIGHTS["separation"]


def test_invalid_action_keeps_the_state_then_gives_the_hole_up():
    env = HoleEnv(max_failures=3)
    obs0, info0 = env.reset(options={"domain": plate()})
    target = info0["target"]
    assert target == (0, 5)  # the bore, the largest hole
    same = np.zeros(2, dtype=np.float32)  # two rays along one line: no admissible cut
    for k in range(3):
        obs, r, term, trunc, info = env.step(same)
        assert info["valid"] is False and info["reason"]
        assert info["terms"]["invalid"] == env.invalid_penalty
        assert r <= env.invalid_penalty - 0.99 * REWARD_WEIGHTS["separation"]
        assert not term and not trunc
        assert env.cuts == [] and len(env.blocks) == 1
        if k < 2:
            np.testing.assert_array_equal(obs, obs0)
            assert info["target"] == target and info["terms"]["giveup"] == 0
    assert info["terms"]["giveup"] == env.giveup_penalty
    assert info["target"] not in (None, target)  # on to the next hole
    # the chooser still cuts the rest; the bore is tried again once its block is cut
    while True:
        obs, r, term, trunc, info = env.step(env.expert_action())
        if term or trunc:
            break
    assert term and info["success"]


def test_step_limit_truncates():
    env = HoleEnv(max_steps=2)
    env.reset(options={"domain": plate()})
    same = np.zeros(2, dtype=np.float32)
    assert env.step(same)[3] is False
    _, _, term, trunc, _ = env.step(same)
    assert trunc and not term


def test_views_are_the_block_at_two_zooms():
    # a 10 x 10 square with a 1 x 1 hole in the middle: the local view spans 2 x 2 around the
    # hole's centre, so the hole is its middle quarter
    pts = np.array(
        [(0, 0), (10, 0), (10, 10), (0, 10), (4.5, 4.5), (4.5, 5.5), (5.5, 5.5), (5.5, 4.5)],
        dtype=float,
    )
    obs = render_views(pts, [np.arange(4), np.arange(4, 8)], (5.0, 5.0), size=64, zoom=5.0)
    assert obs.shape == (2, 64, 64) and obs.dtype == np.uint8 and set(np.unique(obs)) <= {0, 1}
    cross = np.zeros((64, 64), bool)
    cross[32, 24:41] = cross[24:41, 32] = True
    local = obs[1][~cross]
    assert (1 - local).mean() == pytest.approx(0.25, abs=0.03)
    assert obs[1][32, 32] == 1  # the crosshair shows in the void
    glob = obs[0].astype(float)
    assert glob.mean() == pytest.approx(62**2 * 0.99 / 64**2, abs=0.02)
    assert obs[0][0].sum() == 0 and obs[0][:, -1].sum() == 0  # the one-pixel margin


def rollout(seed: int, steps: int = 25):
    env = HoleEnv()
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    trace = [obs.ravel().astype(float)]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        trace.append(np.r_[obs.ravel(), r, float(term), float(trunc)])
        if term or trunc:
            break
    return trace, list(env.cuts), env.domain.points


def test_two_rollouts_with_one_seed_are_identical():
    (a, cuts_a, pts_a), (b, cuts_b, pts_b) = rollout(5), rollout(5)
    np.testing.assert_array_equal(pts_a, pts_b)
    assert cuts_a == cuts_b and len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    _, _, pts_c = rollout(6)
    assert pts_c.shape != pts_a.shape or not np.array_equal(pts_c, pts_a)


def test_a_domain_without_holes_is_refused():
    square = holed_domain([(0, 0), (1, 0), (1, 1), (0, 1)], [], 0.25)
    with pytest.raises(ValueError, match="no hole"):
        HoleEnv().reset(options={"domain": square})


@pytest.mark.occ
def test_expert_replays_the_decomposition_stage_on_a_cad_face():
    # a thin plate with 34 holes in scaled UV: rays from the poles run along the axes through
    # nodes and midpoints, where a ray that is off by a float32 rounding snaps elsewhere
    pytest.importorskip("OCP")
    domains, _, _ = dump_blocks(
        ROOT / "samples" / "step" / "nist_ftc09_thinplate.stp", holed_only=True
    )
    d = max(domains, key=lambda d: d.n_holes)
    env = HoleEnv()
    _, infos, term, trunc = play_expert(env, d)
    assert term and not trunc
    ref = decompose(d.points, list(d.loops), d.size, reflex=False)
    assert env.cuts == list(ref.cuts) and len(ref.cuts) >= 10
    assert infos[-1]["holes_left"] == sum(len(b) - 1 for b in ref.blocks)
    xy, regions, _ = env.final_blocks()
    assert all(sum(len(lp) for lp in loops) % 2 == 0 for _, loops in regions)
