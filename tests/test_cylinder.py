"""Cylinders: Eqs. 20-22 against finite differences and the tangency of the limb planes."""

import numpy as np
import pytest

from helpers import assert_interaction_matches_fd, assert_measured_interaction_matches_fd, random_pose
from vservo_sim.features import DegenerateGeometryError
from vservo_sim.features.cylinder import Cylinder, cylinder_interaction
from vservo_sim.features.line import Line
from vservo_sim.geometry import pose


def camera_axis(cyl: Cylinder, cMo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The axis point nearest the optical centre and the axis direction, in the camera frame."""
    P, u = cMo[:3, :3] @ cyl.point + cMo[:3, 3], cMo[:3, :3] @ cyl.direction
    return P - (P @ u) * u, u


def random_cylinder_and_pose(rng: np.random.Generator) -> tuple[Cylinder, np.ndarray]:
    """A cylinder near the object origin and a pose that sees it from well outside (|x0| > 1.5 r)."""
    while True:
        cyl = Cylinder(rng.uniform(-0.3, 0.3, size=3), rng.normal(size=3), rng.uniform(0.02, 0.3))
        cMo = random_pose(rng)
        x0, _ = camera_axis(cyl, cMo)
        if np.linalg.norm(x0) > 1.5 * cyl.radius:
            return cyl, cMo


def limb_normals(s: np.ndarray) -> list[np.ndarray]:
    """Unit normals of the two interpretation planes (cos theta, sin theta, -rho) (Eq. 8)."""
    normals = [np.array([np.cos(s[i + 1]), np.sin(s[i + 1]), -s[i]]) for i in (0, 2)]
    return [n / np.linalg.norm(n) for n in normals]


def test_cylinder_interaction_matches_finite_differences_at_200_random_poses():
    """Eq. 22 (rows rho1, theta1, rho2, theta2) is the derivative of the limb lines of Eq. 21."""
    rng = np.random.default_rng(30)
    for _ in range(200):
        assert_interaction_matches_fd(*random_cylinder_and_pose(rng))


def test_limb_planes_are_parallel_to_the_axis_at_distance_r():
    """Each limb's plane through the optical centre contains the axis direction and lies r from the axis."""
    rng = np.random.default_rng(31)
    for _ in range(50):
        cyl, cMo = random_cylinder_and_pose(rng)
        x0, u = camera_axis(cyl, cMo)
        for n in limb_normals(cyl.project(cMo)):
            assert abs(n @ u) < 1e-12
            assert abs(n @ x0) == pytest.approx(cyl.radius, rel=1e-12)


def test_cylinder_lies_on_one_side_of_each_limb_line():
    """All visible surface points project on one side of D1 and on one side of D2: the limbs bound the image."""
    rng = np.random.default_rng(32)
    for _ in range(20):
        cyl, cMo = random_cylinder_and_pose(rng)
        x0, u = camera_axis(cyl, cMo)
        e1 = np.cross(u, rng.normal(size=3))
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        t, phi = (g.reshape(-1, 1) for g in np.meshgrid(np.linspace(-2.0, 2.0, 21), np.linspace(0.0, 2 * np.pi, 72)))
        pts = x0 + t * u + cyl.radius * (np.cos(phi) * e1 + np.sin(phi) * e2)
        pts = pts[pts[:, 2] > 0.05]
        X, Y = pts[:, 0] / pts[:, 2], pts[:, 1] / pts[:, 2]
        s = cyl.project(cMo)
        for i in (0, 2):
            g = X * np.cos(s[i + 1]) + Y * np.sin(s[i + 1]) - s[i]
            assert (g >= -1e-9).all() or (g <= 1e-9).all()


def test_the_two_limbs_are_distinct_lines():
    """D1 and D2 are two different tangent planes (normals not parallel)."""
    cyl = Cylinder([0.0, 0.0, 0.0], [1.0, 0.3, 0.2], 0.1)
    n1, n2 = limb_normals(cyl.project(pose([0.1, 0.0, 1.2], [0.1, 0.2, 0.0])))
    assert np.linalg.norm(np.cross(n1, n2)) > 1e-3


def test_each_limb_is_the_image_of_its_tangent_generator():
    """The generator where a limb plane touches the cylinder, as a Line, has that limb's s and L rows."""
    rng = np.random.default_rng(33)
    for _ in range(20):
        cyl, cMo = random_cylinder_and_pose(rng)
        x0, u = camera_axis(cyl, cMo)
        s, L = cyl.project(cMo), cyl.interaction(cMo)
        for k, n in zip((0, 2), limb_normals(s)):
            touch = x0 - (n @ x0) * n
            assert np.linalg.norm(touch - x0) == pytest.approx(cyl.radius)
            gen = Line(touch, u)
            if gen.error(gen.project(np.eye(4)), s[k : k + 2])[1] != pytest.approx(0.0, abs=1e-9):
                gen = Line(touch, -u)  # the same line, oriented like the limb
            np.testing.assert_allclose(gen.error(gen.project(np.eye(4)), s[k : k + 2]), 0.0, atol=1e-9)
            np.testing.assert_allclose(gen.interaction(np.eye(4)), L[k : k + 2], atol=1e-9)


def test_interaction_from_measured_limbs_and_axis_is_the_feature_velocity():
    """L from the measured limb lines, the axis point x0 and r (Eq. 22), through the method or
    cylinder_interaction, gives s_dot = L T_S (finite differences)."""
    cyl, cMo = Cylinder([0.1, 0.0, 0.0], [0.2, 1.0, 0.1], 0.08), pose([0.0, 0.1, 1.4], [0.1, -0.2, 0.1])
    s, t = cyl.project(cMo), cyl.terms(cMo)
    assert_measured_interaction_matches_fd(cyl, cMo)
    assert_measured_interaction_matches_fd(cyl, cMo, L=cylinder_interaction(s, t["x0"], t["radius"]))


def test_terms_x0_is_the_axis_point_nearest_the_optical_centre():
    """terms x0 is on the axis and orthogonal to it (Eq. 20: a x0 + b y0 + c z0 = 0)."""
    cyl, cMo = Cylinder([0.1, 0.0, 0.0], [0.2, 1.0, 0.1], 0.08), pose([0.0, 0.1, 1.4], [0.1, -0.2, 0.1])
    x0_expected, _ = camera_axis(cyl, cMo)
    np.testing.assert_allclose(cyl.terms(cMo)["x0"], x0_expected, atol=1e-15)


def test_reversing_the_axis_direction_swaps_the_limbs():
    """Cylinder(P, -u, r) sees D2 as its D1 and D1 as its D2."""
    cMo = pose([0.0, 0.1, 1.5], [0.2, 0.1, -0.3])
    s = Cylinder([0.1, 0.0, 0.2], [1.0, 2.0, 0.5], 0.1).project(cMo)
    s_r = Cylinder([0.1, 0.0, 0.2], [-1.0, -2.0, -0.5], 0.1).project(cMo)
    np.testing.assert_allclose(s_r, [*s[2:], *s[:2]], atol=1e-12)


@pytest.mark.parametrize("distance", [0.05, 0.1])
def test_camera_inside_or_on_the_cylinder_is_rejected(distance):
    """An optical centre within r of the axis has no limb lines (A^2 <= 0 in Eq. 21)."""
    cyl = Cylinder([distance, 0.0, 0.0], [0.0, 1.0, 0.0], 0.1)
    with pytest.raises(DegenerateGeometryError, match="inside or on the cylinder"):
        cyl.project(np.eye(4))


def test_axis_through_the_optical_centre_is_rejected():
    """An axis meeting the optical centre has no limb lines."""
    with pytest.raises(DegenerateGeometryError, match="axis passes through the optical centre"):
        Cylinder([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], 0.1).project(np.eye(4))


def test_cylinder_behind_the_camera_is_rejected():
    """A cylinder parallel to the image plane at z < 0 is not seen."""
    with pytest.raises(DegenerateGeometryError, match="behind the camera"):
        Cylinder([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], 0.1).project(np.eye(4))


def test_interaction_with_camera_inside_is_rejected():
    """cylinder_interaction refuses |x0| <= r."""
    with pytest.raises(DegenerateGeometryError, match="inside or on the cylinder"):
        cylinder_interaction([0.1, 0.0, 0.1, np.pi], [0.0, 0.0, 0.05], 0.1)


@pytest.mark.parametrize("radius", [0.0, -0.1, np.inf])
def test_nonpositive_radius_is_rejected(radius):
    """A cylinder needs a positive finite radius."""
    with pytest.raises(DegenerateGeometryError, match="radius"):
        Cylinder([0.0, 0.0, 1.0], [0.0, 1.0, 0.0], radius)


def test_zero_axis_direction_is_rejected():
    """A cylinder needs an axis direction."""
    with pytest.raises(DegenerateGeometryError, match="direction"):
        Cylinder([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], 0.1)
