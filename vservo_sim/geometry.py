"""Poses, twists and screws, in the conventions of docs/design.md.

- ``aMb`` is the pose of frame b in frame a, a 4x4 homogeneous matrix (``pinocchio.SE3`` is accepted
  wherever a pose is read).
- A twist / velocity screw is a 6-vector ``(v, omega)``, linear part first.
- A camera moving with the constant twist ``T_S`` (in its own frame) for ``dt`` goes from ``wMc`` to
  ``wMc @ exp(T_S dt)``; a static object's pose in the camera frame goes from ``cMo`` to
  ``exp(T_S dt)^-1 @ cMo``.

SE(3) exp/log come from Pinocchio (``exp6``/``log6``).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

__all__ = [
    "DOF_NAMES",
    "as_matrix",
    "as_se3",
    "pose",
    "pose_rpy",
    "thetau",
    "exp_twist",
    "log_pose",
    "inverse",
    "move_camera",
    "screw_at",
    "adjoint",
    "skew",
    "wrap_angle",
]


#: Names of the six components of a twist ``(v, omega)``, in order (camera frame, linear first).
DOF_NAMES: tuple[str, ...] = ("vx", "vy", "vz", "wx", "wy", "wz")


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to (-pi, pi]."""
    if type(a) is float or type(a) is np.float64:  # a scalar: Python's float % is np.mod's floor modulo, bit for bit
        return math.pi - (math.pi - float(a)) % (2.0 * math.pi)
    w = np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)
    return float(w) if np.ndim(w) == 0 else w


def as_matrix(M: np.ndarray | pin.SE3) -> np.ndarray:
    """Return a pose as a 4x4 float array (accepts ``pinocchio.SE3`` or a 4x4 array)."""
    if isinstance(M, pin.SE3):
        return np.array(M.homogeneous)
    M = np.asarray(M, dtype=float)
    if M.shape != (4, 4):
        raise ValueError(f"a pose must be a 4x4 matrix or pinocchio.SE3, got shape {M.shape}")
    return M


def as_se3(M: np.ndarray | pin.SE3) -> pin.SE3:
    """Return a pose as ``pinocchio.SE3``."""
    if isinstance(M, pin.SE3):
        return M
    M = as_matrix(M)
    return pin.SE3(M[:3, :3].copy(), M[:3, 3].copy())


def skew(w: np.ndarray) -> np.ndarray:
    """The 3x3 matrix ``[w]x`` such that ``[w]x @ u = w x u``."""
    x, y, z = np.asarray(w, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def pose(t=(0.0, 0.0, 0.0), thetau=(0.0, 0.0, 0.0), *, degrees: bool = False) -> np.ndarray:
    """A pose from a translation and a theta-u rotation vector (axis * angle).

    Args:
        t: translation (m).
        thetau: rotation vector, radians unless ``degrees``.
        degrees: read ``thetau`` in degrees.
    """
    tu = np.asarray(thetau, dtype=float).reshape(3)
    if degrees:
        tu = np.deg2rad(tu)
    M = np.eye(4)
    M[:3, :3] = pin.exp3(tu)
    M[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return M


def pose_rpy(t=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), *, degrees: bool = False) -> np.ndarray:
    """A pose from a translation and roll-pitch-yaw, ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    rpy = np.asarray(rpy, dtype=float).reshape(3)
    if degrees:
        rpy = np.deg2rad(rpy)
    M = np.eye(4)
    M[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
    M[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return M


def thetau(M: np.ndarray | pin.SE3) -> np.ndarray:
    """The theta-u rotation vector (radians) of a pose's rotation."""
    return np.array(pin.log3(as_matrix(M)[:3, :3]))


def exp_twist(twist: np.ndarray, dt: float = 1.0) -> np.ndarray:
    """``exp(twist * dt)`` as a 4x4 pose: the displacement of a frame moving with a constant twist
    ``(v, omega)`` expressed in its own frame, after ``dt``."""
    return np.array(pin.exp6(np.asarray(twist, dtype=float) * dt).homogeneous)


def log_pose(M: np.ndarray | pin.SE3) -> np.ndarray:
    """The twist ``(v, omega)`` whose exponential is ``M`` (inverse of :func:`exp_twist`)."""
    return np.array(pin.log6(as_se3(M)).vector)


def inverse(M: np.ndarray | pin.SE3) -> np.ndarray:
    """Inverse of a rigid transform, without a general matrix inversion."""
    M = as_matrix(M)
    R, t = M[:3, :3], M[:3, 3]
    Mi = np.eye(4)
    Mi[:3, :3] = R.T
    Mi[:3, 3] = -R.T @ t
    return Mi


def move_camera(cMo: np.ndarray | pin.SE3, T_S: np.ndarray, dt: float) -> np.ndarray:
    """The pose of a static object after the camera moved with twist ``T_S`` for ``dt``:
    ``c'Mo = exp(T_S dt)^-1 cMo``."""
    return inverse(exp_twist(T_S, dt)) @ as_matrix(cMo)


def screw_at(screw: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Re-express a screw ``(V, omega)`` given at the origin at another ``point`` of the same frame.

    ``omega(m) = omega(O)`` and ``V(m) = V(O) + omega x Om`` (paper, after Eq. 34). Works column-wise
    on a 6xN array of screws.
    """
    S = np.asarray(screw, dtype=float)
    p = np.asarray(point, dtype=float).reshape(3)
    out = S.copy()
    if S.ndim == 1:
        out[:3] = S[:3] + np.cross(S[3:], p)
    else:
        out[:3] = S[:3] + np.cross(S[3:].T, p).T
    return out


def adjoint(aMb: np.ndarray | pin.SE3) -> np.ndarray:
    """The 6x6 adjoint ``aVb`` that maps a twist expressed in frame b to frame a (linear first):
    ``T_a = aVb @ T_b`` with ``aVb = [[R, [t]x R], [0, R]]``."""
    M = as_matrix(aMb)
    R, t = M[:3, :3], M[:3, 3]
    V = np.zeros((6, 6))
    V[:3, :3] = R
    V[:3, 3:] = skew(t) @ R
    V[3:, 3:] = R
    return V
