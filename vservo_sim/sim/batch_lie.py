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
    wx, wy, wz, vx, vy, vz, a_v, a_w, beta, diag = _coefficients(xi)
    R, p = _rt(wx, wy, wz, vx, vy, vz, a_v, a_w, beta, diag)
    out = np.zeros((xi.shape[0], 4, 4))
    out[:, :3, :3], out[:, :3, 3], out[:, 3, 3] = R, p, 1.0
    return out


def _coefficients(xi: np.ndarray) -> tuple[np.ndarray, ...]:
    """The twists' components and the coefficients of the closed form (Taylor expansions near theta = 0)."""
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
    return wx, wy, wz, vx, vy, vz, a_v, a_w, beta, diag


def _rt(wx, wy, wz, vx, vy, vz, a_v, a_w, beta, diag) -> tuple[np.ndarray, np.ndarray]:
    """Rotations and translations of the closed form, each built contiguous in one pass."""
    awx, awy, awz = a_w * wx, a_w * wy, a_w * wz
    svx, svy, svz = a_v * wx, a_v * wy, a_v * wz
    k = beta * (wx * vx + wy * vy + wz * vz)
    R = np.stack([
        diag + awx * wx, awx * wy - svz, awx * wz + svy,
        awy * wx + svz, diag + awy * wy, awy * wz - svx,
        awz * wx - svy, awz * wy + svx, diag + awz * wz,
    ], axis=1).reshape(-1, 3, 3)
    p = np.stack([
        a_v * vx + (awy * vz - awz * vy) + k * wx,
        a_v * vy + (awz * vx - awx * vz) + k * wy,
        a_v * vz + (awx * vy - awy * vx) + k * wz,
    ], axis=1)
    return R, p


def exp6_rt(twists: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`exp6` as its rotations (N x 3 x 3) and translations (N x 3), each contiguous."""
    return _rt(*_coefficients(np.asarray(twists, dtype=float)))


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
