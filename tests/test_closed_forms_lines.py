"""The paper's closed forms for cylinders and segments (Eqs. 6, 31-35, 37, 49-50), at their poses.

Every asserted value is also the finite-difference derivative's at the same pose. Where the transcription
differs, the docstring says how: Eq. 32 prints rho = +r/sqrt(z_d^2 - r^2) (the limb lines of Eq. 31, read
through Eq. 8, have rho = -r/sqrt(z_d^2 - r^2), as Eq. 49's rho_d), and Eq. 6 prints every lambda_1 term with
the wrong sign for alpha pointing from end 1 to end 2.
"""

import numpy as np
import pytest

from helpers import assert_interaction_matches_fd
from vservo_sim.features.cylinder import Cylinder
from vservo_sim.features.segment import Segment, segment_interaction
from vservo_sim.geometry import pose, screw_at

#: (phi, z_d, r): the axis direction (a, b, 0) = (cos phi, sin phi, 0), its depth and the radius.
PARALLEL_CYLINDERS = [(0.0, 1.0, 0.1), (0.7, 1.5, 0.2), (np.pi / 2, 0.8, 0.3), (-2.3, 2.0, 0.05)]


def parallel_cylinder(phi: float, z_d: float, r: float):
    """The cylinder of Eq. 30: axis along (a, b, 0) through (0, 0, z_d); returns it, cMo, a, b, A."""
    a, b = np.cos(phi), np.sin(phi)
    return Cylinder([0.0, 0.0, 0.0], [a, b, 0.0], r), pose([0.0, 0.0, z_d]), a, b, np.sqrt(z_d**2 - r**2)


