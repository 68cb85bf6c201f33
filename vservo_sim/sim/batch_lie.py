"""SE(3) for N poses at once: the exponential of N twists and N camera-from-world inversions.

``exp6`` follows Pinocchio's closed form (Rodrigues for the rotation, ``V(omega) v`` for the translation, with
its second-order Taylor expansions below ``theta = TAYLOR_THETA``), so that a batched run integrates
``wMc <- wMc exp(T_S dt)`` as :class:`~vservo_sim.sim.ideal.IdealPlant` does with ``pinocchio.exp6``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["exp6", "exp6_rt", "inverse", "pose", "TAYLOR_THETA"]

#: Below this rotation angle (rad) the coefficients use their Taylor expansions (cube root of machine epsilon).
TAYLOR_THETA = float(np.finfo(float).eps ** (1.0 / 3.0))


def exp6(twists: np.ndarray) -> np.ndarray:
    """``exp(xi)`` (N x 4 x 4) for N twists ``xi = (v, omega)`` (N x 6), linear part first.

    .. math::
        R = \\cos\\theta I + \\frac{\\sin\\theta}{\\theta}[\\omega]_\\times
        + \\frac{1-\\cos\\theta}{\\theta^2}\\omega\\omega^T,
        \\quad p = \\frac{\\sin\\theta}{\\theta} v + \\frac{1-\\cos\\theta}{\\theta^2}\\omega\\times v
        + \\frac{1 - \\sin\\theta/\\theta}{\\theta^2}(\\omega\\cdot v)\\omega
    """
    xi = np.asarray(twists, dtype=float)
    vx, vy, vz, wx, wy, wz = np.ascontiguousarray(xi.T)  # struct of arrays: contiguous (N,) vectors
    t2 = wx * wx + wy * wy + wz * wz
    t = np.sqrt(t2)
    small = t < TAYLOR_THETA
    if small.any():
        safe_t, safe_t2 = np.where(small, 1.0, t), np.where(small, 1.0, t2)
        ct, st = np.cos(t), np.sin(t)
        a_v = np.where(small, 1.0 - t2 / 6.0, st / safe_t)
        a_w = np.where(small, 0.5 - t2 / 24.0, (1.0 - ct) / safe_t2)
        beta = np.where(small, 1.0 / 6.0 - t2 / 120.0, (1.0 - a_v) / safe_t2)
        diag = np.where(small, 1.0 - t2 / 2.0, ct)
    else:
        ct, st = np.cos(t), np.sin(t)
        a_v, a_w = st / t, (1.0 - ct) / t2
        beta, diag = (1.0 - a_v) / t2, ct
    awx, awy, awz = a_w * wx, a_w * wy, a_w * wz
    svx, svy, svz = a_v * wx, a_v * wy, a_v * wz
    k = beta * (wx * vx + wy * vy + wz * vz)
    out = np.empty((16, xi.shape[0]))
    out[0], out[1], out[2] = diag + awx * wx, awx * wy - svz, awx * wz + svy
    out[4], out[5], out[6] = awy * wx + svz, diag + awy * wy, awy * wz - svx
    out[8], out[9], out[10] = awz * wx - svy, awz * wy + svx, diag + awz * wz
    out[3] = a_v * vx + (awy * vz - awz * vy) + k * wx
    out[7] = a_v * vy + (awz * vx - awx * vz) + k * wy
    out[11] = a_v * vz + (awx * vy - awy * vx) + k * wz
    out[12:15], out[15] = 0.0, 1.0
    return out.T.reshape(-1, 4, 4)


def exp6_rt(twists: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`exp6` as its rotations (N x 3 x 3) and translations (N x 3), each contiguous."""
    M = exp6(twists)
    return np.ascontiguousarray(M[:, :3, :3]), np.ascontiguousarray(M[:, :3, 3])


def pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """N homogeneous matrices (N x 4 x 4) from rotations (N x 3 x 3) and translations (N x 3)."""
    out = np.zeros((R.shape[0], 4, 4))
    out[:, :3, :3], out[:, :3, 3], out[:, 3, 3] = R, t, 1.0
    return out


def inverse(M: np.ndarray) -> np.ndarray:
    """The inverses (N x 4 x 4) of N rigid transforms: ``[R^T, -R^T t]``."""
    Rt = np.swapaxes(M[:, :3, :3], 1, 2)
    out = np.empty_like(M)
    out[:, :3, :3] = Rt
    out[:, :3, 3] = -np.einsum("nij,nj->ni", Rt, M[:, :3, 3])
    out[:, 3] = (0.0, 0.0, 0.0, 1.0)
    return out
