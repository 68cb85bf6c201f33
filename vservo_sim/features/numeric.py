"""Numerical interaction matrices: the finite-difference reference every closed form is checked against."""

from __future__ import annotations

import numpy as np

from ..geometry import as_matrix, move_camera
from .base import Feature

__all__ = ["numerical_interaction"]


def numerical_interaction(feature: Feature, cMo: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central finite difference of ``feature.project`` under camera motion.

    Column j is ``(s(exp(-h e_j) cMo) - s(exp(h e_j) cMo)) / 2h`` with the camera moved along the unit
    twist ``e_j`` by the SE(3) exponential map, so that ``s_dot = L T_S``. Angle components are
    differenced with wrapping.
    """
    cMo = as_matrix(cMo)
    L = np.empty((feature.size, 6))
    for j in range(6):
        xi = np.zeros(6)
        xi[j] = 1.0
        s_plus = feature.project(move_camera(cMo, xi, h))
        s_minus = feature.project(move_camera(cMo, xi, -h))
        L[:, j] = feature.error(s_plus, s_minus) / (2.0 * h)
    return L
