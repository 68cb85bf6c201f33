"""SE(3) for N poses at once: the exponential of N twists, its action on N poses, N camera-from-world inversions.

``exp6`` follows Pinocchio's closed form (Rodrigues for the rotation, ``V(omega) v`` for the translation, with
its second-order Taylor expansions below ``theta = TAYLOR_THETA``), so that a batched run integrates
``wMc <- wMc exp(T_S dt)`` as :class:`~vservo_sim.sim.ideal.IdealPlant` does with ``pinocchio.exp6``.

The batch keeps N poses as the rows of their top three lines, ``P[i, j, m] = cMo_m[i, j]`` (3 x 4 x N, struct
of arrays): every entry is one contiguous vector over the runs, so that the exponential and the composition are
a few whole-vector operations, and one stacked product applies N poses to fixed points (:func:`rows`,
:func:`pose` convert from and to N x 4 x 4 matrices).
"""

from __future__ import annotations

import numpy as np

__all__ = ["exp6", "exp_rows", "compose", "rows", "pose", "inverse", "TAYLOR_THETA"]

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
    return pose(exp_rows(np.asarray(twists, dtype=float).T))


def _coefficients(xi: np.ndarray) -> tuple[np.ndarray, ...]:
    """The linear and angular parts of N twists given as rows (6 x N), each as rows ``(x, y, z, x, y)`` (so that
    rows 1:4 and 2:5 are the cyclic shifts a cross product needs), and the coefficients of the closed form
    (Taylor expansions near theta = 0)."""
    X = np.empty((10, xi.shape[1]))
    X[0:3], X[3:5], X[5:8], X[8:10] = xi[0:3], xi[0:2], xi[3:6], xi[3:5]
    v, w = X[:5], X[5:]
    wx, wy, wz = w[0], w[1], w[2]
    t2 = wx * wx + wy * wy + wz * wz
    t = np.sqrt(t2)
    if t.min(initial=np.inf) < TAYLOR_THETA:  # some small rotations (a NaN goes on to the closed form)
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


def exp_rows(xi: np.ndarray) -> np.ndarray:
    """The top rows ``[R | p]`` of :func:`exp6` (3 x 4 x N) for N twists given as rows (6 x N).

    ``R = diag I + a_w w w^T + a_v [w]x`` and ``p = a_v v + a_w w x v + beta (w . v) w``, with the
    coefficients of :func:`_coefficients` (the products and sums in Pinocchio's order).
    """
    v5, w5, a_v, a_w, beta, diag = _coefficients(xi)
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
    return B


def compose(E: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``E_m P_m`` for N pairs of rigid transforms given as rows (3 x 4 x N each): ``[R_E R_P | R_E t_P + t_E]``."""
    out = np.empty_like(P)
    tmp = np.empty(P.shape[1:])
    for i in range(3):
        o = out[i]
        np.multiply(E[i, 0], P[0], out=o)
        np.multiply(E[i, 1], P[1], out=tmp)
        o += tmp
        np.multiply(E[i, 2], P[2], out=tmp)
        o += tmp
    out[:, 3] += E[:, 3]
    return out


def rows(M: np.ndarray) -> np.ndarray:
    """The rows (3 x 4 x N, contiguous) of N homogeneous matrices (N x 4 x 4)."""
    return np.ascontiguousarray(np.asarray(M, dtype=float)[:, :3].transpose(1, 2, 0))


def pose(P: np.ndarray) -> np.ndarray:
    """N homogeneous matrices (N x 4 x 4) from their rows (3 x 4 x N)."""
    out = np.zeros((P.shape[2], 4, 4))
    out[:, :3], out[:, 3, 3] = P.transpose(2, 0, 1), 1.0
    return out


def inverse(M: np.ndarray) -> np.ndarray:
    """The inverses (N x 4 x 4) of N rigid transforms: ``[R^T, -R^T t]``."""
    Rt = np.swapaxes(M[:, :3, :3], 1, 2)
    out = np.empty_like(M)
    out[:, :3, :3] = Rt
    out[:, :3, 3] = -np.einsum("nij,nj->ni", Rt, M[:, :3, 3])
    out[:, 3] = (0.0, 0.0, 0.0, 1.0)
    return out
