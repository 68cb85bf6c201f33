"""Poses, twists and screws (vservo_sim.geometry): the conventions every module relies on."""

import numpy as np
import pinocchio as pin
import pytest

from vservo_sim.geometry import (
    adjoint,
    as_matrix,
    as_se3,
    exp_twist,
    inverse,
    log_pose,
    move_camera,
    pose,
    pose_rpy,
    screw_at,
    skew,
    thetau,
    wrap_angle,
)


def test_pose_from_thetau_rotates_about_the_axis_by_the_angle():
    """thetau = angle * axis gives the rotation of that angle about that axis; degrees are accepted."""
    M = pose([1.0, 2.0, 3.0], [0.0, 0.0, 90.0], degrees=True)
    np.testing.assert_allclose(M[:3, :3] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(M[:3, 3], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(thetau(M), [0.0, 0.0, np.pi / 2], atol=1e-12)


def test_pose_rpy_is_rz_ry_rx():
    """roll-pitch-yaw compose as R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = 0.1, -0.2, 0.3
    Rx = pose(thetau=[r, 0, 0])[:3, :3]
    Ry = pose(thetau=[0, p, 0])[:3, :3]
    Rz = pose(thetau=[0, 0, y])[:3, :3]
    np.testing.assert_allclose(pose_rpy([0, 0, 0], [r, p, y])[:3, :3], Rz @ Ry @ Rx, atol=1e-12)


def _integrated_twist(xi: np.ndarray, dt: float, steps: int = 4096) -> np.ndarray:
    """The pose of a frame that moves with the constant twist ``xi = (v, omega)`` in its own frame for ``dt``:
    ``dM/dt = M [xi]`` integrated with ``steps`` fourth-order Runge-Kutta steps."""
    A = np.zeros((4, 4))
    A[:3, :3] = skew(xi[3:])
    A[:3, 3] = xi[:3]
    h = dt / steps
    k1 = A * h
    step = np.eye(4) + k1 + k1 @ k1 / 2 + k1 @ k1 @ k1 / 6 + k1 @ k1 @ k1 @ k1 / 24  # one RK4 step of a linear ODE
    M = np.eye(4)
    for _ in range(steps):
        M = M @ step
    return M


def test_exp_twist_is_the_motion_at_a_constant_twist_and_log_inverts_it():
    """exp_twist(xi, dt) is where a frame moving at the constant twist xi (in its own frame) is after dt, and
    log(exp(xi)) = xi for rotations below pi."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        w = rng.normal(size=3)
        xi = np.concatenate([rng.normal(size=3), w / np.linalg.norm(w) * rng.uniform(0.0, 3.0)])
        np.testing.assert_allclose(log_pose(exp_twist(xi)), xi, atol=1e-10)
        np.testing.assert_allclose(exp_twist(xi, 0.5), _integrated_twist(xi, 0.5), atol=1e-10)


def test_a_camera_moving_along_its_optical_axis_brings_a_static_object_closer():
    """move_camera: T_S = (0, 0, v, 0, 0, 0) for dt reduces the object's depth by v dt (s_dot = L T_S)."""
    cMo = pose([0.0, 0.0, 2.0])
    np.testing.assert_allclose(move_camera(cMo, [0, 0, 0.5, 0, 0, 0], 1.0)[:3, 3], [0.0, 0.0, 1.5], atol=1e-12)


def test_inverse_is_the_matrix_inverse():
    """inverse(M) @ M = I for rigid transforms."""
    M = pose([0.3, -0.1, 2.0], [0.4, 0.1, -0.7])
    np.testing.assert_allclose(inverse(M) @ M, np.eye(4), atol=1e-12)


def test_screw_at_moves_the_reference_point_of_a_rotation():
    """A rotation about an axis through m has V(m) = 0 there: V(O) = -omega x Om (paper, after Eq. 34)."""
    m = np.array([0.0, 0.0, 1.0])
    w = np.array([0.0, 1.0, 0.0])
    screw_O = np.concatenate([-np.cross(w, m), w])
    np.testing.assert_allclose(screw_at(screw_O, m), np.concatenate([np.zeros(3), w]), atol=1e-12)
    both = np.stack([screw_O, screw_O], axis=1)
    np.testing.assert_allclose(screw_at(both, m)[:, 1], [0, 0, 0, 0, 1, 0], atol=1e-12)


def test_adjoint_maps_twists_between_frames_like_pinocchio():
    """adjoint(aMb) @ T_b equals pinocchio's SE3.act on the motion (linear first)."""
    aMb = pose([0.2, -0.3, 0.5], [0.3, -0.2, 0.9])
    T_b = np.array([0.1, 0.2, -0.3, 0.4, -0.5, 0.6])
    np.testing.assert_allclose(adjoint(aMb) @ T_b, as_se3(aMb).act(pin.Motion(T_b)).vector, atol=1e-12)


def test_skew_is_the_cross_product():
    """skew(w) @ u = w x u."""
    w, u = np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.1, -1.0])
    np.testing.assert_allclose(skew(w) @ u, np.cross(w, u))


def test_pinocchio_se3_is_accepted_wherever_a_pose_is_read():
    """as_matrix(SE3) gives its homogeneous matrix; as_se3 round-trips."""
    M = pose([0.1, 0.2, 0.3], [0.0, 0.5, 0.0])
    np.testing.assert_allclose(as_matrix(as_se3(M)), M)


def test_a_pose_of_the_wrong_shape_is_rejected_with_its_shape():
    """A 3x3 'pose' raises ValueError naming the shape."""
    with pytest.raises(ValueError, match=r"\(3, 3\)"):
        as_matrix(np.eye(3))


def test_wrap_angle_of_a_scalar_is_the_array_path_bit_for_bit():
    """The scalar fast path (Python's float %) gives the very bits of the array path (np.mod), edges included."""
    rng = np.random.default_rng(1)
    edges = [np.pi, -np.pi, 0.0, -0.0, 3 * np.pi, -3 * np.pi, 2 * np.pi, 1e-300, -1e-300, np.nextafter(np.pi, 4.0)]
    xs = np.concatenate([rng.uniform(-50.0, 50.0, 20000), edges])
    scalars = np.array([wrap_angle(float(x)) for x in xs] + [wrap_angle(x) for x in xs])
    assert np.array_equal(np.tile(wrap_angle(xs), 2).view(np.int64), scalars.view(np.int64))
    assert all(-np.pi <= w <= np.pi for w in scalars)  # -pi where rounding makes the modulo 2 pi exactly
