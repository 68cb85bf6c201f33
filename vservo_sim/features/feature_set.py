"""A stack of features with their desired values (the ``s`` and ``s_d`` of Eq. 43)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..geometry import as_matrix, wrap_angle
from .base import DegenerateGeometryError, Feature
from .point import MIN_DEPTH, Point

__all__ = ["FeatureSet"]


class FeatureSet:
    """Several features stacked: ``s = (s_1, ..., s_p)``, ``L = [L_1; ...; L_p]``.

    Args:
        features: the primitives, in stacking order.
        s_d: optional desired features (or use :meth:`set_desired_pose`).
    """

    def __init__(self, features: Sequence[Feature], s_d: np.ndarray | None = None) -> None:
        if not features:
            raise ValueError("a FeatureSet needs at least one feature")
        self.features: list[Feature] = list(features)
        self.slices: list[slice] = []
        i = 0
        for f in self.features:
            self.slices.append(slice(i, i + f.size))
            i += f.size
        self.size = i
        self.angle_mask = np.concatenate([f.angle_mask for f in self.features])
        self.labels: list[str] = []
        for k, f in enumerate(self.features):
            self.labels += [f"{f.kind}{k}.{lab}" for lab in f.labels]
        # a set made only of points gets its terms and L in one vectorised step (same values as per point)
        only_points = all(type(f) is Point for f in self.features)
        self._xyz = np.stack([f.xyz for f in self.features], axis=1) if only_points else None
        self.s_d: np.ndarray | None = None
        if s_d is not None:
            self.set_desired(s_d)

    def set_desired(self, s_d: np.ndarray) -> None:
        s_d = np.asarray(s_d, dtype=float).reshape(-1)
        if s_d.shape != (self.size,):
            raise ValueError(f"desired features: expected {self.size} values ({self.labels}), got {s_d.size}")
        self.s_d = s_d

    def set_desired_pose(self, cdMo: np.ndarray) -> None:
        """Set ``s_d`` to the features seen from the desired pose ``cdMo``."""
        self.s_d = self.project(cdMo)

    def project(self, cMo: np.ndarray) -> np.ndarray:
        cMo = as_matrix(cMo)
        return np.concatenate([f.project(cMo) for f in self.features])

    def terms(self, cMo: np.ndarray) -> list[dict[str, Any]]:
        cMo = as_matrix(cMo)
        if self._xyz is not None:
            z = cMo[2, :3] @ self._xyz + cMo[2, 3]
            return [{"z": zi} for zi in z.tolist()]
        return [f.terms(cMo) for f in self.features]

    def interaction_from(self, s: np.ndarray, terms: Sequence[dict[str, Any]]) -> np.ndarray:
        if self._xyz is not None:
            return _points_interaction(s, terms)
        return np.vstack([f.interaction_from(s[sl], **t) for f, sl, t in zip(self.features, self.slices, terms)])

    def interaction(self, cMo: np.ndarray) -> np.ndarray:
        cMo = as_matrix(cMo)
        return np.vstack([f.interaction(cMo) for f in self.features])

    def error(self, s: np.ndarray, s_d: np.ndarray | None = None) -> np.ndarray:
        """``s - s_d`` with the angle components wrapped to (-pi, pi]."""
        if s_d is None:
            if self.s_d is None:
                raise ValueError("no desired features set: call set_desired or set_desired_pose first")
            s_d = self.s_d
        e = np.asarray(s, dtype=float) - s_d
        if self.angle_mask.any():
            m = self.angle_mask
            e[m] = wrap_angle(e[m])
        return e

    def __len__(self) -> int:
        return self.size


def _points_interaction(s: np.ndarray, terms: Sequence[dict[str, Any]]) -> np.ndarray:
    """Eq. 5 for n points at once: ``s = (X_1, Y_1, ..., X_n, Y_n)`` and each point's depth ``z`` in ``terms``.

    The same values as stacking :func:`point_interaction` per point, in scalar arithmetic (for 4 points the
    per-point calls cost more than the algebra).

    Raises:
        DegenerateGeometryError: a depth is not beyond ``MIN_DEPTH`` (as :func:`point_interaction` does).
    """
    v = s.tolist() if isinstance(s, np.ndarray) else [float(x) for x in s]
    flat: list[float] = []  # the two rows of each point, one flat list (one conversion, no nested shapes)
    for i, t in enumerate(terms):
        X, Y, z = v[2 * i], v[2 * i + 1], t["z"]
        if not z > MIN_DEPTH:
            raise DegenerateGeometryError(f"point depth z={z:g} m: the point is on or behind the image plane")
        iz = 1.0 / z
        XY = X * Y
        flat += (-iz, 0.0, X * iz, XY, -1.0 - X * X, Y, 0.0, -iz, Y * iz, 1.0 + Y * Y, -XY, -X)
    return np.array(flat).reshape(-1, 6)
