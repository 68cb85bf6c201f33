"""How the image measures a target's points for a feature estimated from the pose (PBVS, 2½-D): each point as
a blob (:class:`.extractors.PointExtractor`), all of them or none."""

from __future__ import annotations

import numpy as np

from ..features.pose import ModelPoints
from ..pinhole.intrinsics import Intrinsics
from .extractors import Measurement, PointExtractor, Search

__all__ = ["ModelPointsExtractor"]


class ModelPointsExtractor:
    """The blob centre of every point near its prediction; lost with the first point that is."""

    measures = (ModelPoints,)
    what = "points"
    fit_checked = False

    def __init__(self) -> None:
        self._point = PointExtractor()

    def measure(self, pred: np.ndarray, search: Search) -> Measurement:
        out, residual = [], 0.0
        for j, p in enumerate(np.asarray(pred, dtype=float).reshape(-1, 2)):
            s, res, _, why = self._point.measure(p, search)
            if s is None:
                return None, np.nan, np.nan, f"point {j}: {why}"
            out.append(s)
            residual = max(residual, res)
        return np.concatenate(out), residual, 1.0, ""

    def plausible(self, pred: np.ndarray) -> bool:
        return True

    def errors(self, m: np.ndarray, e: np.ndarray, K: Intrinsics) -> dict[str, np.ndarray]:
        n = m.shape[-1] // 2
        px = [self._point.errors(m[..., 2 * j : 2 * j + 2], e[..., 2 * j : 2 * j + 2], K)["XY_px"] for j in range(n)]
        return {"XY_px": np.max(px, axis=0)}
