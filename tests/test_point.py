"""Image points: Eq. 5 against the finite-difference derivative of the projection."""

import numpy as np
import pytest

from helpers import assert_interaction_matches_fd, assert_measured_interaction_matches_fd, random_pose
from vservo_sim.features import DegenerateGeometryError, Point
from vservo_sim.geometry import pose


def test_point_interaction_matches_finite_differences_at_200_random_poses():
    """Eq. 5 (rows L_X, L_Y) is the derivative of (x/z, y/z) under camera motion."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        p = Point(rng.uniform(-0.3, 0.3, size=3))
        assert_interaction_matches_fd(p, random_pose(rng))


def test_point_projects_to_x_over_z():
    """s = (x/z, y/z) (Eq. 4)."""
    s = Point([0.1, -0.2, 0.0]).project(pose([0.0, 0.0, 2.0]))
    np.testing.assert_allclose(s, [0.05, -0.1])


def test_interaction_from_measured_features_is_the_feature_velocity():
    """L from the measured (X, Y) and the depth z (Eq. 5) gives s_dot = L T_S (finite differences)."""
    assert_measured_interaction_matches_fd(Point([0.1, 0.2, 0.3]), pose([0.1, 0.0, 1.5], [0.1, 0.2, 0.0]))


@pytest.mark.parametrize("z", [0.0, -1.0])
def test_point_on_or_behind_image_plane_is_rejected(z):
    """A point with z <= 0 raises DegenerateGeometryError naming the depth."""
    with pytest.raises(DegenerateGeometryError, match="behind the image plane"):
        Point([0.0, 0.0, 0.0]).project(pose([0.0, 0.0, z]))
