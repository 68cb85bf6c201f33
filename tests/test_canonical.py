"""The canonical vision-based tasks of §3.2 and the printed matrices of §5, against the paper's closed forms.

Where the paper errs, the corrected value is asserted and the printed one is shown to fail.
"""

import numpy as np
import pytest

from vservo_sim.features import numerical_interaction
from vservo_sim.geometry import move_camera
from vservo_sim.linkage import canonical as C
from vservo_sim.linkage.kernel import analyse, screw_of


def same_span(A, B, tol=1e-6):
    """Whether the columns of A and of B span the same subspace."""
    A, B = np.atleast_2d(A), np.atleast_2d(B)
    r = np.linalg.matrix_rank(A, tol=tol)
    return r == np.linalg.matrix_rank(B, tol=tol) == np.linalg.matrix_rank(np.hstack([A, B]), tol=tol)


def in_kernel(L, T, tol=1e-9):
    """Whether every column of T is a motion that leaves s unchanged to first order."""
    return np.abs(L @ T).max() <= tol * max(1.0, np.abs(T).max())


def change_after(real, twist, h):
    """||s - s_d|| after the camera moved along ``twist`` for ``h`` from the desired pose."""
    fs = real.features
    return np.linalg.norm(fs.error(fs.project(move_camera(real.cdMo, twist, h))))


# --- the library -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", C.names())
def test_every_example_realises_the_linkage_it_announces(name):
    """Each canonical example's analysis has the name listed for it."""
    task = C.get(name)
    assert task.analyse().name == task.expected


@pytest.mark.parametrize("name", [n for n in C.names() if C.get(n).build().features is not None])
def test_example_matrices_are_the_finite_difference_derivative(name):
    """Each feature-built example's L at s_d is the derivative of its projection (the features are right)."""
    real = C.get(name).build()
    L_fd = np.vstack([numerical_interaction(f, real.cdMo) for f in real.features.features])
    np.testing.assert_allclose(real.L, L_fd, atol=1e-6 * max(1.0, np.abs(L_fd).max()))


@pytest.mark.parametrize("name", C.names())
def test_examples_printed_to_six_significant_digits_keep_their_linkage(name):
    """L of each example rounded to 6 significant digits (as a paper prints it) has the same name and class."""
    task = C.get(name)
    L6 = np.vectorize(lambda x: float(f"{x:.6g}"))(task.interaction())
    exact, printed = task.analyse(), analyse(L6, allowed=task.allowed)
    assert (printed.name, printed.linkage_class) == (exact.name, exact.linkage_class)


def test_unknown_example_lists_the_names():
    """get() of an unknown name raises UnknownExampleError listing the examples."""
    with pytest.raises(C.UnknownExampleError, match="examples: point, four-points"):
        C.get("no-such-task")


# --- Eqs. 27-28: the centred circle --------------------------------------------------------------------------

Z_D, RADIUS = 0.8, 0.1


def eq27(z_d, R):
    R2 = R * R
    return np.array(
        [
            [-1 / z_d, 0, 0, 0, -1 - R2, 0],
            [0, -1 / z_d, 0, 1 + R2, 0, 0],
            [0, 0, 2 * R2 / z_d, 0, 0, 0],
            [0, 0, 0, 0, 0, 0],
            [0, 0, 2 * R2 / z_d, 0, 0, 0],
        ]
    )


def eq28_printed(z_d, R):
    R2 = R * R
    return np.array(
        [[0, 1 + R2, 0], [0, 0, -1 - R2], [0, 0, 0], [0, -1 / z_d, 0], [0, 0, -1 / z_d], [1, 0, 0]], dtype=float
    )


def test_eq27_is_the_centred_circle_interaction_matrix():
    """Eq. 27 (R the image radius r/z_d) is L of a centred circle parallel to the image."""
    real = C.centred_circle(Z_D, RADIUS)
    np.testing.assert_allclose(real.L, eq27(Z_D, RADIUS / Z_D), atol=1e-12)


def test_eq28_as_printed_is_not_in_the_kernel_of_eq27():
    """Erratum: Eq. 28's second and third columns, as printed, are not kernel screws of Eq. 27."""
    R = RADIUS / Z_D
    assert not in_kernel(eq27(Z_D, R), eq28_printed(Z_D, R)[:, 1:])


def test_eq28_with_rows_four_and_five_swapped_spans_the_kernel():
    """Eq. 28 with its omega_x and omega_y rows exchanged spans the kernel of Eq. 27."""
    R = RADIUS / Z_D
    T = eq28_printed(Z_D, R)[[0, 1, 2, 4, 3, 5]]
    assert in_kernel(eq27(Z_D, R), T)
    assert same_span(analyse(eq27(Z_D, R)).kernel, T)


