"""Cylinder (paper §2.2.6, Eqs. 20-22): its two limb lines.

In the camera frame the cylinder of radius ``r`` has unit axis direction ``u = (a, b, c)`` and
``x0 = (x0, y0, z0)``, the point of its axis nearest the optical centre (Eq. 20). With
``A = sqrt(|x0|^2 - r^2)`` and ``(alpha, beta, gamma) = x0 x u`` (Eq. 21), the two planes through the
optical centre tangent to the cylinder have the normals

    n1 = r x0 / A - x0 x u,        n2 = r x0 / A + x0 x u,

and their images are the limb lines ``D1`` and ``D2``, each read through Eq. 8 (``cos theta, sin theta,
-rho`` proportional to ``n`` with a positive factor). This is Eq. 21's labelling and its ``theta``, but
Eq. 21 prints ``rho_i = +(r z0/A -+ gamma)/...``: with Eq. 8 the sign is ``-``, which gives the lines of
Eqs. 31 and 49 (and Eq. 49's ``s_d``). Both limb lines lie in the plane ``x0 . x = A^2`` (the limb points
of the cylinder), which is the second plane of Eq. 7 behind the lambdas of Eq. 22.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from ..geometry import as_matrix
from ..values import Radius, _Axis
from .base import DegenerateGeometryError, Feature, unit_vector
from .line import (
    MIN_DISTANCE,
    MIN_IMAGE_SLOPE,
    line_from_normal,
    line_interaction,
    line_lambdas,
    lines_cross,
    lines_from_normals,
    lines_interaction,
    lines_lambdas,
    point_and_direction,
    shift_line,
)
from .shapes import ImageLine, ImageShape, Solid, SolidCylinder, xyz
from .target import TargetModel

__all__ = ["Cylinder", "cylinder_interaction", "limb_plane_interaction", "cylinder_from_limb_plane"]


def _limb_depth2(x0: Sequence[float], radius: float) -> float:
    """``A^2 = |x0|^2 - r^2`` (Eq. 21), checked positive."""
    d2 = float(x0[0]) ** 2 + float(x0[1]) ** 2 + float(x0[2]) ** 2
    if d2 < MIN_DISTANCE**2:
        raise DegenerateGeometryError(_THROUGH_CENTRE)
    A2 = d2 - radius * radius
    if not A2 > 0.0:
        raise DegenerateGeometryError(_inside(d2, radius))
    return A2


_THROUGH_CENTRE = "the cylinder axis passes through the optical centre: it has no limb lines"


def _inside(d2: float, radius: float) -> str:
    return f"the camera is inside or on the cylinder (axis at {math.sqrt(d2):g} m, radius {radius:g} m): no limb lines"


def _behind(z: float) -> str:
    return f"the cylinder is parallel to the image plane at depth z={z:g} m: it is behind the camera"


def _limb_depth2_batch(x0: np.ndarray, radius: float) -> tuple[np.ndarray, dict[int, str]]:
    """:func:`_limb_depth2` for N axis points (N x 3), and ``{pose: message}`` where it raises."""
    d2 = np.einsum("ij,ij->i", x0, x0)
    A2 = d2 - radius * radius
    lost: dict[int, str] = {}
    for i in np.flatnonzero(d2 < MIN_DISTANCE**2):
        lost[int(i)] = _THROUGH_CENTRE
    for i in np.flatnonzero(~(A2 > 0.0)):
        lost.setdefault(int(i), _inside(float(d2[i]), radius))
    return A2, lost


def cylinder_interaction(s: Sequence[float], x0: Sequence[float], radius: float) -> np.ndarray:
    """Interaction matrix of a cylinder's limb lines (Eq. 22), rows ``(rho1, theta1, rho2, theta2)``.

    Each pair of rows is Eq. 9 with ``lambda_theta_i = (y0 cos theta_i - x0 sin theta_i) / A^2`` and
    ``lambda_rho_i = -(x0 rho_i cos theta_i + y0 rho_i sin theta_i + z0) / A^2``: Eq. 9's lambdas for the
    plane ``x0 x + y0 y + z0 z - A^2 = 0`` that holds both limbs.

    Args:
        s: ``(rho1, theta1, rho2, theta2)``.
        x0: the axis point nearest the optical centre, camera frame (m).
        radius: the cylinder radius (m).

    Raises:
        DegenerateGeometryError: the camera is inside or on the cylinder, or the axis meets the optical centre.
    """
    A2 = _limb_depth2(x0, radius)
    return limb_plane_interaction(s, (float(x0[0]) / A2, float(x0[1]) / A2, float(x0[2]) / A2))


def limb_plane_interaction(s: Sequence[float], pi: Sequence[float]) -> np.ndarray:
    """Eq. 22 from the limb lines and their plane ``pi . x = 1`` (``pi = x0 / A^2``): all the 3D terms the
    cylinder's L needs. ``L`` is affine in ``pi`` (each lambda of Eq. 9 is linear in it), which the on-line
    estimator (:mod:`vservo_sim.control.terms`) uses; ``pi = 0`` gives the rotational part alone."""
    plane = (float(pi[0]), float(pi[1]), float(pi[2]), -1.0)
    L = np.empty((4, 6))
    for i in (0, 2):
        s_i = (s[i], s[i + 1])
        L[i : i + 2] = line_interaction(s_i, *line_lambdas(s_i, plane))
    return L


def limb_normals(s: Sequence[float]) -> np.ndarray:
    """The unit normals (2 x 3) of the limb lines' interpretation planes, ``(cos theta, sin theta, -rho)``
    normalised (Eq. 8, the positive factor of Eq. 21's ``n1``, ``n2``)."""
    rows = []
    for i in (0, 2):
        rho = float(s[i])
        k = 1.0 / math.sqrt(1.0 + rho * rho)
        rows.append((k * math.cos(s[i + 1]), k * math.sin(s[i + 1]), -k * rho))
    return np.array(rows)


def cylinder_from_limb_plane(s: Sequence[float], pi: Sequence[float]) -> tuple[np.ndarray, float, np.ndarray]:
    """``(x0, radius, u)`` from the limb lines ``s`` and their plane ``pi`` (inverse of Eq. 21).

    With ``k = r / A``, ``n1 . n2 / (|n1| |n2|) = (k^2 - 1) / (k^2 + 1)`` (the image fixes ``k``); then
    ``|pi| = sqrt(1 + k^2) / A`` gives ``A``, ``x0 = A^2 pi``, ``r = k A``; ``u`` (up to sign) is along
    ``n1 x n2``. The cylinder scaled about the optical centre has the same image, and only ``pi`` fixes the scale.

    Raises:
        DegenerateGeometryError: ``pi`` is zero or the two limb lines coincide (no cylinder).
    """
    (a1, b1, c1), (a2, b2, c2) = limb_normals(s).tolist()
    c = a1 * a2 + b1 * b2 + c1 * c2
    pi = np.asarray(pi, dtype=float)
    norm = math.sqrt(float(pi @ pi))
    if not (c < 1.0 - 1e-12 and norm > 0.0 and math.isfinite(norm)):
        raise DegenerateGeometryError(f"limb plane {pi.tolist()} and limb lines {list(s)} give no cylinder")
    k = math.sqrt((1.0 + c) / (1.0 - c))
    A = math.sqrt(1.0 + k * k) / norm
    u = np.array([b1 * c2 - c1 * b2, c1 * a2 - a1 * c2, a1 * b2 - b1 * a2])
    return A * A * pi, k * A, u / math.sqrt(float(u @ u))


class Cylinder(Feature):
    """An infinite circular cylinder (object frame: a point of its axis, the axis direction, the radius), seen as
    its two limb lines ``s = (rho1, theta1, rho2, theta2)`` (Eq. 21).

    The direction's orientation fixes which limb is ``D1``: reversing it swaps the two lines.

    Raises:
        DegenerateGeometryError: a zero direction or a radius that is not positive.
    """

    kind: ClassVar[str] = "cylinder"
    labels: ClassVar[tuple[str, ...]] = ("rho1", "theta1", "rho2", "theta2")
    angles: ClassVar[tuple[bool, ...]] = (False, True, False, True)
    dims: ClassVar[tuple[int, ...]] = (1, 0, 1, 0)

    def __init__(self, point, direction, radius: float) -> None:
        self.point = np.asarray(point, dtype=float).reshape(3)
        self.direction = unit_vector(direction, "cylinder axis direction")
        self.radius = float(radius)
        if not (self.radius > 0.0 and math.isfinite(self.radius)):
            raise DegenerateGeometryError(f"cylinder radius {radius!r} must be positive and finite")
        self._hT = np.array([[*self.point, 1.0], [*self.direction, 0.0]])

    def axis(self, cMo: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """``(x0, u)`` in the camera frame: the axis point nearest the optical centre and the unit direction."""
        M = as_matrix(cMo)
        R = M[:3, :3]
        px, py, pz = (R @ self.point + M[:3, 3]).tolist()
        ux, uy, uz = (R @ self.direction).tolist()
        k = px * ux + py * uy + pz * uz
        return (px - k * ux, py - k * uy, pz - k * uz), (ux, uy, uz)

    def limb_planes(self, cMo: np.ndarray) -> np.ndarray:
        """The normals ``n1, n2`` (2x3) of the tangent planes through the optical centre (Eq. 21)."""
        (x, y, z), (a, b, c) = self.axis(cMo)
        A2 = _limb_depth2((x, y, z), self.radius)
        if abs(c) < MIN_IMAGE_SLOPE and z < 0.0:
            raise DegenerateGeometryError(_behind(z))
        k = self.radius / math.sqrt(A2)
        al, be, ga = y * c - z * b, z * a - x * c, x * b - y * a
        return np.array([[k * x - al, k * y - be, k * z - ga], [k * x + al, k * y + be, k * z + ga]])

    def project(self, cMo: np.ndarray) -> np.ndarray:
        n1, n2 = self.limb_planes(cMo).tolist()
        return np.array([*line_from_normal(*n1), *line_from_normal(*n2)])

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        return {"x0": self.axis(cMo)[0], "radius": self.radius}

    def interaction_from(self, s: np.ndarray, *, x0: Sequence[float], radius: float) -> np.ndarray:
        """Eq. 22 from the measured limb lines, the nearest axis point ``x0`` (camera frame, m) and ``radius``."""
        return cylinder_interaction(s, x0, radius)

    def solids(self) -> list[Solid]:
        return [SolidCylinder(xyz(self.point), xyz(self.direction), self.radius)]

    def shift_principal_point(self, s: np.ndarray, dX: float, dY: float) -> np.ndarray:
        """Each limb line's ``rho`` moves as a line's does (:func:`shift_line`); the ``theta`` stay."""
        s = [float(v) for v in s]
        return np.array([*shift_line(s[0], s[1], dX, dY), *shift_line(s[2], s[3], dX, dY)])

    def image_shapes(self, s: np.ndarray) -> list[ImageShape]:
        """The two limb lines."""
        return [ImageLine(float(s[0]), float(s[1])), ImageLine(float(s[2]), float(s[3]))]

    def describe(self) -> str:
        return (
            f"cylinder r={self.radius:g} through {np.round(self.point, 4).tolist()} "
            f"along {np.round(self.direction, 4).tolist()}"
        )

    # batched forms (:class:`Feature`), vectorised over the poses; terms: the axis points x0 (N x 3)
    def _axis_batch(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p, u = point_and_direction(self._hT, P)
        k = np.einsum("ij,ij->i", p, u)
        return p - k[:, None] * u, u

    def project_batch(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        x0, u = self._axis_batch(P)
        A2, lost = _limb_depth2_batch(x0, self.radius)
        for i in np.flatnonzero((np.abs(u[:, 2]) < MIN_IMAGE_SLOPE) & (x0[:, 2] < 0.0)):
            lost.setdefault(int(i), _behind(float(x0[i, 2])))
        with np.errstate(invalid="ignore"):
            k = self.radius / np.sqrt(A2)
        abg = np.cross(x0, u)
        s = np.empty((4, x0.shape[0]))
        for j, n in ((0, k[:, None] * x0 - abg), (2, k[:, None] * x0 + abg)):
            s[j], s[j + 1], bad = lines_from_normals(n)
            for i in np.flatnonzero(bad):
                if i not in lost:
                    try:
                        line_from_normal(*n[i].tolist())
                    except DegenerateGeometryError as exc:
                        lost[int(i)] = str(exc)
        return s, lost

    def terms_batch(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        return self._axis_batch(P)[0], {}

    def interaction_from_batch(self, s: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        A2, errors = _limb_depth2_batch(x0, self.radius)
        plane = np.concatenate([x0, -A2[:, None]], axis=1)
        L = np.empty((s.shape[0], 4, 6))
        for j in (0, 2):
            lr, lt = lines_lambdas(s[:, j], s[:, j + 1], plane)
            L[:, j : j + 2] = lines_interaction(s[:, j], s[:, j + 1], lr, lt)
        return L, errors

    def outside_batch(self, view, s: np.ndarray) -> np.ndarray:
        return ~(lines_cross(view, s[:, 0], s[:, 1]) & lines_cross(view, s[:, 2], s[:, 3]))


# -- the scenario file's target: type = "cylinder" -----------------------------------------------------------


class CylinderTarget(TargetModel, _Axis):
    type: Literal["cylinder"]
    radius: Radius = Field(description="the radius (m)")

    def build(self) -> list[Feature]:
        return [Cylinder(np.asarray(self.point), np.asarray(self.direction), self.radius)]
