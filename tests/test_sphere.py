"""Spheres (paper §2.2.5, Eqs. 16-19): full moments and the reduced (Xc, Yc, mu) of §3.2.6."""

import numpy as np
import pytest

from helpers import assert_interaction_matches_fd, assert_measured_interaction_matches_fd, random_pose
from vservo_sim.features.base import DegenerateGeometryError, to_camera
from vservo_sim.features.ellipse import conic_moments
from vservo_sim.features.feature_set import FeatureSet
from vservo_sim.features.sphere import Sphere, sphere_moments
from vservo_sim.geometry import pose


def random_sphere(rng: np.random.Generator, reduced: bool = False) -> Sphere:
    """A sphere near the object origin, radius 3 to 30 cm."""
    return Sphere(rng.uniform(-0.2, 0.2, size=3), rng.uniform(0.03, 0.3), reduced=reduced)


def tangent_rays(x0: np.ndarray, r: float, n: int = 16) -> np.ndarray:
    """n unit rays from the optical centre tangent to the sphere (centre x0, radius r), n x 3."""
    u = x0 / np.linalg.norm(x0)
    e1 = np.cross(u, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    sin_b = r / np.linalg.norm(x0)
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    w = np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2
    return np.sqrt(1.0 - sin_b**2) * u + sin_b * w


def ellipse_residual(s: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(X - Xc)^T mu^-1 (X - Xc) - 1 for image points X (n x 2): zero on the ellipse of moments s."""
    mu = np.array([[s[2], s[3]], [s[3], s[4]]])
    d = X - s[:2]
    return np.einsum("ni,ij,nj->n", d, np.linalg.inv(mu), d) - 1.0


@pytest.mark.parametrize("reduced", [False, True], ids=["moments", "reduced"])
def test_sphere_interaction_matches_finite_differences_at_200_random_poses(reduced):
    """Eq. 15 with the limb plane of Eq. 18 is the derivative of the sphere's image features."""
    rng = np.random.default_rng(10 + reduced)
    for _ in range(200):
        assert_interaction_matches_fd(random_sphere(rng, reduced), random_pose(rng))


def test_rays_tangent_to_the_sphere_hit_its_outline():
    """The image of every ray from the optical centre tangent to the sphere lies on the projected ellipse."""
    rng = np.random.default_rng(12)
    for _ in range(50):
        sphere, cMo = random_sphere(rng), random_pose(rng)
        rays = tangent_rays(to_camera(cMo, sphere.center), sphere.radius)
        residual = ellipse_residual(sphere.project(cMo), rays[:, :2] / rays[:, 2:])
        np.testing.assert_allclose(residual, 0.0, atol=1e-9)


def test_limb_points_lie_on_the_plane_of_eq18():
    """The tangent (limb) points satisfy 1/z = aX + bY + c with terms() = Eq. 18's (a, b, c)."""
    rng = np.random.default_rng(13)
    sphere, cMo = random_sphere(rng), random_pose(rng)
    x0 = to_camera(cMo, sphere.center)
    limb = tangent_rays(x0, sphere.radius) * np.sqrt(x0 @ x0 - sphere.radius**2)
    t = sphere.terms(cMo)
    X, Y = limb[:, 0] / limb[:, 2], limb[:, 1] / limb[:, 2]
    np.testing.assert_allclose(1.0 / limb[:, 2], t["a"] * X + t["b"] * Y + t["c"], rtol=1e-12)


def test_closed_form_projection_equals_the_moments_of_the_eq17_conic():
    """project() equals the moments of Eq. 17's conic K0..K5 (through Eqs. 11-14)."""
    rng = np.random.default_rng(14)
    for _ in range(20):
        sphere, cMo = random_sphere(rng), random_pose(rng)
        x, y, z = to_camera(cMo, sphere.center)
        r2 = sphere.radius**2
        K = (r2 - y * y - z * z, r2 - x * x - z * z, x * y, x * z, y * z, r2 - x * x - y * y)
        np.testing.assert_allclose(sphere.project(cMo), conic_moments(*K), rtol=1e-9, atol=1e-14)


def test_centred_sphere_image_radius_squared_is_r2_over_z2_minus_r2():
    """A sphere on the optical axis at depth z images as a circle with mu20 = mu02 = r^2/(z^2 - r^2)."""
    s = Sphere([0.0, 0.0, 0.0], 0.3).project(pose([0.0, 0.0, 1.5]))
    mu = 0.09 / (2.25 - 0.09)
    np.testing.assert_allclose(s, [0.0, 0.0, mu, 0.0, mu], atol=1e-15)


def test_reduced_features_are_centre_and_mean_of_mu20_mu02():
    """Sphere(..., reduced=True) gives (Xc, Yc, (mu20 + mu02)/2) and the mean of the mu20, mu02 rows of L."""
    rng = np.random.default_rng(15)
    center, radius, cMo = rng.uniform(-0.2, 0.2, 3), 0.2, random_pose(rng)
    full, reduced = Sphere(center, radius), Sphere(center, radius, reduced=True)
    s, L = full.project(cMo), full.interaction(cMo)
    assert reduced.labels == ("Xc", "Yc", "mu") and reduced.size == 3
    np.testing.assert_allclose(reduced.project(cMo), [s[0], s[1], 0.5 * (s[2] + s[4])], rtol=1e-12)
    np.testing.assert_allclose(reduced.interaction(cMo), np.vstack([L[:2], 0.5 * (L[2] + L[4])]), rtol=1e-10)


def test_full_moments_are_recovered_from_reduced_features():
    """sphere_moments(Xc, Yc, mu) gives back the five moments of the sphere's image."""
    rng = np.random.default_rng(16)
    for _ in range(20):
        center, radius, cMo = rng.uniform(-0.2, 0.2, 3), rng.uniform(0.03, 0.3), random_pose(rng)
        reduced = Sphere(center, radius, reduced=True).project(cMo)
        np.testing.assert_allclose(sphere_moments(*reduced), Sphere(center, radius).project(cMo), rtol=1e-10)


@pytest.mark.parametrize("reduced", [False, True], ids=["moments", "reduced"])
def test_sphere_interaction_from_measured_features_is_the_feature_velocity(reduced):
    """L from the measured (or reduced) moments and the limb plane gives s_dot = L T_S (finite differences)."""
    rng = np.random.default_rng(17)
    for _ in range(5):
        assert_measured_interaction_matches_fd(random_sphere(rng, reduced), random_pose(rng))


def test_reduced_sphere_stacks_with_three_components():
    """A reduced sphere in a FeatureSet contributes 3 labels and 3 rows of L."""
    fs = FeatureSet([Sphere([0.0, 0.0, 0.0], 0.1, reduced=True)])
    assert fs.labels == ["sphere0.Xc", "sphere0.Yc", "sphere0.mu"]
    assert fs.interaction(pose([0.0, 0.0, 1.0])).shape == (3, 6)


@pytest.mark.parametrize("z", [0.0, 0.05, 0.1], ids=["centre", "inside", "on"])
def test_camera_inside_or_on_the_sphere_is_rejected(z):
    """The camera inside or on the sphere raises DegenerateGeometryError naming it."""
    sphere = Sphere([0.0, 0.0, 0.0], 0.1)
    with pytest.raises(DegenerateGeometryError, match="inside or on the sphere"):
        sphere.project(pose([0.0, 0.0, z]))
    with pytest.raises(DegenerateGeometryError, match="inside or on the sphere"):
        sphere.terms(pose([0.0, 0.0, z]))


@pytest.mark.parametrize("z", [0.05, 0.0, -1.0], ids=["partly", "half", "behind"])
def test_sphere_partly_or_wholly_behind_the_image_plane_is_rejected(z):
    """A sphere reaching depth <= 0 (z0 <= r) has no elliptic image: DegenerateGeometryError."""
    with pytest.raises(DegenerateGeometryError, match="behind the image plane"):
        Sphere([0.0, 0.0, 0.0], 0.1).project(pose([0.5, 0.0, z]))


@pytest.mark.parametrize("radius", [0.0, -0.1])
def test_sphere_with_non_positive_radius_is_rejected(radius):
    """radius <= 0 raises DegenerateGeometryError naming the radius."""
    with pytest.raises(DegenerateGeometryError, match="radius"):
        Sphere([0.0, 0.0, 0.0], radius)


def test_reduced_features_with_non_positive_mu_are_rejected():
    """interaction_from a reduced s with mu <= 0 raises DegenerateGeometryError: no ellipse."""
    with pytest.raises(DegenerateGeometryError, match="mu"):
        Sphere([0.0, 0.0, 0.0], 0.1, reduced=True).interaction_from(np.zeros(3), a=0.0, b=0.0, c=1.0)
