"""Sphere seen as an image ellipse by its moments (paper §2.2.5, Eqs. 16-19), and the reduced
``(Xc, Yc, mu)`` of §3.2.6 and §5.2."""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np

from ..geometry import as_matrix
from ..values import _Round
from .base import DegenerateGeometryError, Feature
from .ellipse import ELLIPSE_DIMS, ELLIPSE_LABELS, ellipse_interaction, shift_centre
from .shapes import ImageConic, ImagePoint, ImageShape, Solid, SolidSphere, conic_of_moments, xyz
from .target import TargetModel

__all__ = ["Sphere", "sphere_moments"]

#: Labels of the reduced features (§3.2.6): the centre and ``mu = (mu20 + mu02) / 2``.
REDUCED_LABELS: tuple[str, ...] = ("Xc", "Yc", "mu")
#: Smallest clearance (m) between the sphere and the plane z = 0 that is accepted.
MIN_CLEARANCE = 1e-9


def sphere_moments(Xc: float, Yc: float, mu: float) -> np.ndarray:
    """The full moments ``(Xc, Yc, mu20, mu11, mu02)`` of a sphere's image from its reduced features.

    A sphere's image has three degrees of freedom: with ``rho = r^2 / (z0^2 - r^2)``,
    ``mu = rho (I + Xc Xc^T / (1 + rho))`` (see :class:`Sphere`), so ``(mu20 + mu02) / 2 = mu`` gives
    ``2 rho^2 + p rho - 2 mu = 0`` with ``p = 2 + Xc^2 + Yc^2 - 2 mu``, of which ``rho`` is the positive root.

    Raises:
        DegenerateGeometryError: ``mu <= 0``.
    """
    if not mu > 0.0:
        raise DegenerateGeometryError(f"sphere image moment mu = {mu:.3g} <= 0: no ellipse")
    p = 2.0 + Xc * Xc + Yc * Yc - 2.0 * mu
    q = math.sqrt(p * p + 16.0 * mu)
    rho = 4.0 * mu / (p + q) if p >= 0.0 else (q - p) / 4.0
    f = rho / (1.0 + rho)
    return np.array([Xc, Yc, rho + f * Xc * Xc, f * Xc * Yc, rho + f * Yc * Yc])


