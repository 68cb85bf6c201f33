"""SE(3) for N poses at once: the exponential of N twists and N camera-from-world inversions.

``exp6`` follows Pinocchio's closed form (Rodrigues for the rotation, ``V(omega) v`` for the translation, with
its second-order Taylor expansions below ``theta = TAYLOR_THETA``), so that a batched run integrates
``wMc <- wMc exp(T_S dt)`` as :class:`~vservo_sim.sim.ideal.IdealPlant` does with ``pinocchio.exp6``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["exp6", "inverse", "TAYLOR_THETA"]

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
    v, w = xi[:, :3], xi[:, 3:]
    t2 = np.einsum("ij,ij->i", w, w)
    t = np.sqrt(t2)
    small = t < TAYLOR_THETA
    safe_t = np.where(small, 1.0, t)
    safe_t2 = np.where(small, 1.0, t2)
    ct, st = np.cos(t), np.sin(t)
    a_v = np.where(small, 1.0 - t2 / 6.0, st / safe_t)
    a_wxv = np.where(small, 0.5 - t2 / 24.0, (1.0 - ct) / safe_t2)
    beta = np.where(small, 1.0 / 6.0 - t2 / 120.0, (1.0 - a_v) / safe_t2)
    diag = np.where(small, 1.0 - t2 / 2.0, ct)
    n = xi.shape[0]
    M = np.zeros((n, 4, 4))
    wx, wy, wz = w[:, 0], w[:, 1], w[:, 2]
    R = M[:, :3, :3]
    R[:] = a_wxv[:, None, None] * (w[:, :, None] * w[:, None, :])
    R[:, 0, 0] += diag
    R[:, 1, 1] += diag
    R[:, 2, 2] += diag
    R[:, 0, 1] -= a_v * wz
    R[:, 0, 2] += a_v * wy
    R[:, 1, 0] += a_v * wz
    R[:, 1, 2] -= a_v * wx
    R[:, 2, 0] -= a_v * wy
    R[:, 2, 1] += a_v * wx
    wdv = np.einsum("ij,ij->i", w, v)
    M[:, :3, 3] = a_v[:, None] * v + a_wxv[:, None] * np.cross(w, v) + (beta * wdv)[:, None] * w
    M[:, 3, 3] = 1.0
    return M


def inverse(M: np.ndarray) -> np.ndarray:
    """The inverses (N x 4 x 4) of N rigid transforms: ``[R^T, -R^T t]``."""
    Rt = np.swapaxes(M[:, :3, :3], 1, 2)
    out = np.zeros_like(M)
    out[:, :3, :3] = Rt
    out[:, :3, 3] = -np.einsum("nij,nj->ni", Rt, M[:, :3, 3])
    out[:, 3, 3] = 1.0
    return out
