"""Segments: Eq. 6 (reconstructed and sign-corrected) against finite differences and the end points."""

import numpy as np
import pytest

from helpers import assert_interaction_matches_fd, assert_measured_interaction_matches_fd, random_pose
from vservo_sim.features import DegenerateGeometryError, Point, point_interaction, wrap_angle
from vservo_sim.features.segment import Segment, segment_interaction
from vservo_sim.geometry import pose


def random_segment(rng: np.random.Generator) -> Segment:
    return Segment(rng.uniform(-0.3, 0.3, size=3), rng.uniform(-0.3, 0.3, size=3))


def end_points(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Image end points from (Xc, Yc, l, alpha): Xc -+ (l/2)(cos alpha, sin alpha)."""
    Xc, Yc, l, alpha = s
    half = 0.5 * l * np.array([np.cos(alpha), np.sin(alpha)])
    return np.array([Xc, Yc]) - half, np.array([Xc, Yc]) + half


def test_segment_interaction_matches_finite_differences_at_200_random_poses():
    """Eq. 6 (corrected; rows Xc, Yc, l, alpha) is the derivative of the segment's image parameters."""
    rng = np.random.default_rng(20)
    for _ in range(200):
        assert_interaction_matches_fd(random_segment(rng), random_pose(rng))


def test_end_points_project_where_point_says():
    """The image end points rebuilt from (Xc, Yc, l, alpha) are Point(p1) and Point(p2)'s projections."""
    rng = np.random.default_rng(21)
    for _ in range(50):
        seg, cMo = random_segment(rng), random_pose(rng)
        X1, X2 = end_points(seg.project(cMo))
        np.testing.assert_allclose(X1, Point(seg.p1).project(cMo), atol=1e-12)
        np.testing.assert_allclose(X2, Point(seg.p2).project(cMo), atol=1e-12)


def test_interaction_equals_the_chain_rule_through_the_end_points():
    """L is d(Xc, Yc, l, alpha)/d(X1, Y1, X2, Y2) times the stacked Eq. 5 of the two end points."""
    rng = np.random.default_rng(22)
    for _ in range(20):
        seg, cMo = random_segment(rng), random_pose(rng)
        s, t = seg.project(cMo), seg.terms(cMo)
        (X1, Y1), (X2, Y2) = end_points(s)
        c, sn, l = np.cos(s[3]), np.sin(s[3]), s[2]
        J = np.array(
            [
                [0.5, 0.0, 0.5, 0.0],
                [0.0, 0.5, 0.0, 0.5],
                [-c, -sn, c, sn],
                [sn / l, -c / l, -sn / l, c / l],
            ]
        )
        L_points = np.vstack([point_interaction(X1, Y1, t["z1"]), point_interaction(X2, Y2, t["z2"])])
        np.testing.assert_allclose(seg.interaction(cMo), J @ L_points, atol=1e-12)


def test_interaction_from_measured_features_and_depths_is_the_feature_velocity():
    """L from the measured (Xc, Yc, l, alpha) and the end depths, through the method or segment_interaction,
    gives s_dot = L T_S (finite differences)."""
    seg, cMo = Segment([0.1, -0.2, 0.3], [-0.2, 0.1, 0.0]), pose([0.1, 0.0, 1.5], [0.1, 0.2, 0.0])
    s, t = seg.project(cMo), seg.terms(cMo)
    assert_measured_interaction_matches_fd(seg, cMo)
    assert_measured_interaction_matches_fd(seg, cMo, L=segment_interaction(s, t["z1"], t["z2"]))


def test_terms_are_the_end_point_depths():
    """terms are z1, z2: the depths of p1, p2 in the camera frame."""
    seg, cMo = Segment([0.1, -0.2, 0.3], [-0.2, 0.1, 0.0]), pose([0.1, 0.0, 1.5], [0.1, 0.2, 0.0])
    t = seg.terms(cMo)
    assert t["z1"] == pytest.approx((cMo @ [*seg.p1, 1.0])[2])
    assert t["z2"] == pytest.approx((cMo @ [*seg.p2, 1.0])[2])


def test_alpha_points_from_end_1_to_end_2():
    """Swapping the ends keeps (Xc, Yc, l) and turns alpha by pi."""
    cMo = pose([0.0, 0.1, 1.5], [0.2, 0.1, -0.3])
    s = Segment([0.1, 0.0, 0.2], [-0.2, 0.3, 0.0]).project(cMo)
    s_r = Segment([-0.2, 0.3, 0.0], [0.1, 0.0, 0.2]).project(cMo)
    np.testing.assert_allclose(s_r[:3], s[:3])
    assert wrap_angle(s_r[3] - s[3] - np.pi) == pytest.approx(0.0, abs=1e-12)


def test_coincident_end_points_are_rejected():
    """A segment needs two distinct 3D end points."""
    with pytest.raises(DegenerateGeometryError, match="coincide"):
        Segment([0.1, 0.2, 0.3], [0.1, 0.2, 0.3])


def test_segment_along_a_projection_ray_is_rejected():
    """A segment on a ray through the optical centre has zero image length."""
    with pytest.raises(DegenerateGeometryError, match="zero image length"):
        Segment([0.1, 0.2, 1.0], [0.2, 0.4, 2.0]).project(np.eye(4))


@pytest.mark.parametrize("z", [0.0, -0.5])
def test_end_on_or_behind_the_image_plane_is_rejected(z):
    """An end with z <= 0 raises DegenerateGeometryError naming the end."""
    with pytest.raises(DegenerateGeometryError, match="end 2 .* behind the image plane"):
        Segment([0.1, 0.2, 1.0], [0.3, 0.0, z]).project(np.eye(4))


def test_interaction_with_a_nonpositive_depth_is_rejected():
    """segment_interaction refuses an end depth z <= 0."""
    with pytest.raises(DegenerateGeometryError, match="end 1"):
        segment_interaction([0.0, 0.0, 0.1, 0.0], -1.0, 1.0)


def test_interaction_with_zero_image_length_is_rejected():
    """segment_interaction refuses l = 0 (alpha's row divides by l)."""
    with pytest.raises(DegenerateGeometryError, match="length"):
        segment_interaction([0.0, 0.0, 0.0, 0.0], 1.0, 1.0)