class Sphere(Feature):
    """A sphere of the object frame, ``center`` and ``radius`` (m) (Eq. 16), seen as an image ellipse.

    With its centre ``x0 = (x0, y0, z0)`` in the camera frame and ``G = z0^2 - r^2``, the moments of the
    conic of Eq. 17 are, in closed form,

    ``Xc = x0 z0 / G``, ``Yc = y0 z0 / G``, ``mu = (r^2 / G) (I + q q^T / G)`` with ``q = (x0, y0)``,

    and the limb points lie on the plane ``1/z = aX + bY + c`` with ``(a, b, c) = x0 / (|x0|^2 - r^2)``
    (Eqs. 18-19): the 3D terms of Eq. 15.

    Features:
        - ``Sphere(center, radius)``: ``s = (Xc, Yc, mu20, mu11, mu02)``, ``L`` 5x6 (Eq. 15).
        - ``Sphere(center, radius, reduced=True)``: ``s = (Xc, Yc, mu)`` with ``mu = (mu20 + mu02) / 2``
          (§3.2.6, §5.2), ``L`` 3x6 whose ``mu`` row is the mean of the ``mu20`` and ``mu02`` rows of Eq. 15.
          :meth:`interaction_from` recovers the full moments from ``(Xc, Yc, mu)`` by
          :func:`sphere_moments`, since a sphere's image has only three degrees of freedom.

    Raises:
        DegenerateGeometryError: ``radius <= 0``; at a pose, the camera inside or on the sphere, or the
            sphere (partly) behind the image plane (``z0 <= r``: then its image is not an ellipse).
    """

    kind: ClassVar[str] = "sphere"
    labels: ClassVar[tuple[str, ...]] = ELLIPSE_LABELS
    angles: ClassVar[tuple[bool, ...]] = (False,) * 5
    dims: ClassVar[tuple[int, ...]] = ELLIPSE_DIMS

    def __init__(self, center, radius: float, *, reduced: bool = False) -> None:
        self.center = np.asarray(center, dtype=float).reshape(3)
        self.radius = float(radius)
        if not self.radius > 0.0:
            raise DegenerateGeometryError(f"sphere radius must be > 0 m, got {self.radius:g}")
        self.reduced = bool(reduced)
        if self.reduced:
            self.labels = REDUCED_LABELS  # type: ignore[misc]
            self.angles = (False,) * 3  # type: ignore[misc]
            self.dims = (1, 1, 2)  # type: ignore[misc]

    def camera_center(self, cMo: np.ndarray) -> tuple[float, float, float]:
        """The sphere's centre in the camera frame, checked to give an elliptic image."""
        M = as_matrix(cMo)
        x, y, z = (float(v) for v in M[:3, :3] @ self.center + M[:3, 3])
        r = self.radius
        if not x * x + y * y + z * z > r * r:
            raise DegenerateGeometryError(
                f"the camera is inside or on the sphere (centre at distance "
                f"{math.sqrt(x * x + y * y + z * z):.3g} m, radius {r:g} m)"
            )
        if not z - r > MIN_CLEARANCE:
            raise DegenerateGeometryError(
                f"sphere (partly) behind the image plane (centre depth {z:.3g} m, radius {r:g} m): "
                "its image is not an ellipse"
            )
        return x, y, z

    def project(self, cMo: np.ndarray) -> np.ndarray:
        """The moments of the sphere's image (closed form of Eqs. 11, 14 with the conic of Eq. 17)."""
        x, y, z = self.camera_center(cMo)
        G = z * z - self.radius**2
        rho = self.radius**2 / G
        Xc, Yc = x * z / G, y * z / G
        if self.reduced:
            return np.array([Xc, Yc, rho + 0.5 * rho * (x * x + y * y) / G])
        return np.array([Xc, Yc, rho * (1.0 + x * x / G), rho * x * y / G, rho * (1.0 + y * y / G)])

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        """The limb plane ``1/z = aX + bY + c`` (Eqs. 18-19): ``{"a", "b", "c"}``."""
        x, y, z = self.camera_center(cMo)
        D = x * x + y * y + z * z - self.radius**2
        return {"a": x / D, "b": y / D, "c": z / D}

    def interaction_from(self, s: np.ndarray, *, a: float, b: float, c: float) -> np.ndarray:
        """Eq. 15 from the measured ``s`` and the limb plane ``(a, b, c)``; 3x6 for the reduced features."""
        if not self.reduced:
            return ellipse_interaction(s, a, b, c)
        L = ellipse_interaction(sphere_moments(float(s[0]), float(s[1]), float(s[2])), a, b, c)
        return np.vstack([L[:2], 0.5 * (L[2] + L[4])])

    def shift_principal_point(self, s: np.ndarray, dX: float, dY: float) -> np.ndarray:
        """The centre ``(Xc, Yc)`` shifts; the moments (full, or the reduced ``mu``) do not
        (:func:`.ellipse.shift_centre`)."""
        return shift_centre(s, dX, dY)

    def image_shapes(self, s: np.ndarray) -> list[ImageShape]:
        """The image ellipse and its centre; for the reduced features the circle ``mu I`` about the centre."""
        if not self.reduced:
            return conic_of_moments(s)
        Xc, Yc, mu = (float(v) for v in s)
        return [ImageConic(Xc, Yc, mu, 0.0, mu), ImagePoint(Xc, Yc)]

    def solids(self) -> list[Solid]:
        return [SolidSphere(xyz(self.center), self.radius)]

    def measured(self) -> Feature:
        """The reduced features are measured as the full moments of the sphere's image."""
        return Sphere(self.center, self.radius) if self.reduced else self

    def from_measured(self, s_m: np.ndarray) -> np.ndarray:
        """``(Xc, Yc, (mu20 + mu02) / 2)`` from the full moments (§3.2.6), or the moments themselves."""
        s_m = np.asarray(s_m, dtype=float)
        return np.array([s_m[0], s_m[1], 0.5 * (s_m[2] + s_m[4])]) if self.reduced else s_m

    def to_measured(self, s: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
        """The full moments of the reduced features (:func:`sphere_moments`), or the moments themselves."""
        return sphere_moments(*(float(v) for v in s)) if self.reduced else np.array(s, dtype=float)

    def describe(self) -> str:
        name = "sphere (Xc, Yc, mu)" if self.reduced else "sphere"
        return f"{name} at {np.round(self.center, 4).tolist()} radius {self.radius:g}"


# -- the scenario file's target: type = "sphere" -------------------------------------------------------------


class SphereTarget(TargetModel, _Round):
    type: Literal["sphere"]

    #: ``features = "reduced"``: the reduced sphere ``(Xc, Yc, mu)`` (§3.2.6), which :meth:`build` makes.
    presets: ClassVar[dict[str, tuple[str, ...]]] = {"reduced": ()}

    def build(self) -> list[Feature]:
        return [Sphere(np.asarray(self.center), self.radius, reduced=self.features == "reduced")]
