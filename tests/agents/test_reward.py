"""Every reward term against a hand computation."""

import numpy as np
import pytest

from agents.envs import reward as R


def test_element_quality():
    assert R.element_quality(np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])) == pytest.approx(1.0)
    # trapezoid: corners 90, 45, 135, 90 -> min sin = 0.7071
    assert R.element_quality(np.array([[0, 0], [2, 0], [1, 1], [0, 1.0]])) == pytest.approx(0.70710678)
    assert R.element_quality(np.array([[0, 0], [0, 1], [1, 1], [1, 0.0]])) == 0.0  # clockwise


def test_narrowness():
    pts = np.array([[0, 0], [1, 0], [-1, 0], [0, 0.6], [5, 5.0]])
    # neighbours 1 and 2 excluded; nearest other is (0, 0.6): rho = 0.6 / (2 * 1.0)
    rho = R.narrowness_ratio(pts, 0, [1, 2], l_local=1.0)
    assert rho == pytest.approx(0.3)
    assert R.phi_narrow(rho) == pytest.approx(0.09)  # 0.3 * 0.3
    assert R.phi_narrow(0.75) == 0.75 and R.phi_narrow(1.0) == 1.0 and R.phi_narrow(3.0) == 1.0
    assert R.phi_narrow(0.5) == 0.5


def test_smoothness_terms():
    # angles pi, pi/2: max deviation pi/2 -> Q_ang 0; pi, 3pi/4 -> 1 - (pi/4)/(pi/2) = 0.5
    assert R.q_ang([np.pi, np.pi / 2]) == pytest.approx(0.0)
    assert R.q_ang([np.pi, 0.75 * np.pi]) == pytest.approx(0.5)
    # lengths 1, 3: mu 2, sigma 1, target 2 -> exp(-(0.5 + 0)) ; target 1 -> exp(-(0.5 + 0.5))
    assert R.q_met([1.0, 3.0], 2.0) == pytest.approx(np.exp(-0.5))
    assert R.q_met([1.0, 3.0], 1.0) == pytest.approx(np.exp(-1.0))
    assert R.phi_smooth([np.pi, 0.75 * np.pi], [1.0, 3.0], 2.0) == pytest.approx(0.6 * 0.5 + 0.4 * np.exp(-0.5))


def test_angle_speed_valence_and_total():
    assert R.phi_angle([np.pi / 4, np.pi]) == pytest.approx(0.5)
    assert R.phi_angle([np.pi, 2.0]) == 1.0
    assert R.speed_penalty(1.0, 0.5, 2.0) == 0.0
    assert R.speed_penalty(0.25, 0.5, 2.0) == pytest.approx(-0.5)
    assert R.speed_penalty(3.0, 0.5, 2.0) == pytest.approx(-0.5)
    assert R.speed_penalty(100.0, 0.5, 2.0) == -1.0
    assert R.valence_penalty([3, 4, 5, 6]) == pytest.approx(-0.2)
    assert R.step_reward(0.9, 0.8, -0.1, -0.1) == pytest.approx(0.5)


def test_priority_score():
    lam = (np.sqrt(5) - 1) / 2
    s = R.priority_score([np.pi / 2, np.pi], [1.0, 2.0], 1.0)
    np.testing.assert_allclose(s, [lam * np.pi / 2, lam * np.pi + (1 - lam) * 1.0])
    s2 = R.priority_score([np.pi / 2, np.pi / 2], [1.0, 1.0], 1.0, original=[True, False])
    assert s2[0] == pytest.approx(0.8 * s2[1])
    assert R.INV_GOLDEN == pytest.approx(0.618034, abs=1e-6)


def test_area_weighted_reward_pays_nothing_for_splitting():
    # the quality part scales with the weight, the penalties do not
    assert R.step_reward(0.9, 0.8, -0.1, -0.1, weight=0.5) == pytest.approx(0.35 - 0.2)
    from agents.envs.mesh_env import MeshEnv
    from agents.mesher.domains import unit_square

    rewards = {}
    for weighted in (False, True):
        env = MeshEnv(area_weighted=weighted)
        env.reset(seed=0, options={"loops": [unit_square(4)], "target_size": 0.25})
        # a creation step at a corner: the new node at the target size along the bisector (a
        # quad of 0.71 times the target area), then at 1.5 times it (1.06 times the area)
        _, r_small, *_ = env.step((1, np.array([0.0, 0.0], dtype=np.float32)))
        env.reset(seed=0, options={"loops": [unit_square(4)], "target_size": 0.25})
        _, r_full, *_ = env.step((1, np.array([0.5, 0.0], dtype=np.float32)))
        rewards[weighted] = (r_small, r_full)
    assert rewards[True][1] == pytest.approx(rewards[False][1])  # a full-size element: as before
    assert rewards[True][0] < rewards[False][0]  # a small one earns less
