"""The paper's closed forms for circles and spheres (Eqs. 27-28, 38-39, 55), at their poses.

Each closed form is also checked against the finite difference of the projection at the same pose, so the
asserted values are the derivative's, where the transcription differs (see the docstrings).
"""

import numpy as np

from helpers import assert_interaction_matches_fd
from vservo_sim.features.circle import Circle
from vservo_sim.features.sphere import Sphere
from vservo_sim.geometry import pose, screw_at


def kernel(L: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """An orthonormal basis (6 x k) of the kernel of L."""
    _, sv, Vt = np.linalg.svd(L)
    rank = int(np.sum(sv > tol * sv[0]))
    return Vt[rank:].T


def in_span(vectors: np.ndarray, basis: np.ndarray) -> bool:
    """Whether every column of vectors lies in the span of basis' orthonormal columns."""
    return np.allclose(basis @ (basis.T @ vectors), vectors, atol=1e-10)


def centred_circle(z_d: float = 1.6, r: float = 0.24):
    """A circle centred on the optical axis, parallel to the image plane z = z_d; its image radius R."""
    return Circle([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], r), pose([0.0, 0.0, z_d]), r / z_d


def centred_sphere(z_d: float = 1.2, r: float = 0.3):
    """A reduced sphere with centre (0, 0, z_d), and its mu = r^2 / (z_d^2 - r^2)."""
    return Sphere([0.0, 0.0, 0.0], r, reduced=True), pose([0.0, 0.0, z_d]), r**2 / (z_d**2 - r**2)


def test_eq27_centred_circle_interaction_matrix():
    """Eq. 27 holds as printed: mu20 and mu02 rows 2R^2/z_d on vz, mu11 row zero."""
    z_d = 1.6
    circle, cMo, R = centred_circle(z_d)
    L_sd = np.array(
        [
            [-1 / z_d, 0, 0, 0, -1 - R**2, 0],
            [0, -1 / z_d, 0, 1 + R**2, 0, 0],
            [0, 0, 2 * R**2 / z_d, 0, 0, 0],
            [0, 0, 0, 0, 0, 0],
            [0, 0, 2 * R**2 / z_d, 0, 0, 0],
        ]
    )
    np.testing.assert_allclose(circle.interaction(cMo), L_sd, atol=1e-15)
    assert_interaction_matches_fd(circle, cMo)


def test_eq28_kernel_of_centred_circle_has_rotations_coupled_to_the_other_translation():
    """Kernel of Eq. 27: wz, (1+R^2, 0, 0, 0, -1/z_d, 0), (0, -1-R^2, 0, -1/z_d, 0, 0).

    The transcription of Eq. 28 pairs v_x with w_x and v_y with w_y (its rows 4 and 5 are swapped); those
    vectors are not in the kernel.
    """
    z_d = 1.6
    circle, cMo, R = centred_circle(z_d)
    N = kernel(circle.interaction(cMo))
    corrected = np.array([[0, 0, 0, 0, 0, 1], [1 + R**2, 0, 0, 0, -1 / z_d, 0], [0, -1 - R**2, 0, -1 / z_d, 0, 0]]).T
    assert N.shape[1] == 3 and in_span(corrected, N)
    printed = np.array([[1 + R**2, 0, 0, -1 / z_d, 0, 0], [0, -1 - R**2, 0, 0, -1 / z_d, 0]]).T
    assert not in_span(printed[:, :1], N) and not in_span(printed[:, 1:], N)


def test_eq38_centred_sphere_reduced_interaction_matrix():
    """Eq. 38 (6 columns, not the 7 printed) with 1/z_c = (1 + mu)/z_d where z_d prints 1/z_d.

    For the sphere centred at (0, 0, z_d), mu = r^2/(z_d^2 - r^2) and the limb plane is at depth
    z_c = (z_d^2 - r^2)/z_d = z_d/(1 + mu): the printed 1/z_d and 2 mu/z_d hold only with z_d read as z_c.
    """
    z_d = 1.2
    sphere, cMo, mu = centred_sphere(z_d)
    s = sphere.project(cMo)
    np.testing.assert_allclose(s, [0.0, 0.0, mu], atol=1e-15)
    iz = (1 + mu) / z_d
    L = np.array(
        [
            [-iz, 0, 0, 0, -1 - mu, 0],
            [0, -iz, 0, 1 + mu, 0, 0],
            [0, 0, 2 * mu * iz, 0, 0, 0],
        ]
    )
    np.testing.assert_allclose(sphere.interaction(cMo), L, rtol=1e-12, atol=1e-15)
    assert_interaction_matches_fd(sphere, cMo)


def test_eq39_kernel_of_centred_sphere_is_the_rotations_about_its_centre():
    """Expressed at the sphere's centre (0, 0, z_d), the kernel of Eq. 38 is the three pure rotations."""
    z_d = 1.2
    sphere, cMo, _ = centred_sphere(z_d)
    N = kernel(sphere.interaction(cMo))
    at_centre = screw_at(N, [0.0, 0.0, z_d])
    assert N.shape[1] == 3
    np.testing.assert_allclose(at_centre[:3], 0.0, atol=1e-12)
    assert np.linalg.matrix_rank(at_centre[3:]) == 3


def test_eq55_interaction_at_desired_features_of_the_sphere_task():
    """Eq. 55 from s_d = (0, 0, mu_d) and the limb plane: the 1/z_d of the print is (1 + mu_d)/z_d."""
    z_d, r = 0.9, 0.15
    mu_d = r**2 / (z_d**2 - r**2)
    sphere = Sphere([0.0, 0.0, z_d], r, reduced=True)
    terms = sphere.terms(np.eye(4))
    np.testing.assert_allclose([terms["a"], terms["b"], terms["c"]], [0.0, 0.0, (1 + mu_d) / z_d], rtol=1e-12)
    L = sphere.interaction_from(np.array([0.0, 0.0, mu_d]), **terms)
    iz = (1 + mu_d) / z_d
    L_sd = np.array(
        [
            [-iz, 0, 0, 0, -1 - mu_d, 0],
            [0, -iz, 0, 1 + mu_d, 0, 0],
            [0, 0, 2 * mu_d * iz, 0, 0, 0],
        ]
    )
    np.testing.assert_allclose(L, L_sd, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(L, sphere.interaction(np.eye(4)), rtol=1e-12, atol=1e-15)
