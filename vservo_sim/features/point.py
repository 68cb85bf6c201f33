"""Image point (paper §2.2.1, Eqs. 4-5)."""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from ..geometry import as_matrix
from ..values import Vec3
from .base import DegenerateGeometryError, Feature
from .shapes import ImagePoint, ImageShape, Solid, SolidPoint, xyz
from .target import TargetModel

__all__ = ["Point", "point_interaction"]

#: Smallest depth (m) in front of the image plane that is accepted.
MIN_DEPTH = 1e-9


def point_interaction(X: float, Y: float, z: float) -> np.ndarray:
    """Interaction matrix of an image point (Eq. 5; its two rows are ``L_X`` and ``L_Y``).

    Raises:
        DegenerateGeometryError: ``z <= 0`` (the point is on or behind the image plane).
    """
    if not z > MIN_DEPTH:
        raise DegenerateGeometryError(f"point depth z={z:g} m: the point is on or behind the image plane")
    iz = 1.0 / z
    return np.array(
        [
            [-iz, 0.0, X * iz, X * Y, -(1.0 + X * X), Y],
            [0.0, -iz, Y * iz, 1.0 + Y * Y, -X * Y, -X],
        ]
    )


class Point(Feature):
    """A 3D point ``xyz`` of the object frame, seen as ``s = (X, Y) = (x/z, y/z)`` (Eq. 4)."""

    kind: ClassVar[str] = "point"
    labels: ClassVar[tuple[str, ...]] = ("X", "Y")
    angles: ClassVar[tuple[bool, ...]] = (False, False)
    dims: ClassVar[tuple[int, ...]] = (1, 1)

    def __init__(self, xyz) -> None:
        self.xyz = np.asarray(xyz, dtype=float).reshape(3)

    def camera_point(self, cMo: np.ndarray) -> np.ndarray:
        M = as_matrix(cMo)
        return M[:3, :3] @ self.xyz + M[:3, 3]

    def project(self, cMo: np.ndarray) -> np.ndarray:
        x, y, z = self.camera_point(cMo)
        if not z > MIN_DEPTH:
            raise DegenerateGeometryError(
                f"point {self.xyz.tolist()} has depth z={z:g} m: it is on or behind the image plane"
            )
        return np.array([x / z, y / z])

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        return {"z": float(self.camera_point(cMo)[2])}

    def interaction_from(self, s: np.ndarray, *, z: float) -> np.ndarray:
        """Eq. 5 from the measured ``(X, Y)`` and a depth ``z`` (m)."""
        return point_interaction(float(s[0]), float(s[1]), z)

    def shift_principal_point(self, s: np.ndarray, dX: float, dY: float) -> np.ndarray:
        """``(X - dX, Y - dY)``: the point is a position."""
        return np.array([float(s[0]) - dX, float(s[1]) - dY])

    def image_shapes(self, s: np.ndarray) -> list[ImageShape]:
        return [ImagePoint(float(s[0]), float(s[1]))]

    def solids(self) -> list[Solid]:
        return [SolidPoint(xyz(self.xyz))]

    def describe(self) -> str:
        return f"point at {np.round(self.xyz, 4).tolist()}"


# -- the scenario file's targets: type = "point", type = "points" --------------------------------------------


class PointTarget(TargetModel):
    type: Literal["point"]
    point: Vec3 = Field(description="the point, in the object frame (m)")

    def build(self) -> list[Feature]:
        return [Point(np.asarray(self.point))]


class PointsTarget(TargetModel):
    type: Literal["points"]
    points: Annotated[list[Vec3], Field(min_length=1, max_length=1000)] = Field(
        description="one point feature per entry, [[x, y, z], ...] (m)"
    )

    def build(self) -> list[Feature]:
        return [Point(np.asarray(p)) for p in self.points]
