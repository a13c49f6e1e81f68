"""The polar observation: shape, invariance, frame orientation."""

import numpy as np
import pytest
import shapely

from agents.envs.state import STATE_DIM, local_frame, observe
from tests.shapes import l_shape, square


def rot(p, t):
    c, s = np.cos(t), np.sin(t)
    return p @ np.array([[c, -s], [s, c]]).T


def test_dimension_is_19():
    assert STATE_DIM == 19
    assert observe(square(4), 1, 0.25, 1.0).shape == (19,)


@pytest.mark.parametrize("i", [0, 3, 9, 13])
def test_rotation_and_translation_invariance(i):
    f = l_shape(4)
    a = observe(f, i, 0.25, 0.7)
    b = observe(rot(f, 0.9) + [3.0, -2.0], i, 0.25, 0.7)
    np.testing.assert_allclose(a, b, atol=1e-5)


def test_frame_points_inward_at_convex_straight_and_reflex_vertices():
    f = l_shape(4)
    region = shapely.Polygon(f)
    for i in range(len(f)):
        x, y = local_frame(f, i, region)
        assert region.contains(shapely.Point(f[i] + 1e-3 * x))
        assert x[0] * y[1] - x[1] * y[0] == pytest.approx(1.0)


def test_square_corner_by_hand():
    # unit square, 4 nodes per side, corner 0 at the origin: bisector along (1, 1)/sqrt 2
    f = square(4)
    obs = observe(f, 0, 0.25, 1.0)
    l_scale = 6 * 0.25
    # left neighbour (0, 0.25) and right neighbour (0.25, 0): r = 0.25 / 1.5, phi = +-45 degrees
    assert obs[0] == pytest.approx(0.25 / l_scale) and obs[1] == pytest.approx(0.25)
    assert obs[6] == pytest.approx(0.25 / l_scale) and obs[7] == pytest.approx(-0.25)
    # middle fan ray along the diagonal hits the far corner at sqrt 2 (capped at L_scale = 1.5)
    assert obs[14] == pytest.approx(np.sqrt(2) / l_scale, rel=1e-6) and obs[15] == pytest.approx(0.0, abs=1e-7)
    assert obs[-1] == 1.0