def kernel(L: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """An orthonormal basis (6 x k) of the kernel of L."""
    _, sv, Vt = np.linalg.svd(L)
    return Vt[int(np.sum(sv > tol * sv[0])) :].T


def same_span(U: np.ndarray, V: np.ndarray) -> bool:
    """Whether the columns of U and V span the same subspace."""
    return np.linalg.matrix_rank(np.hstack([U, V]), tol=1e-9) == np.linalg.matrix_rank(U, tol=1e-9)


@pytest.mark.parametrize(("phi", "z_d", "r"), PARALLEL_CYLINDERS)
def test_eq31_limb_lines_of_a_cylinder_parallel_to_the_image_plane(phi, z_d, r):
    """D1: bX - aY + r/A = 0 and D2: -bX + aY + r/A = 0 (Eq. 31), each as (cos, sin, -rho) times a positive factor."""
    cyl, cMo, a, b, A = parallel_cylinder(phi, z_d, r)
    rho1, theta1, rho2, theta2 = cyl.project(cMo)
    for (rho, theta), coeffs in (((rho1, theta1), [b, -a, r / A]), ((rho2, theta2), [-b, a, r / A])):
        np.testing.assert_allclose([np.cos(theta), np.sin(theta), -rho], coeffs, atol=1e-12)


@pytest.mark.parametrize(("phi", "z_d", "r"), PARALLEL_CYLINDERS)
def test_eq32_line_parameters_with_rho_corrected_to_minus_r_over_A(phi, z_d, r):
    """cos t1 = -cos t2 = b, sin t1 = -sin t2 = -a (Eq. 32), and rho1 = rho2 = -r/sqrt(z_d^2 - r^2), not +."""
    cyl, cMo, a, b, A = parallel_cylinder(phi, z_d, r)
    rho1, theta1, rho2, theta2 = cyl.project(cMo)
    np.testing.assert_allclose(
        [np.cos(theta1), -np.cos(theta2), np.sin(theta1), -np.sin(theta2)], [b, b, -a, -a], atol=1e-12
    )
    np.testing.assert_allclose([rho1, rho2], [-r / A, -r / A])


@pytest.mark.parametrize(("phi", "z_d", "r"), PARALLEL_CYLINDERS)
def test_eq33_interaction_matrix_of_the_parallel_cylinder(phi, z_d, r):
    """Eq. 33 holds as printed with rho = -r/A (Eq. 32 corrected) and lambda_rho = -z_d/(z_d^2 - r^2)."""
    cyl, cMo, a, b, A = parallel_cylinder(phi, z_d, r)
    rho, lam = -r / A, -z_d / (z_d**2 - r**2)
    p = 1.0 + rho**2
    L_33 = np.array(
        [
            [lam * b, -lam * a, -lam * rho, -a * p, -b * p, 0.0],
            [0.0, 0.0, 0.0, -b * rho, a * rho, -1.0],
            [-lam * b, lam * a, -lam * rho, a * p, b * p, 0.0],
            [0.0, 0.0, 0.0, b * rho, -a * rho, -1.0],
        ]
    )
    np.testing.assert_allclose(cyl.interaction(cMo), L_33, atol=1e-12)
    assert_interaction_matches_fd(cyl, cMo)


@pytest.mark.parametrize(("phi", "z_d", "r"), PARALLEL_CYLINDERS)
def test_eq34_invariant_screws_of_the_parallel_cylinder(phi, z_d, r):
    """Ker L is spanned by (a, b, 0, 0, 0, 0) and (b(1+rho^2), -a(1+rho^2), 0, lambda_rho a, lambda_rho b, 0)."""
    cyl, cMo, a, b, A = parallel_cylinder(phi, z_d, r)
    rho, lam = -r / A, -z_d / (z_d**2 - r**2)
    T_34 = np.array([[a, b, 0.0, 0.0, 0.0, 0.0], [b * (1 + rho**2), -a * (1 + rho**2), 0.0, lam * a, lam * b, 0.0]]).T
    K = kernel(cyl.interaction(cMo))
    assert K.shape[1] == 2
    assert same_span(K, T_34)


@pytest.mark.parametrize(("phi", "z_d", "r"), PARALLEL_CYLINDERS)
def test_eq35_invariant_screws_at_the_axis_are_translation_and_rotation_along_it(phi, z_d, r):
    """Expressed at (0, 0, z_d), Ker L is spanned by (a, b, 0, 0, 0, 0) and (0, 0, 0, a, b, 0)."""
    cyl, cMo, a, b, _ = parallel_cylinder(phi, z_d, r)
    K_axis = screw_at(kernel(cyl.interaction(cMo)), [0.0, 0.0, z_d])
    T_35 = np.array([[a, b, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, a, b, 0.0]]).T
    assert same_span(K_axis, T_35)


@pytest.mark.parametrize(("z_d", "r"), [(1.0, 0.1), (0.6, 0.25)])
def test_eq49_desired_features_of_the_cylinder_along_y(z_d, r):
    """Axis +y through (0, 0, z_d): D1 is X = -r/A, D2 is X = r/A, s_d = (rho_d, 0, rho_d, pi), rho_d = -r/A."""
    cyl, cMo, *_ = parallel_cylinder(np.pi / 2, z_d, r)
    rho_d = -r / np.sqrt(z_d**2 - r**2)
    s_d = cyl.project(cMo)
    np.testing.assert_allclose(s_d, [rho_d, 0.0, rho_d, np.pi], atol=1e-12)
    X1 = s_d[0] / np.cos(s_d[1])  # D1: X cos(theta1) = rho1 (sin(theta1) = 0)
    X2 = s_d[2] / np.cos(s_d[3])
    np.testing.assert_allclose([X1, X2], [-r / np.sqrt(z_d**2 - r**2), r / np.sqrt(z_d**2 - r**2)])


@pytest.mark.parametrize(("z_d", "r"), [(1.0, 0.1), (0.6, 0.25)])
def test_eq50_interaction_matrix_at_the_desired_features(z_d, r):
    """Eq. 50 holds as printed with rho_d = -r/sqrt(z_d^2 - r^2) and lambda_rho = -z_d/(z_d^2 - r^2); rank 4."""
    cyl, cMo, *_ = parallel_cylinder(np.pi / 2, z_d, r)
    rho_d, lam = -r / np.sqrt(z_d**2 - r**2), -z_d / (z_d**2 - r**2)
    L_50 = np.array(
        [
            [lam, 0.0, -lam * rho_d, 0.0, -(1.0 + rho_d**2), 0.0],
            [0.0, 0.0, 0.0, -rho_d, 0.0, -1.0],
            [-lam, 0.0, -lam * rho_d, 0.0, 1.0 + rho_d**2, 0.0],
            [0.0, 0.0, 0.0, rho_d, 0.0, -1.0],
        ]
    )
    L = cyl.interaction(cMo)
    np.testing.assert_allclose(L, L_50, atol=1e-12)
    assert np.linalg.matrix_rank(L) == 4
    assert_interaction_matches_fd(cyl, cMo)


def test_eq37_length_row_of_an_edge_parallel_to_the_image_plane():
    """For an edge in the plane z = z_d: L_l = [0, 0, l/z_d, l(Xc c s + Yc(1+s^2)), -l(Xc(1+c^2) + Yc c s), 0]."""
    rng = np.random.default_rng(40)
    for z_d in (0.7, 1.3, 2.5):
        for _ in range(10):
            p1, p2 = (np.array([*rng.uniform(-0.4, 0.4, size=2), 0.0]) for _ in range(2))
            seg, cMo = Segment(p1, p2), pose([0.0, 0.0, z_d])
            Xc, Yc, l, alpha = seg.project(cMo)
            c, s = np.cos(alpha), np.sin(alpha)
            L_l = [0.0, 0.0, l / z_d, l * (Xc * c * s + Yc * (1 + s**2)), -l * (Xc * (1 + c**2) + Yc * c * s), 0.0]
            np.testing.assert_allclose(seg.interaction(cMo)[2], L_l, atol=1e-12)
            assert_interaction_matches_fd(seg, cMo)


def test_eq6_as_printed_holds_with_lambda_1_of_opposite_sign():
    """The printed Eq. 6 (read row by row, two entries a row) is the derivative once lambda_1 = (z2 - z1)/(z1 z2)."""
    rng = np.random.default_rng(41)
    for _ in range(20):
        s = np.array([*rng.uniform(-0.3, 0.3, size=2), rng.uniform(0.05, 0.5), rng.uniform(-np.pi, np.pi)])
        z1, z2 = rng.uniform(0.5, 3.0, size=2)
        Xc, Yc, l, al = s
        c, sn = np.cos(al), np.sin(al)
        lam1, lam2 = (z2 - z1) / (z1 * z2), (z1 + z2) / (2 * z1 * z2)  # printed: lam1 = (z1 - z2)/(z1 z2)
        L_6 = np.array(
            [
                [
                    -lam2,
                    0,
                    lam2 * Xc - lam1 * l * c / 4,
                    Xc * Yc + l**2 * c * sn / 4,
                    -(1 + Xc**2 + l**2 * c**2 / 4),
                    Yc,
                ],
                [
                    0,
                    -lam2,
                    lam2 * Yc - lam1 * l * sn / 4,
                    1 + Yc**2 + l**2 * sn**2 / 4,
                    -Xc * Yc - l**2 * c * sn / 4,
                    -Xc,
                ],
                [
                    lam1 * c,
                    lam1 * sn,
                    lam2 * l - lam1 * (Xc * c + Yc * sn),
                    l * (Xc * c * sn + Yc * (1 + sn**2)),
                    -l * (Xc * (1 + c**2) + Yc * c * sn),
                    0,
                ],
                [
                    -lam1 * sn / l,
                    lam1 * c / l,
                    lam1 * (Xc * sn - Yc * c) / l,
                    -Xc * sn**2 + Yc * c * sn,
                    Xc * c * sn - Yc * c**2,
                    -1,
                ],
            ]
        )
        np.testing.assert_allclose(segment_interaction(s, z1, z2), L_6, atol=1e-12)
