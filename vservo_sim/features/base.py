"""The common shape of every visual feature (paper §2).

A primitive is defined in the object frame. For a pose ``cMo`` it has

- ``project(cMo) -> s`` (shape ``(k,)``), its image parameters in normalized coordinates;
- ``terms(cMo) -> dict``: the 3D terms its interaction matrix needs beyond ``s`` (a depth, a plane
  ``1/z = aX + bY + c``, the lambdas of Eq. 9, ...);
- ``interaction_from(s, **terms) -> L`` (shape ``(k, 6)``), the interaction matrix from image
  features plus those 3D terms: what a controller that does not know ``cMo`` uses;
- ``interaction(cMo) = interaction_from(project(cMo), **terms(cMo))``.

Columns of ``L`` are ``(vx, vy, vz, wx, wy, wz)`` of the camera's own twist in the camera frame, so that
``s_dot = L T_S`` for a static target (Eq. 3 with ``T_T = 0``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from ..geometry import as_matrix

__all__ = ["DegenerateGeometryError", "Feature", "wrap_angle", "to_camera", "unit_vector"]


class DegenerateGeometryError(ValueError):
    """The primitive has no well-defined image (or interaction matrix) at this pose; the message says why."""


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to (-pi, pi]."""
    w = np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2.0 * np.pi)
    return float(w) if np.ndim(w) == 0 else w


def unit_vector(v, what: str) -> np.ndarray:
    """``v / |v|`` as a float 3-vector; a zero or non-finite ``v`` raises, naming ``what``."""
    u = np.asarray(v, dtype=float).reshape(3)
    norm = float(np.linalg.norm(u))
    if not (norm > 0.0 and math.isfinite(norm)):
        raise DegenerateGeometryError(f"{what} {u.tolist()} is zero or not finite")
    return u / norm


def to_camera(cMo: np.ndarray, p: np.ndarray) -> np.ndarray:
    """A point of the object frame, in the camera frame."""
    M = as_matrix(cMo)
    return M[:3, :3] @ p + M[:3, 3]


class Feature(ABC):
    """A geometric primitive with its image features ``s`` and interaction matrix ``L``."""

    #: Short type name used in scenario files (``"point"``, ``"line"``, ...).
    kind: ClassVar[str] = ""
    #: Names of the components of ``s``, in order.
    labels: ClassVar[tuple[str, ...]] = ()
    #: Which components of ``s`` are angles (their errors are wrapped to (-pi, pi]).
    angles: ClassVar[tuple[bool, ...]] = ()

    @property
    def size(self) -> int:
        """Number of components of ``s``."""
        return len(self.labels)

    @property
    def angle_mask(self) -> np.ndarray:
        return np.array(self.angles, dtype=bool)

    @abstractmethod
    def project(self, cMo: np.ndarray) -> np.ndarray:
        """The image features ``s`` for the pose ``cMo``."""

    @abstractmethod
    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        """The 3D terms that :meth:`interaction_from` needs, at pose ``cMo``."""

    @abstractmethod
    def interaction_from(self, s: np.ndarray, **terms: Any) -> np.ndarray:
        """The interaction matrix ``L`` (k x 6) from image features ``s`` and 3D ``terms``."""

    def interaction(self, cMo: np.ndarray) -> np.ndarray:
        """The interaction matrix ``L`` (k x 6) at pose ``cMo``."""
        cMo = as_matrix(cMo)
        return self.interaction_from(self.project(cMo), **self.terms(cMo))

    def error(self, s: np.ndarray, s_d: np.ndarray) -> np.ndarray:
        """``s - s_d`` with angle components wrapped to (-pi, pi]."""
        e = np.asarray(s, dtype=float) - np.asarray(s_d, dtype=float)
        mask = self.angle_mask
        if mask.any():
            e[mask] = wrap_angle(e[mask])
        return e

    def describe(self) -> str:
        """One line for reports."""
        return f"{self.kind}"
