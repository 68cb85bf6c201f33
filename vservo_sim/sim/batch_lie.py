"""SE(3) for N poses at once: the exponential of N twists, its action on N poses, N camera-from-world inversions.

``exp6`` follows Pinocchio's closed form (Rodrigues for the rotation, ``V(omega) v`` for the translation, with
its second-order Taylor expansions below ``theta = TAYLOR_THETA``), so that a batched run integrates
``wMc <- wMc exp(T_S dt)`` as :class:`~vservo_sim.sim.ideal.IdealPlant` does with ``pinocchio.exp6``.

Poses are kept as their top three rows ``[R | t]`` (N x 3 x 4, contiguous): one matrix product applies them to
homogeneous points, and one stacked product composes them (:func:`compose`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["exp6", "exp34", "compose", "inverse", "pose", "TAYLOR_THETA"]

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
    return pose(exp34(twists))


def _coefficients(xi: np.ndarray) -> tuple[np.ndarray, ...]:
    """The twists' linear and angular parts, as rows ``(x, y, z, x, y)`` (5 x N each, struct of arrays, so that
    rows 1:4 and 2:5 are the cyclic shifts a cross product needs), and the coefficients of the closed form
    (Taylor expansions near theta = 0)."""
    X = np.empty((10, xi.shape[0]))
    Xt = xi.T
    X[0:3], X[3:5], X[5:8], X[8:10] = Xt[0:3], Xt[0:2], Xt[3:6], Xt[3:5]
    v, w = X[:5], X[5:]
    wx, wy, wz = w[0], w[1], w[2]
    t2 = wx * wx + wy * wy + wz * wz
    t = np.sqrt(t2)
    if t.min() < TAYLOR_THETA:  # some small rotations (a NaN goes on to the closed form)
        small = t < TAYLOR_THETA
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
    return v, w, a_v, a_w, beta, diag


def exp34(twists: np.ndarray) -> np.ndarray:
    """The top rows ``[R | p]`` (N x 3 x 4) of :func:`exp6`, built as 12 contiguous rows then transposed once.

    ``R = diag I + a_w w w^T + a_v [w]x`` and ``p = a_v v + a_w w x v + beta (w . v) w``, with the
    coefficients of :func:`_coefficients` (the products and sums in Pinocchio's order).
    """
    v5, w5, a_v, a_w, beta, diag = _coefficients(np.asarray(twists, dtype=float))
    v, w = v5[:3], w5[:3]
    N = v.shape[1]
    B = np.empty((3, 4, N))  # B[i, j] is entry (i, j) of [R | p] for the N twists
    aw = a_w * w5  # (a_w w) as rows x, y, z, x, y
    np.multiply(aw[:3, None], w[None], out=B[:, :3])  # a_w w_i w_j
    Bf = B.reshape(12, N)
    np.add(Bf[0:11:5], diag, out=Bf[0:11:5])  # the diagonal (rows 0, 5, 10)
    svx, svy, svz = a_v * w[0], a_v * w[1], a_v * w[2]
    B[0, 1] -= svz
    B[0, 2] += svy
    B[1, 0] += svz
    B[1, 2] -= svx
    B[2, 0] -= svy
    B[2, 1] += svx
    p = B[:, 3]
    np.multiply(aw[1:4], v5[2:5], out=p)  # a_w w x v: (awy vz - awz vy, awz vx - awx vz, awx vy - awy vx)
    p -= aw[2:5] * v5[1:4]
    p += a_v * v  # (a_v v + a_w w x v, in either order of the sum)
    p += beta * (w[0] * v[0] + w[1] * v[1] + w[2] * v[2]) * w
    return np.ascontiguousarray(Bf.T).reshape(N, 3, 4)


def compose(E: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``E_m P_m`` for N pairs of rigid transforms given as top rows (N x 3 x 4 each): ``[R_E R_P | R_E t_P + t_E]``."""
    out = E[:, :, :3] @ P
    out[:, :, 3] += E[:, :, 3]
    return out


def pose(P: np.ndarray) -> np.ndarray:
    """N homogeneous matrices (N x 4 x 4) from their top rows ``[R | t]`` (N x 3 x 4)."""
    out = np.zeros((P.shape[0], 4, 4))
    out[:, :3], out[:, 3, 3] = P, 1.0
    return out


def inverse(M: np.ndarray) -> np.ndarray:
    """The inverses (N x 4 x 4) of N rigid transforms: ``[R^T, -R^T t]``."""
    Rt = np.swapaxes(M[:, :3, :3], 1, 2)
    out = np.empty_like(M)
    out[:, :3, :3] = Rt
    out[:, :3, 3] = -np.einsum("nij,nj->ni", Rt, M[:, :3, 3])
    out[:, 3] = (0.0, 0.0, 0.0, 1.0)
    return out
