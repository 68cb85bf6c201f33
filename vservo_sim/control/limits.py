"""Velocity limits kept by scaling a whole vector: the direction is kept, only the speed drops."""

from __future__ import annotations

import numpy as np

__all__ = ["scale_to_limits"]


def scale_to_limits(x: np.ndarray, x_max: np.ndarray) -> tuple[np.ndarray, bool]:
    """``x`` scaled as a whole so that ``|x_i| <= x_max_i``, and whether it had to be."""
    ratio = float(np.max(np.abs(x) / x_max))
    if ratio > 1.0:
        return x / ratio, True
    return x, False
