"""Straight lines: Eqs. 7-9 against the finite-difference derivative and the projected 3D line."""

import numpy as np
import pytest

from helpers import assert_interaction_matches_fd, assert_measured_interaction_matches_fd, random_pose
from vservo_sim.features import DegenerateGeometryError, numerical_interaction, wrap_angle
from vservo_sim.features.line import Line, line_from_normal, line_interaction, line_lambdas
from vservo_sim.geometry import move_camera, pose


def random_line(rng: np.random.Generator) -> Line:
    return Line(rng.uniform(-0.3, 0.3, size=3), rng.normal(size=3))


def camera_line(line: Line, cMo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A point and the direction of the line in the camera frame."""
    return cMo[:3, :3] @ line.point + cMo[:3, 3], cMo[:3, :3] @ line.direction


def test_line_interaction_matches_finite_differences_at_200_random_poses():
    """Eq. 9 (rows rho, theta) is the derivative of Eq. 8's (rho, theta) under camera motion."""
    rng = np.random.default_rng(10)
    for _ in range(200):
        assert_interaction_matches_fd(random_line(rng), random_pose(rng))


def test_points_of_the_3d_line_project_onto_its_image_line():
    """Every visible point of the line satisfies X cos(theta) + Y sin(theta) = rho (Eq. 8)."""
    rng = np.random.default_rng(11)
    for _ in range(50):
        line, cMo = random_line(rng), random_pose(rng)
        rho, theta = line.project(cMo)
        P, u = camera_line(line, cMo)
        pts = P + np.linspace(-2.0, 2.0, 41)[:, None] * u
        pts = pts[pts[:, 2] > 0.05]
        X, Y = pts[:, 0] / pts[:, 2], pts[:, 1] / pts[:, 2]
        np.testing.assert_allclose(X * np.cos(theta) + Y * np.sin(theta) - rho, 0.0, atol=1e-9)


def test_interaction_from_measured_features_and_lambdas_is_the_feature_velocity():
    """L from the measured (rho, theta) and the lambdas (Eq. 9) gives s_dot = L T_S (finite differences)."""
    assert_measured_interaction_matches_fd(
        Line([0.1, -0.2, 0.3], [1.0, 0.5, -0.2]), pose([0.1, 0.0, 1.5], [0.1, 0.2, 0.0])
    )


def test_lambdas_do_not_depend_on_the_choice_of_second_plane():
    """Any plane containing the line and missing the optical centre gives the same lambdas (Eq. 9)."""
    rng = np.random.default_rng(12)
    for _ in range(20):
        line, cMo = random_line(rng), random_pose(rng)
        s = line.project(cMo)
        expected = line.terms(cMo)
        P, u = camera_line(line, cMo)
        for _ in range(5):
            m = np.cross(u, rng.normal(size=3))  # a normal perpendicular to the line: the plane contains it
            m *= rng.uniform(0.2, 5.0) * rng.choice([-1.0, 1.0]) / np.linalg.norm(m)
            lambda_rho, lambda_theta = line_lambdas(s, [*m, -m @ P])
            np.testing.assert_allclose([lambda_rho, lambda_theta], [expected["lambda_rho"], expected["lambda_theta"]])


def test_second_plane_contains_the_line_and_misses_the_optical_centre():
    """The code's plane 2 holds every point of the line and has d2 != 0 (Eq. 7)."""
    line, cMo = Line([0.2, 0.1, 0.0], [0.3, -1.0, 0.4]), pose([0.0, 0.1, 2.0], [0.2, -0.1, 0.3])
    a2, b2, c2, d2 = line.second_plane(cMo)
    P, u = camera_line(line, cMo)
    for t in (-1.0, 0.0, 2.0):
        assert abs(np.dot([a2, b2, c2], P + t * u) + d2) < 1e-12
    assert abs(d2) > 1e-3


def test_lambda_rho_is_minus_inverse_depth_for_a_line_parallel_to_the_image_plane():
    """With plane 2 = {z = Z}, Eq. 9 gives lambda_rho = -1/Z and lambda_theta = 0."""
    Z = 1.7
    line = Line([0.2, -0.1, Z], [0.6, 0.8, 0.0])
    terms = line.terms(np.eye(4))
    np.testing.assert_allclose([terms["lambda_rho"], terms["lambda_theta"]], [-1.0 / Z, 0.0], atol=1e-12)


def test_interpretation_plane_normal_is_point_cross_direction():
    """Plane 1 of Eq. 7 is n = P x u in the camera frame, and (cos, sin, -rho) is n scaled positively (Eq. 8)."""
    line, cMo = Line([0.1, 0.2, 0.0], [1.0, -0.3, 0.5]), pose([0.1, -0.1, 1.2], [0.0, 0.3, 0.1])
    P, u = camera_line(line, cMo)
    n = line.interpretation_plane(cMo)
    np.testing.assert_allclose(n, np.cross(P, u), atol=1e-15)
    rho, theta = line.project(cMo)
    np.testing.assert_allclose([np.cos(theta), np.sin(theta), -rho], n / np.hypot(n[0], n[1]))


def test_reversing_the_direction_gives_the_same_image_line_with_opposite_sign():
    """Line(P, -u) has (rho, theta) = (-rho, theta + pi) of Line(P, u)."""
    cMo = pose([0.0, 0.1, 1.5], [0.2, 0.1, -0.3])
    rho, theta = Line([0.1, 0.0, 0.2], [1.0, 2.0, 0.5]).project(cMo)
    rho_r, theta_r = Line([0.1, 0.0, 0.2], [-1.0, -2.0, -0.5]).project(cMo)
    assert rho_r == pytest.approx(-rho)
    assert wrap_angle(theta_r - theta - np.pi) == pytest.approx(0.0, abs=1e-12)


def test_theta_lies_in_minus_pi_excluded_to_pi():
    """theta = atan2 of the normal, with -pi mapped to +pi."""
    assert line_from_normal(-1.0, -0.0, 0.5)[1] == np.pi
    rng = np.random.default_rng(13)
    thetas = [random_line(rng).project(random_pose(rng))[1] for _ in range(200)]
    assert all(-np.pi < t <= np.pi for t in thetas)


def test_features_follow_a_camera_path_continuously():
    """Along a camera path, each small step changes (rho, theta) by L T_S dt (wrapped), never by a jump."""
    line, cMo = Line([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]), pose([0.0, 0.0, 1.5])
    T_S, dt = np.array([0.3, 0.1, 0.0, 0.2, -0.1, 2.0]), 1e-3
    s = line.project(cMo)
    for _ in range(3000):  # theta goes several times around (-pi, pi]
        L = line.interaction(cMo)
        cMo = move_camera(cMo, T_S, dt)
        s_next = line.project(cMo)
        np.testing.assert_allclose(line.error(s_next, s), L @ T_S * dt, atol=1e-5)
        s = s_next


def test_interaction_is_the_numerical_derivative_at_a_fixed_pose():
    """line_interaction with the lambdas of terms() equals numerical_interaction (explicit call, no helper)."""
    line, cMo = Line([0.3, -0.1, 0.1], [0.2, 0.4, 1.0]), pose([0.0, 0.0, 2.0], [0.3, 0.0, 0.0])
    t = line.terms(cMo)
    L = line_interaction(line.project(cMo), t["lambda_rho"], t["lambda_theta"])
    np.testing.assert_allclose(L, numerical_interaction(line, cMo), atol=1e-7)


def test_line_through_the_optical_centre_is_rejected():
    """A line through the optical centre images to a point: DegenerateGeometryError."""
    with pytest.raises(DegenerateGeometryError, match="optical centre"):
        Line([0.1, 0.2, 1.0], [0.1, 0.2, 1.0]).project(pose([0.0, 0.0, 0.0]))


def test_line_in_the_focal_plane_is_rejected():
    """A line in the plane z = 0 has its image at infinity: DegenerateGeometryError."""
    with pytest.raises(DegenerateGeometryError, match="focal plane"):
        Line([0.5, 0.0, 0.0], [0.0, 1.0, 0.0]).project(np.eye(4))


def test_line_parallel_to_the_image_plane_behind_the_camera_is_rejected():
    """A line parallel to the image plane at z < 0 is not seen: DegenerateGeometryError."""
    with pytest.raises(DegenerateGeometryError, match="behind the camera"):
        Line([0.5, 0.0, -1.0], [0.0, 1.0, 0.0]).project(np.eye(4))


def test_zero_direction_is_rejected():
    """A line needs a direction: DegenerateGeometryError."""
    with pytest.raises(DegenerateGeometryError, match="direction"):
        Line([0.0, 0.0, 1.0], [0.0, 0.0, 0.0])


def test_second_plane_through_the_optical_centre_is_rejected():
    """line_lambdas refuses d2 = 0 (Eq. 7 requires d2 != 0)."""
    with pytest.raises(DegenerateGeometryError, match="d2"):
        line_lambdas([0.1, 0.2], [1.0, 0.0, 0.0, 0.0])
