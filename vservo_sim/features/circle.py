"""3D circle seen as an image ellipse by its moments (paper §2.2.4, Eqs. 10-15)."""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from ..geometry import as_matrix
from ..values import Direction, _Round
from .base import DegenerateGeometryError, Feature
from .ellipse import ELLIPSE_DIMS, ELLIPSE_LABELS, ellipse_interaction, shift_centre
from .shapes import ImageShape, Solid, SolidCircle, conic_of_moments, xyz
from .target import TargetModel

__all__ = ["Circle"]

#: Smallest depth (m) of the circle's nearest point that is accepted (as for points).
MIN_DEPTH = 1e-9
#: Largest ``|n . x0| / |x0|`` at which the circle's plane counts as passing through the optical centre.
EDGE_ON_TOL = 1e-9


class Circle(Feature):
    """A circle of the object frame: ``center``, unit ``normal`` of its plane and ``radius`` (m) (Eq. 10).

    Its image is the ellipse ``s = (Xc, Yc, mu20, mu11, mu02)`` (Eqs. 11-14): the moments of the conic of
    Eq. 12 with the coefficients of Eq. 13 (computed through the dual conic, see :meth:`project`). The 3D
    terms of ``L`` (Eq. 15) are the circle's plane ``1/z = aX + bY + c`` with ``(a, b, c) = n / (n . x0)``
    in the camera frame (after Eq. 13).

    Raises:
        DegenerateGeometryError: ``radius <= 0`` or a null ``normal``; at a pose, the circle seen edge-on
            (its plane through the optical centre) or crossing / behind the image plane.
    """

    kind: ClassVar[str] = "circle"
    labels: ClassVar[tuple[str, ...]] = ELLIPSE_LABELS
    angles: ClassVar[tuple[bool, ...]] = (False,) * 5
    dims: ClassVar[tuple[int, ...]] = ELLIPSE_DIMS

    def __init__(self, center, normal, radius: float) -> None:
        self.center = np.asarray(center, dtype=float).reshape(3)
        n = np.asarray(normal, dtype=float).reshape(3)
        norm = float(np.linalg.norm(n))
        if not norm > 1e-12:
            raise DegenerateGeometryError(f"circle normal {n.tolist()} is null: the circle has no plane")
        self.normal = n / norm
        self.radius = float(radius)
        if not self.radius > 0.0:
            raise DegenerateGeometryError(f"circle radius must be > 0 m, got {self.radius:g}")

    def camera_geometry(self, cMo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centre ``x0`` and unit normal ``n`` of the circle in the camera frame."""
        M = as_matrix(cMo)
        R = M[:3, :3]
        return R @ self.center + M[:3, 3], R @ self.normal

    def _plane(self, x0: np.ndarray, n: np.ndarray) -> tuple[float, float, float]:
        """``(a, b, c)`` of the plane ``1/z = aX + bY + c``, after checking the circle has an elliptic image."""
        # Lowest depth on the circle: z0 - r |e_z projected on the plane| (the image is an ellipse iff > 0).
        z_min = x0[2] - self.radius * math.sqrt(max(0.0, 1.0 - n[2] * n[2]))
        if not z_min > MIN_DEPTH:
            raise DegenerateGeometryError(
                f"circle crosses or is behind the image plane (its nearest point has depth z={z_min:.3g} m): "
                "its image is not an ellipse"
            )
        d = float(n @ x0)
        if abs(d) <= EDGE_ON_TOL * math.sqrt(float(x0 @ x0)):
            raise DegenerateGeometryError(
                "circle seen edge-on: its plane passes through the optical centre (its image is a segment)"
            )
        return n[0] / d, n[1] / d, n[2] / d

    def project(self, cMo: np.ndarray) -> np.ndarray:
        """``(Xc, Yc, mu20, mu11, mu02)`` of the circle's image (the ellipse of Eqs. 11-14).

        Computed from the dual image conic ``C* = r^2 (I - n n^T) - x0 x0^T`` (the circle's dual conic
        carried by the plane-to-image homography ``[u v x0]``), which equals Eq. 13's conic but keeps its
        precision near edge-on views: with ``m = (nx, ny)``, ``q = (x0, y0)`` and
        ``w = z0^2 - r^2 |m|^2 > 0``,
        ``Xc = (q z0 + r^2 nz m) / w`` and
        ``mu = r^2 / w^2 [w (I - m m^T) + |m|^2 q q^T + nz z0 (q m^T + m q^T) + r^2 nz^2 m m^T]``.
        """
        x0, n = self.camera_geometry(cMo)
        self._plane(x0, n)
        x, y, z = (float(v) for v in x0)
        nx, ny, nz = (float(v) for v in n)
        r2 = self.radius**2
        m2 = nx * nx + ny * ny
        sm = math.sqrt(m2)
        w = (z - self.radius * sm) * (z + self.radius * sm)
        f = r2 / (w * w)
        g = nz * z
        h = r2 * nz * nz
        return np.array(
            [
                (x * z + r2 * nz * nx) / w,
                (y * z + r2 * nz * ny) / w,
                f * (w * (1.0 - nx * nx) + m2 * x * x + 2.0 * g * x * nx + h * nx * nx),
                f * (-w * nx * ny + m2 * x * y + g * (x * ny + y * nx) + h * nx * ny),
                f * (w * (1.0 - ny * ny) + m2 * y * y + 2.0 * g * y * ny + h * ny * ny),
            ]
        )

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        """The circle's plane ``1/z = aX + bY + c`` in the camera frame: ``{"a", "b", "c"}``."""
        a, b, c = self._plane(*self.camera_geometry(cMo))
        return {"a": float(a), "b": float(b), "c": float(c)}

    def interaction_from(self, s: np.ndarray, *, a: float, b: float, c: float) -> np.ndarray:
        """Eq. 15 from the measured moments ``s`` and the circle's plane ``(a, b, c)``."""
        return ellipse_interaction(s, a, b, c)

    def shift_principal_point(self, s: np.ndarray, dX: float, dY: float) -> np.ndarray:
        """The ellipse's centre shifts; its central moments do not (:func:`.ellipse.shift_centre`)."""
        return shift_centre(s, dX, dY)

    def image_shapes(self, s: np.ndarray) -> list[ImageShape]:
        return conic_of_moments(s)

    def solids(self) -> list[Solid]:
        """The circle in its plane."""
        return [SolidCircle(xyz(self.center), xyz(self.normal), self.radius)]

    def describe(self) -> str:
        return (
            f"circle at {np.round(self.center, 4).tolist()} normal {np.round(self.normal, 4).tolist()} "
            f"radius {self.radius:g}"
        )


# -- the scenario file's target: type = "circle" -------------------------------------------------------------


class CircleTarget(TargetModel, _Round):
    type: Literal["circle"]
    normal: Direction = Field(description="the normal of its plane")

    def build(self) -> list[Feature]:
        return [Circle(np.asarray(self.center), np.asarray(self.normal), self.radius)]
