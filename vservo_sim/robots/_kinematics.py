"""Kinematic derivatives of a Pinocchio model that the resolved-rate control needs beyond the Jacobian."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["frame_jacobian_dq"]


def frame_jacobian_dq(model: pin.Model, data: pin.Data, q: np.ndarray, fid: int) -> np.ndarray:
    """``dJ/dq_i`` (n x 6 x n) of the ``LOCAL`` Jacobian of frame ``fid`` at ``q``: the Jacobian's time variation
    (``pin.getFrameJacobianTimeVariation``) for the unit velocity of each joint."""
    n = int(model.nv)
    out = np.empty((n, 6, n))
    v = np.zeros(n)
    for i in range(n):
        v[:] = 0.0
        v[i] = 1.0
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        out[i] = pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL)
    return out
