"""The exact image of the vision scenes' primitives, written from the geometry (tangent cones and planes,
homographies), not from the paper's formulas, so that a check of them does not depend on the feature classes;
the tests at the bottom check them against elementary cases."""

from __future__ import annotations

import numpy as np

from vservo_sim.geometry import inverse


def to_cam(wMc: np.ndarray, p_w) -> np.ndarray:
    cMw = inverse(wMc)
    return cMw[:3, :3] @ np.asarray(p_w, float) + cMw[:3, 3]


def conic_to_moments(C: np.ndarray) -> np.ndarray:
    """``(Xc, Yc, mu20, mu11, mu02)`` of the conic ``m^T C m = 0``, ``m = (X, Y, 1)``; mu = inverse of
    the ellipse's ``Q`` in ``(X - Xc)^T Q (X - Xc) = 1``."""
    A, b, d = C[:2, :2], C[:2, 2], C[2, 2]
    xc = -np.linalg.solve(A, b)
    k = xc @ A @ xc - d
    mu = k * np.linalg.inv(A)
    return np.array([xc[0], xc[1], mu[0, 0], mu[0, 1], mu[1, 1]])


def sphere_moments(c: np.ndarray, r: float) -> np.ndarray:
    """Exact moments of a sphere's outline (camera-frame centre ``c``): its tangent cone
    ``(m . c)^2 = |m|^2 (|c|^2 - r^2)``."""
    C = np.outer(c, c) - (c @ c - r * r) * np.eye(3)
    return conic_to_moments(C)


def circle_moments(centre: np.ndarray, normal: np.ndarray, R: float) -> np.ndarray:
    """Exact moments of the image of a 3D circle (camera frame), through the plane-to-image homography."""
    nrm = np.asarray(normal, float) / np.linalg.norm(normal)
    e1 = np.cross(nrm, [1.0, 0.0, 0.0] if abs(nrm[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(nrm, e1)
    H = np.column_stack([e1, e2, centre])
    Hi = np.linalg.inv(H)
    C = Hi.T @ np.diag([1.0, 1.0, -R * R]) @ Hi
    return conic_to_moments(C)


def cylinder_lines(P: np.ndarray, u: np.ndarray, r: float) -> np.ndarray:
    """Exact limbs ``(rho1, theta1, rho2, theta2)`` of a cylinder (axis through ``P``, direction ``u``,
    camera frame): the image lines of the two tangent planes through the optical centre."""
    u = np.asarray(u, float) / np.linalg.norm(u)
    x0 = P - (P @ u) * u
    d = np.linalg.norm(x0)
    e1 = x0 / d
    e2 = np.cross(u, e1)
    out = []
    for sgn in (-1.0, 1.0):
        n = (r / d) * e1 + sgn * np.sqrt(1.0 - (r / d) ** 2) * e2
        s = np.hypot(n[0], n[1])
        out += [-n[2] / s, np.arctan2(n[1], n[0])]
    return np.array(out)


def test_sphere_on_the_axis_is_a_circle_of_radius_tan_of_half_angle():
    """A sphere on the optical axis images as mu20 = mu02 = r^2 / (z^2 - r^2), mu11 = 0."""
    s = sphere_moments(np.array([0.0, 0.0, 2.0]), 0.5)
    np.testing.assert_allclose(s, [0, 0, 0.25 / 3.75, 0, 0.25 / 3.75], atol=1e-12)


def test_fronto_parallel_circle_is_a_circle_of_radius_R_over_z():
    """A circle parallel to the image plane images as a circle of radius R/z at (x/z, y/z)."""
    s = circle_moments(np.array([0.2, -0.1, 2.0]), np.array([0.0, 0.0, 1.0]), 0.3)
    np.testing.assert_allclose(s, [0.1, -0.05, 0.0225, 0, 0.0225], atol=1e-12)


def test_cylinder_limbs_are_tangent_to_the_image_of_a_cross_section():
    """Each limb line lies at distance r/z from the axis' image for a fronto-parallel cylinder."""
    rho1, th1, rho2, th2 = cylinder_lines(np.array([0.1, 0.0, 2.0]), np.array([0.0, 1.0, 0.0]), 0.2)
    xs = sorted([rho1 * np.cos(th1), rho2 * np.cos(th2)])
    np.testing.assert_allclose(np.sin([th1, th2]), 0.0, atol=1e-12)
    # tangent planes through the origin touch the circle of radius 0.2 at distance 2 from the axis
    half = np.arcsin(0.2 / np.hypot(0.1, 2.0))
    base = np.arctan2(0.1, 2.0)
    np.testing.assert_allclose(xs, np.tan([base - half, base + half]), atol=1e-12)
