"""Circles (paper §2.2.4): the ellipse moments of Eqs. 11-14 and the interaction matrix of Eq. 15."""

import numpy as np
import pytest

from helpers import assert_interaction_matches_fd, assert_measured_interaction_matches_fd, random_pose
from vservo_sim.features.base import DegenerateGeometryError, to_camera
from vservo_sim.features.circle import Circle
from vservo_sim.features.ellipse import ellipse_interaction
from vservo_sim.geometry import pose


def random_circle(rng: np.random.Generator) -> Circle:
    """A circle near the object origin whose normal is within 40 degrees of the object's z axis."""
    tilt = np.deg2rad(rng.uniform(0.0, 40.0))
    phi = rng.uniform(-np.pi, np.pi)
    normal = [np.sin(tilt) * np.cos(phi), np.sin(tilt) * np.sin(phi), np.cos(tilt)]
    return Circle(rng.uniform(-0.2, 0.2, size=3), normal, rng.uniform(0.03, 0.3))


def circle_points(circle: Circle, n: int = 16) -> np.ndarray:
    """n points on the 3D circle, in the object frame (n x 3)."""
    u = np.cross(circle.normal, [1.0, 0.0, 0.0] if abs(circle.normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(circle.normal, u)
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return circle.center + circle.radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)


def ellipse_residual(s: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(X - Xc)^T mu^-1 (X - Xc) - 1 for image points X (n x 2): zero on the ellipse of moments s."""
    mu = np.array([[s[2], s[3]], [s[3], s[4]]])
    d = X - s[:2]
    return np.einsum("ni,ij,nj->n", d, np.linalg.inv(mu), d) - 1.0


def test_circle_interaction_matches_finite_differences_at_200_random_poses():
    """Eq. 15 with the circle's plane (a, b, c) is the derivative of the moments under camera motion."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        assert_interaction_matches_fd(random_circle(rng), random_pose(rng))


def test_circle_interaction_matches_finite_differences_a_tenth_of_a_degree_from_edge_on():
    """Eq. 15 and the projection stay accurate when the line of sight is 0.1 degree off the circle's plane."""
    rng = np.random.default_rng(6)
    for _ in range(20):
        cMo, center = random_pose(rng), rng.uniform(-0.2, 0.2, size=3)
        x0 = to_camera(cMo, center)
        u = x0 / np.linalg.norm(x0)
        e = np.cross(u, rng.normal(size=3))
        e /= np.linalg.norm(e)
        n_cam = np.cos(np.deg2rad(0.1)) * e + np.sin(np.deg2rad(0.1)) * u
        circle = Circle(center, cMo[:3, :3].T @ n_cam, rng.uniform(0.03, 0.1))
        assert_interaction_matches_fd(circle, cMo)


def test_points_of_the_circle_lie_on_the_projected_ellipse():
    """Every projected point x/z of the 3D circle satisfies (X - Xc)^T mu^-1 (X - Xc) = 1."""
    rng = np.random.default_rng(2)
    for _ in range(50):
        circle, cMo = random_circle(rng), random_pose(rng)
        p = np.array([to_camera(cMo, q) for q in circle_points(circle)])
        residual = ellipse_residual(circle.project(cMo), p[:, :2] / p[:, 2:])
        np.testing.assert_allclose(residual, 0.0, atol=1e-9)


def test_circle_plane_terms_give_the_inverse_depth_of_its_points():
    """terms() is the plane of Eq. 13: 1/z = aX + bY + c at every point of the circle."""
    rng = np.random.default_rng(3)
    circle, cMo = random_circle(rng), random_pose(rng)
    t = circle.terms(cMo)
    p = np.array([to_camera(cMo, q) for q in circle_points(circle)])
    X, Y = p[:, 0] / p[:, 2], p[:, 1] / p[:, 2]
    np.testing.assert_allclose(1.0 / p[:, 2], t["a"] * X + t["b"] * Y + t["c"], rtol=1e-12)


def test_eq11_axes_and_orientation_put_into_eq14_give_the_moments():
    """Eq. 11's (E, A^2, B^2) from the K of Eq. 13, put into Eq. 14, give project()'s moments."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        circle, cMo = random_circle(rng), random_pose(rng)
        x0, n = circle.camera_geometry(cMo)
        a, b, c = n / (n @ x0)
        x, y, z = x0
        D = x0 @ x0 - circle.radius**2
        K0, K1 = a * a * D + 1 - 2 * a * x, b * b * D + 1 - 2 * b * y
        K2, K3 = a * b * D - b * x - a * y, a * c * D - c * x - a * z
        K4, K5 = b * c * D - c * y - b * z, c * c * D + 1 - 2 * c * z
        Xc = (K1 * K3 - K2 * K4) / (K2**2 - K0 * K1)
        Yc = (K0 * K4 - K2 * K3) / (K2**2 - K0 * K1)
        root = np.sqrt((K1 - K0) ** 2 + 4 * K2**2)
        E = (K1 - K0 + root) / (2 * K2)
        num = 2 * (K0 * Xc**2 + 2 * K2 * Xc * Yc + K1 * Yc**2 - K5)
        A2, B2 = num / (K0 + K1 + root), num / (K0 + K1 - root)
        eq14 = [(A2 + B2 * E**2) / (1 + E**2), E * (A2 - B2) / (1 + E**2), (A2 * E**2 + B2) / (1 + E**2)]
        np.testing.assert_allclose(circle.project(cMo), [Xc, Yc, *eq14], rtol=1e-9, atol=1e-12)


def test_circle_facing_the_camera_has_moments_r_squared_over_z_squared():
    """A centred circle parallel to the image plane at depth z: mu20 = mu02 = (r/z)^2, mu11 = 0 (Eq. 14)."""
    s = Circle([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.2).project(pose([0.0, 0.0, 2.0]))
    np.testing.assert_allclose(s, [0.0, 0.0, 0.01, 0.0, 0.01], atol=1e-15)


def test_circle_interaction_from_measured_features_is_the_feature_velocity():
    """L from the measured moments and the circle's plane (Eq. 15) gives s_dot = L T_S (finite differences)."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        assert_measured_interaction_matches_fd(random_circle(rng), random_pose(rng))


def test_circle_seen_edge_on_is_rejected():
    """A circle whose plane passes through the optical centre raises DegenerateGeometryError (edge-on)."""
    circle = Circle([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.2)
    with pytest.raises(DegenerateGeometryError, match="edge-on"):
        circle.project(pose([0.0, 0.0, 2.0]))
    with pytest.raises(DegenerateGeometryError, match="edge-on"):
        circle.terms(pose([0.0, 0.0, 2.0]))


@pytest.mark.parametrize("z", [0.1, 0.0, -2.0])
def test_circle_crossing_or_behind_the_image_plane_is_rejected(z):
    """A circle with a point at depth <= 0 has no elliptic image: DegenerateGeometryError."""
    circle = Circle([0.0, 0.0, 0.0], [0.0, 1.0, 1.0], 0.5)
    with pytest.raises(DegenerateGeometryError, match="behind the image plane"):
        circle.project(pose([0.0, 0.3, z]))


@pytest.mark.parametrize("radius", [0.0, -0.1])
def test_circle_with_non_positive_radius_is_rejected(radius):
    """radius <= 0 raises DegenerateGeometryError naming the radius."""
    with pytest.raises(DegenerateGeometryError, match="radius"):
        Circle([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], radius)


def test_circle_with_null_normal_is_rejected():
    """A null normal raises DegenerateGeometryError: the circle has no plane."""
    with pytest.raises(DegenerateGeometryError, match="normal"):
        Circle([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.1)


def test_ellipse_interaction_with_plane_behind_the_camera_is_rejected():
    """Eq. 15 with 1/z_c = a Xc + b Yc + c <= 0 raises DegenerateGeometryError naming the plane."""
    s = np.array([0.1, 0.0, 0.01, 0.0, 0.01])
    with pytest.raises(DegenerateGeometryError, match="plane is not in front"):
        ellipse_interaction(s, a=-1.0, b=0.0, c=0.05)