def test_centred_circle_is_a_spherical_linkage_about_a_point_beyond_the_circle():
    """Eqs. 27-28 realise class 3: the rotations about (0, 0, z_d (1 + R^2)), not the revolute Eq. 26."""
    lk = analyse(C.centred_circle(Z_D, RADIUS).L)
    assert (lk.name, lk.linkage_class) == ("spherical", 3)
    np.testing.assert_allclose(lk.centre, [0, 0, Z_D * (1 + (RADIUS / Z_D) ** 2)], atol=1e-12)


# --- Eqs. 33-35: the cylinder --------------------------------------------------------------------------------

A_, B_ = 0.6, 0.8


def eq33(z_d, r, a, b, rho):
    lam = -z_d / (z_d**2 - r**2)
    q = 1 + rho**2
    return np.array(
        [
            [lam * b, -lam * a, -lam * rho, -a * q, -b * q, 0],
            [0, 0, 0, -b * rho, a * rho, -1],
            [-lam * b, lam * a, -lam * rho, a * q, b * q, 0],
            [0, 0, 0, b * rho, -a * rho, -1],
        ]
    )


def eq34(z_d, r, a, b):
    lam, q = -z_d / (z_d**2 - r**2), z_d**2 / (z_d**2 - r**2)
    return np.array([[a, b * q], [b, -a * q], [0, 0], [0, lam * a], [0, lam * b], [0, 0]])


EQ35 = np.array([[A_, 0], [B_, 0], [0, 0], [0, A_], [0, B_], [0, 0]])


def test_eq33_holds_with_rho_of_eq31_not_of_eq32():
    """Erratum: Eq. 33 is the cylinder's L with rho = -r/sqrt(z_d^2 - r^2) (Eq. 31), not +r/... (Eq. 32)."""
    real = C.cylinder(Z_D, RADIUS, (A_, B_, 0.0))
    rho = RADIUS / np.sqrt(Z_D**2 - RADIUS**2)
    np.testing.assert_allclose(real.features.s_d[[0, 2]], -rho)
    np.testing.assert_allclose(real.L, eq33(Z_D, RADIUS, A_, B_, -rho), atol=1e-12)
    assert np.abs(real.L - eq33(Z_D, RADIUS, A_, B_, rho)).max() > 0.1


def test_eq34_spans_the_cylinder_kernel():
    """The kernel of the cylinder's L at s_d is spanned by Eq. 34's two screws."""
    lk = analyse(C.cylinder(Z_D, RADIUS, (A_, B_, 0.0)).L)
    assert same_span(lk.kernel, eq34(Z_D, RADIUS, A_, B_))


def test_eq35_is_the_kernel_expressed_on_the_axis():
    """Re-expressed at (0, 0, z_d), the kernel is a translation along and a rotation about (a, b, 0) (Eq. 35)."""
    lk = analyse(C.cylinder(Z_D, RADIUS, (A_, B_, 0.0)).L, at=(0.0, 0.0, Z_D))
    np.testing.assert_allclose(lk.kernel_at, EQ35, atol=1e-12)


def test_cylinder_is_cylindrical_along_its_generating_line():
    """The cylinder realises a cylindrical linkage about the axis through (0, 0, z_d) along (a, b, 0)."""
    lk = analyse(C.cylinder(Z_D, RADIUS, (A_, B_, 0.0)).L)
    assert lk.name == "cylindrical"
    np.testing.assert_allclose(lk.axis_direction, [A_, B_, 0.0], atol=1e-12)
    np.testing.assert_allclose(lk.axis_point, [0.0, 0.0, Z_D], atol=1e-12)


# --- Eq. 37: mesh edges -----------------------------------------------------------------------------------


def test_eq37_is_the_length_row_of_each_mesh_edge():
    """Each edge length's row is Eq. 37: [0, 0, l/z_d, l(Xc cs + Yc(1 + s^2)), -l(Xc(1 + c^2) + Yc cs), 0]."""
    real = C.mesh_edges(z_d=1.0, edge=0.1)
    for f, row in zip(real.features.features, real.L):
        Xc, Yc, l, al = f.base.project(real.cdMo)
        c, s = np.cos(al), np.sin(al)
        eq37 = [0, 0, l / 1.0, l * (Xc * c * s + Yc * (1 + s * s)), -l * (Xc * (1 + c * c) + Yc * c * s), 0]
        np.testing.assert_allclose(row, eq37, atol=1e-12)


