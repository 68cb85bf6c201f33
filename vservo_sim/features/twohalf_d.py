"""The 2½-D visual servoing features (Malis, Chaumette & Boudet, IEEE T-RA 1999): one image point, the log of
its depth ratio, and the rotation to the desired pose.

``s = (X, Y, log(Z / Z*), theta u(c*Rc))``: the image ``(X, Y)`` (Eq. 4) and depth ``Z`` of a reference point of
the target, ``Z*`` its depth at the desired pose, and ``theta u`` of the camera's rotation relative to the
desired pose (as :mod:`.pose`). With ``L``'s columns the camera twist ``(v, omega)`` in its own frame
(Malis et al. 1999 Eqs. 9-11; Chaumette & Hutchinson 2006 Part II, §II-A):

.. math::
    L = \\begin{bmatrix} L_{(X, Y)} \\\\ 0 \\;\\; 0 \\;\\; -1/Z \\;\\; -Y \\;\\; X \\;\\; 0 \\\\
        0 \\;\\; L_{\\theta u} \\end{bmatrix},

``L_(X, Y)``: Eq. 5 at depth ``Z = Z* exp(log(Z / Z*))``, ``L_theta u``: :func:`.pose.thetau_interaction`.
It is upper block-triangular: the rotation is controlled apart from the translation, and the reference point
goes to its desired image along a straight line where ``T_S = -lambda L^+ e`` (its rows give
``d(X, Y)/dt = -lambda (X - X*, Y - Y*)``).

``L`` needs only ``s`` and ``Z*`` (no 3D terms). Where it comes from: the image measures the target's points
(:class:`.pose.ModelPoints`); ``(X, Y)`` is the reference point measured, the depth ratio and ``theta u`` come
from the pose estimated from all points (:func:`.pose.pose_from_points`), in place of the paper's homography.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

import numpy as np
import pinocchio as pin
from pydantic import Field

from ..geometry import as_matrix, inverse, thetau
from ..values import Vec3
from .base import DegenerateGeometryError, Feature
from .point import MIN_DEPTH, point_interaction
from .pose import FromModelPoints, ModelPoints, estimated_noise_sigma, pose_from_points, thetau_interaction
from .target import TargetModel

__all__ = ["TwoHalfD"]


class TwoHalfD(FromModelPoints):
    """``s = (X, Y, log(Z/Z*), theta u(c*Rc))`` of the reference point ``points[reference]`` (module docstring)."""

    kind: ClassVar[str] = "twohalf_d"
    labels: ClassVar[tuple[str, ...]] = ("X", "Y", "logZ", "tux", "tuy", "tuz")
    angles: ClassVar[tuple[bool, ...]] = (False, False, False, True, True, True)
    dims: ClassVar[tuple[int, ...]] = (1, 1, 0, 0, 0, 0)

    def __init__(self, points, reference: int = 0) -> None:
        self.model = ModelPoints(points)
        n = self.model.xyz.shape[1]
        if not 0 <= reference < n:
            raise ValueError(f"reference point {reference} is not one of the {n} points (0 to {n - 1})")
        self.reference = int(reference)
        self.p = self.model.xyz[:, self.reference].copy()
        self.cdMo: np.ndarray | None = None
        self.Z_d = np.nan

    def at_desired_pose(self, cdMo: np.ndarray) -> None:
        self.cdMo = as_matrix(cdMo).copy()
        self.Z_d = float(self.cdMo[2, :3] @ self.p + self.cdMo[2, 3])
        if not self.Z_d > MIN_DEPTH:
            raise DegenerateGeometryError(f"the reference point has depth {self.Z_d:g} m at the desired pose")

    def _desired(self) -> np.ndarray:
        if self.cdMo is None:
            raise DegenerateGeometryError("2½-D features are relative to the desired pose: give it as cMo")
        return self.cdMo

    def project(self, cMo: np.ndarray) -> np.ndarray:
        cMo = as_matrix(cMo)
        cdMc = self._desired() @ inverse(cMo)
        x, y, z = cMo[:3, :3] @ self.p + cMo[:3, 3]
        if not z > MIN_DEPTH:
            raise DegenerateGeometryError(f"the reference point {self.p.tolist()} has depth z={z:g} m")
        return np.concatenate([[x / z, y / z, np.log(z / self.Z_d)], thetau(cdMc)])

    def pose_of(self, s: np.ndarray) -> np.ndarray:
        """The pose ``cMo`` that has the values ``s``: ``cRo = cRc* c*Ro``, the reference point at ``Z (X, Y, 1)``."""
        s = np.asarray(s, dtype=float)
        cdMo = self._desired()
        cMo = np.eye(4)
        cMo[:3, :3] = np.array(pin.exp3(s[3:6])).T @ cdMo[:3, :3]
        Z = self.Z_d * np.exp(s[2])
        cMo[:3, 3] = Z * np.array([s[0], s[1], 1.0]) - cMo[:3, :3] @ self.p
        return cMo

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        """None (``L`` is a function of ``s``); raises without a desired pose, as :meth:`project` would."""
        self._desired()
        return {}

    def interaction_from(self, s: np.ndarray) -> np.ndarray:
        """Malis et al. 1999 Eqs. 9-11 from ``s`` and ``Z*``."""
        s = np.asarray(s, dtype=float)
        X, Y = float(s[0]), float(s[1])
        Z = self.Z_d * float(np.exp(s[2]))
        L = np.zeros((6, 6))
        L[0:2] = point_interaction(X, Y, Z)
        L[2] = (0.0, 0.0, -1.0 / Z, -Y, X, 0.0)
        L[3:, 3:] = thetau_interaction(s[3:6])
        return L

    def from_measured(self, s_m: np.ndarray) -> np.ndarray:
        """The reference point as measured; the depth ratio and rotation of the pose estimated from all points."""
        s_m = np.asarray(s_m, dtype=float)
        s = self.project(pose_from_points(self.model, s_m))
        s[0:2] = s_m[2 * self.reference : 2 * self.reference + 2]
        return s

    def noise_sigma(self, s: np.ndarray, sigma) -> np.ndarray:
        """First order (:func:`.pose.estimated_noise_sigma`); ``sigma`` itself on the measured ``(X, Y)``."""
        out = estimated_noise_sigma(self, s, sigma)
        out[..., :2] = np.broadcast_to(np.asarray(sigma, dtype=float), out[..., :2].shape)
        return out

    def describe(self) -> str:
        return f"2½-D (point {self.reference}, log Z/Z*, theta u) from {self.model.describe()}"


# -- the scenario file's target: type = "twohalf_d" ---------------------------------------------------------


class TwoHalfDTarget(TargetModel):
    type: Literal["twohalf_d"]
    points: Annotated[list[Vec3], Field(min_length=4, max_length=1000)] = Field(
        description="the target's points in the object frame (m): the image measures them; the depth ratio and "
        "rotation come from the pose estimated from them (4 or more coplanar, or 6 or more)"
    )
    reference: Annotated[int, Field(ge=0, le=999)] = Field(
        default=0, description="which of the points is the image point (X, Y) and gives the depth ratio"
    )

    def build(self) -> list[Feature]:
        return [TwoHalfD(np.asarray(self.points), self.reference)]