def test_three_mesh_edges_realise_the_planar_linkage():
    """Three edge lengths of a mesh parallel to the image (not on one line): planar, class 3, normal z (Eq. 36)."""
    lk = analyse(C.mesh_edges().L)
    assert (lk.name, lk.linkage_class) == ("planar", 3)
    np.testing.assert_allclose(lk.normal, [0, 0, 1], atol=1e-12)
    assert same_span(lk.kernel, np.eye(6)[:, [0, 1, 5]])


def test_edges_on_one_line_do_not_make_a_planar_linkage():
    """Eq. 37 needs edges not all on one line: two collinear edges leave more than three motions free."""
    real = C.mesh_edges()
    collinear = np.vstack([real.L[1], real.L[1] * 2.0])
    assert analyse(collinear).linkage_class > 3


# --- Eqs. 38-39: the sphere ----------------------------------------------------------------------------------


def eq38(z, mu):
    return np.array([[-1 / z, 0, 0, 0, -1 - mu, 0], [0, -1 / z, 0, 1 + mu, 0, 0], [0, 0, 2 * mu / z, 0, 0, 0]])


def test_eq38_holds_with_the_depth_of_the_limb_plane():
    """Erratum: Eq. 38's z_d is the depth (z0^2 - r^2)/z0 of the limb plane, not the centre's z0 it names."""
    real = C.sphere(Z_D, RADIUS)
    mu = real.features.s_d[2]
    z_limb = (Z_D**2 - RADIUS**2) / Z_D
    np.testing.assert_allclose(real.L, eq38(z_limb, mu), atol=1e-12)
    assert np.abs(real.L - eq38(Z_D, mu)).max() > 1e-2


def test_sphere_is_spherical_about_its_centre():
    """The sphere realises the ball-and-socket linkage about its centre (0, 0, z_d) (§3.2.6)."""
    lk = analyse(C.sphere(Z_D, RADIUS).L, at=(0.0, 0.0, Z_D))
    assert lk.name == "spherical"
    np.testing.assert_allclose(lk.centre, [0, 0, Z_D], atol=1e-12)


def test_eq39_the_kernel_at_the_centre_is_the_three_rotations():
    """Erratum: at the centre the kernel is the pure rotations (rows 4-6 of Eq. 39); Eq. 39 prints translations."""
    L = C.sphere(Z_D, RADIUS).L
    lk = analyse(L, at=(0.0, 0.0, Z_D))
    np.testing.assert_allclose(lk.kernel_at, np.eye(6)[:, 3:], atol=1e-12)
    eq39_printed = np.eye(6)[:, :3]
    assert not in_kernel(L, eq39_printed)


# --- Eq. 40: centring ----------------------------------------------------------------------------------------

EQ40 = lambda z: np.array([[0, 0, z, 0], [0, 0, 0, z], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, -1, 0], [0, 1, 0, 0]])  # noqa: E731


def test_centring_a_target_is_class_4_spanned_by_eq40():
    """(Xc, Yc) = (0, 0) of a target at depth z_c: class 4, kernel spanned by Eq. 40's columns."""
    z_c = 1.3
    lk = analyse(C.centring(z_c).L)
    assert lk.linkage_class == 4
    assert same_span(lk.kernel, EQ40(z_c))


def test_centring_is_described_as_the_line_of_sight_and_the_rotations_about_the_target():
    """The class-4 report names the translation along the optical axis and the rotations about the target."""
    lk = analyse(C.centring(1.0).L)
    assert lk.describe() == ("class 4 linkage: translation along (0, 0, 1) and all rotations about the point (0, 0, 1)")


# --- names of a few tasks ------------------------------------------------------------------------------------


def test_four_points_are_rigid():
    """Four coplanar points facing the camera: class 0 (§3.3)."""
    lk = analyse(C.four_points().L)
    assert (lk.name, lk.rank, lk.kernel.shape) == ("rigid", 6, (6, 0))


def test_a_single_point_leaves_its_ray_and_the_rotations_about_it_free():
    """One image point: class 4, the translation along its projection ray and all rotations about the point."""
    xyz = np.array([0.1, -0.05, 1.0])
    lk = analyse(C.point(xyz).L)
    assert (lk.name, lk.linkage_class) == ("class 4", 4)
    np.testing.assert_allclose(lk.screws[0].direction, xyz / np.linalg.norm(xyz), atol=1e-12)
    np.testing.assert_allclose(lk.centre, xyz, atol=1e-12)


# --- Eqs. 50-51 and 55-57: pseudo-inverses -------------------------------------------------------------------

Z_CYL, R_CYL = 1.0, 0.1


def eq50(z_d, r):
    lam, rho = -z_d / (z_d**2 - r**2), -r / np.sqrt(z_d**2 - r**2)
    q = 1 + rho**2
    return np.array(
        [[lam, 0, -lam * rho, 0, -q, 0], [0, 0, 0, -rho, 0, -1], [-lam, 0, -lam * rho, 0, q, 0], [0, 0, 0, rho, 0, -1]]
    )


def eq51_printed(z_d, r):
    lam, rho = -z_d / (z_d**2 - r**2), -r / np.sqrt(z_d**2 - r**2)
    q = 1 + rho**2
    l = lam**2 + q**2
    W_plus = np.array(
        [
            [lam / (2 * l), 0, -lam / (2 * l), 0],
            [0, 0, 0, 0],
            [-1 / (2 * lam * rho), 0, -1 / (2 * lam * rho), 0],
            [0, -1 / (2 * rho), 0, 1 / (2 * rho)],
            [-q / (2 * l), 0, q / (2 * l), 0],
            [0, -0.5, 0, -0.5],
        ]
    )
    P = np.zeros((6, 6))
    P[0, 0], P[1, 1], P[4, 4] = q**2 / l, 1.0, lam**2 / l
    P[0, 4] = P[4, 0] = lam * q / l
    return W_plus, P


def test_eq50_is_the_cylinder_matrix_of_section_5_1():
    """Eq. 50 is L at s_d = (rho_d, 0, rho_d, pi) of the cylinder along y at depth z_d (Eqs. 48-49)."""
    real = C.cylinder(Z_CYL, R_CYL, (0.0, 1.0, 0.0))
    np.testing.assert_allclose(real.L, eq50(Z_CYL, R_CYL), atol=1e-12)


def test_eq51_w_plus_is_the_pseudo_inverse_of_eq50():
    """The printed W+ of Eq. 51 equals np.linalg.pinv of Eq. 50 (with l = lambda_rho^2 + (1 + rho_d^2)^2)."""
    W_plus, _ = eq51_printed(Z_CYL, R_CYL)
    np.testing.assert_allclose(np.linalg.pinv(eq50(Z_CYL, R_CYL)), W_plus, atol=1e-12)


def test_eq51_projector_is_i_minus_w_plus_w():
    """The printed I_6 - W+ W of Eq. 51 is the projector on the kernel of Eq. 50."""
    L = eq50(Z_CYL, R_CYL)
    _, P = eq51_printed(Z_CYL, R_CYL)
    np.testing.assert_allclose(np.eye(6) - np.linalg.pinv(L) @ L, P, atol=1e-12)


def eq57_printed(z_d, mu):
    return np.array(
        [
            [-z_d / 2, 0, 0],
            [0, -z_d / 2, 0],
            [0, 0, z_d / (2 * mu)],
            [0, 1 / (2 * (1 + mu)), 0],
            [-1 / (2 * (1 + mu)), 0, 0],
            [0, 0, 0],
        ]
    )


def test_eq55_is_the_sphere_matrix_of_section_5_2():
    """Eq. 55 is Eq. 38 at s_d = (0, 0, mu_d): the sphere's L (z_d the limb-plane depth)."""
    real = C.sphere(Z_D, RADIUS)
    z_limb, mu = (Z_D**2 - RADIUS**2) / Z_D, real.features.s_d[2]
    np.testing.assert_allclose(real.L, eq38(z_limb, mu), atol=1e-12)


def test_eq57_is_a_right_inverse_of_eq55_but_not_its_pseudo_inverse():
    """Erratum: the printed W+ of Eq. 57 gives L W+ = I_3 but is not pinv(L) (it is only when z_d (1 + mu_d) = 1)."""
    z_d, mu = 0.7875, 0.016
    L, W57 = eq38(z_d, mu), eq57_printed(z_d, mu)
    np.testing.assert_allclose(L @ W57, np.eye(3), atol=1e-12)
    assert np.abs(np.linalg.pinv(L) - W57).max() > 0.1


def test_eq57_coincides_with_the_pseudo_inverse_only_when_z_d_times_1_plus_mu_is_one():
    """With z_d (1 + mu_d) = 1 the rows of Eq. 55 have equal translation and rotation weights, and Eq. 57 holds."""
    mu = 0.016
    z_d = 1.0 / (1.0 + mu)
    np.testing.assert_allclose(np.linalg.pinv(eq38(z_d, mu)), eq57_printed(z_d, mu), atol=1e-12)


# --- Eqs. 58-60: the mobile robot's printed matrices ----------------------------------------------------------


def test_eq58_kernel_with_omega_z_fixed_is_a_translation_of_ratio_1_18669():
    """Erratum: with omega_z fixed, Eq. 58's kernel is (1.18669, 1, 1.00001, 0, 0, 0), not 1.118667 (Eq. 59)."""
    lk = analyse(C.EQ58_L, allowed=C.NO_OMEGA_Z)
    assert (lk.name, lk.linkage_class) == ("prismatic", 1)
    k = lk.kernel[:, 0] / lk.kernel[1, 0]
    np.testing.assert_allclose(k, [1.186687, 1.0, 1.000005, 0.0, 0.0, 0.0], atol=2e-5)


def test_eq59_as_printed_is_not_in_the_kernel_but_the_corrected_ratio_is():
    """L58 times Eq. 59 as printed is about 1e-2; with 1.18669 it is at the six-digit rounding level."""
    corrected = C.EQ59_PRINTED.copy()
    corrected[0] = 1.186687
    assert np.abs(C.EQ58_L @ C.EQ59_PRINTED).max() > 1e-2
    assert np.abs(C.EQ58_L[:, :5] @ corrected[:5]).max() < 3e-5


def test_eq60_is_a_rotation_about_a_vertical_axis():
    """Eq. 60 read as a screw: pitch ~0, axis along y through (0.1157, 0, 7.934) in the camera frame."""
    s = screw_of(C.EQ60_PRINTED)
    assert s.kind == "rotation"
    np.testing.assert_allclose(s.direction, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(s.point, [0.0145816 / 0.126032, 0.0, 1 / 0.126032], rtol=1e-9, atol=1e-9)


def test_a_vertical_segment_on_that_axis_has_eq60_as_its_kernel_with_omega_z_fixed():
    """The segment placed on Eq. 60's axis has, with omega_z fixed, a one-dimensional kernel along Eq. 60."""
    lk = C.get("corner-segment").analyse()
    assert (lk.name, lk.linkage_class) == ("revolute", 1)
    k = lk.kernel[:, 0] / -lk.kernel[0, 0]
    np.testing.assert_allclose(k, C.EQ60_PRINTED, atol=2e-5)


# --- the kernel is a second-order invariance -----------------------------------------------------------------

WITH_KERNEL = ["cylinder", "sphere", "centred-circle", "point", "centring"]


@pytest.mark.parametrize("name", WITH_KERNEL)
def test_moving_along_a_kernel_screw_changes_s_at_second_order(name):
    """A step h along any kernel screw changes s by O(h^2): doubling h multiplies the change by ~4 (or s is
    exactly invariant)."""
    real = C.get(name).build()
    K = analyse(real.L).kernel
    rng = np.random.default_rng(3)
    for twist in [*K.T, *(K @ rng.normal(size=(K.shape[1], 3))).T]:
        twist = twist / np.linalg.norm(twist)
        d1, d2 = change_after(real, twist, 1e-3), change_after(real, twist, 2e-3)
        assert d1 < 1e-5
        assert d2 < 1e-13 or 3.9 < d2 / d1 < 4.1, f"{name}: {twist}: {d1:.3g}, {d2:.3g}"


@pytest.mark.parametrize("name", ["centred-circle", "point", "centring"])
def test_some_kernel_motions_change_s_at_exactly_second_order(name):
    """For these tasks some kernel motion changes s (ratio ~4 measured on a non-zero change)."""
    real = C.get(name).build()
    K = analyse(real.L).kernel
    twist = K.sum(axis=1) / np.linalg.norm(K.sum(axis=1))
    d1, d2 = change_after(real, twist, 1e-3), change_after(real, twist, 2e-3)
    assert d1 > 1e-9 and d2 / d1 == pytest.approx(4.0, rel=0.02)


@pytest.mark.parametrize("name", WITH_KERNEL)
def test_moving_off_the_kernel_changes_s_at_first_order(name):
    """A motion orthogonal to the kernel changes s linearly in h (ratio ~2): the test above can tell."""
    real = C.get(name).build()
    K = analyse(real.L).kernel
    off = np.linalg.svd(real.L)[2][0]
    off = off - K @ np.linalg.lstsq(K, off, rcond=None)[0]
    d1, d2 = change_after(real, off, 1e-3), change_after(real, off, 2e-3)
    assert d2 / d1 == pytest.approx(2.0, rel=0.02)
