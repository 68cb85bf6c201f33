"""Straight line (paper §2.2.3, Eqs. 7-9).

A 3D line through ``point`` with ``direction`` u is the intersection of two planes (Eq. 7):

- plane 1, the *interpretation plane* through the optical centre and the line,
  ``a1 x + b1 y + c1 z = 0``. Its normal is fixed, with its sign, by the line's oriented direction:
  ``n = (a1, b1, c1) = P x u`` with ``P`` a point of the line and ``u`` its direction, both in the camera
  frame. ``n`` does not depend on which point of the line is taken and moves continuously with the camera,
  so ``(rho, theta)`` do too (``theta`` wraps at +-pi like any angle). Reversing ``u`` gives
  ``(-rho, theta + pi)``, the same image line.
- plane 2, any plane containing the line and missing the optical centre (``d2 != 0``). This module uses the
  plane through the line perpendicular to plane 1: normal ``u x n``, ``d2 = -|n|^2`` (never 0 when the line
  misses the optical centre). ``L`` does not depend on that choice (see :func:`line_lambdas`).

The image line is ``X cos(theta) + Y sin(theta) = rho`` with ``(cos theta, sin theta, -rho)`` proportional
to ``n`` with a positive factor (Eq. 8), ``theta`` in (-pi, pi].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar, Literal

import numpy as np

from ..geometry import as_matrix
from ..values import _Axis
from .base import DegenerateGeometryError, Feature, unit_vector
from .shapes import ImageLine, ImageShape, Solid, SolidLine, xyz
from .target import TargetModel

__all__ = [
    "Line",
    "line_from_normal",
    "line_interaction",
    "line_lambdas",
    "shift_line",
    "lines_from_normals",
    "lines_interaction",
    "lines_lambdas",
    "lines_cross",
]

#: Smallest distance (m) between the line and the optical centre that is accepted.
MIN_DISTANCE = 1e-9
#: Smallest |sin| of the angle between the interpretation plane and the optical axis (below: image at infinity).
MIN_IMAGE_SLOPE = 1e-9


def line_from_normal(a1: float, b1: float, c1: float) -> tuple[float, float]:
    """``(rho, theta)`` of the image of the interpretation plane ``a1 x + b1 y + c1 z = 0`` (Eq. 8).

    Raises:
        DegenerateGeometryError: the plane is ``z = 0`` (the line lies in the focal plane, its image is at
            infinity) or the normal is zero.
    """
    k = math.hypot(a1, b1)
    if not k > MIN_IMAGE_SLOPE * math.sqrt(k * k + c1 * c1):
        raise _axial(a1, b1, c1)
    theta = math.atan2(b1, a1)
    if theta == -math.pi:
        theta = math.pi
    return -c1 / k, theta


def _axial(a1: float, b1: float, c1: float) -> DegenerateGeometryError:
    return DegenerateGeometryError(
        f"interpretation plane normal ({a1:g}, {b1:g}, {c1:g}) is along the optical axis: the line lies in "
        "the focal plane z = 0 and has no finite image"
    )


def shift_line(rho: float, theta: float, dX: float, dY: float) -> tuple[float, float]:
    """The line ``X cos(theta) + Y sin(theta) = rho`` (Eq. 8) in coordinates ``X' = X - dX``, ``Y' = Y - dY``:
    ``X' cos(theta) + Y' sin(theta) = rho - (dX cos(theta) + dY sin(theta))``; ``theta`` does not change."""
    return rho - (dX * math.cos(theta) + dY * math.sin(theta)), theta


def line_lambdas(s: Sequence[float], plane: Sequence[float]) -> tuple[float, float]:
    """``(lambda_rho, lambda_theta)`` of Eq. 9 from ``s = (rho, theta)`` and a second plane of Eq. 7.

    ``lambda_rho = (a2 rho cos(theta) + b2 rho sin(theta) + c2) / d2`` and
    ``lambda_theta = (a2 sin(theta) - b2 cos(theta)) / d2``, for ``plane = (a2, b2, c2, d2)`` any plane that
    contains the line and misses the optical centre. Adding a multiple of plane 1
    (``(cos theta, sin theta, -rho, 0)`` up to scale) or scaling plane 2 leaves both unchanged, so the result
    does not depend on which such plane is given.

    Raises:
        DegenerateGeometryError: ``d2 == 0`` (the plane passes through the optical centre).
    """
    rho, theta = float(s[0]), float(s[1])
    a2, b2, c2, d2 = (float(v) for v in plane)
    if d2 == 0.0 or not math.isfinite(d2):
        raise DegenerateGeometryError(f"second plane has d2={d2:g}: it passes through the optical centre (Eq. 7)")
    ct, st = math.cos(theta), math.sin(theta)
    return (a2 * rho * ct + b2 * rho * st + c2) / d2, (a2 * st - b2 * ct) / d2


def line_interaction(s: Sequence[float], lambda_rho: float, lambda_theta: float) -> np.ndarray:
    """Interaction matrix of an image line (Eq. 9), rows ``(rho, theta)`` in the order of ``s``.

    .. math::
        L_\\rho = [\\lambda_\\rho c, \\lambda_\\rho s, -\\lambda_\\rho \\rho, (1+\\rho^2) s, -(1+\\rho^2) c, 0]

        L_\\theta = [\\lambda_\\theta c, \\lambda_\\theta s, -\\lambda_\\theta \\rho, -\\rho c, -\\rho s, -1]

    with ``c, s = cos(theta), sin(theta)``.
    """
    rho, theta = float(s[0]), float(s[1])
    ct, st = math.cos(theta), math.sin(theta)
    r2 = 1.0 + rho * rho
    return np.array(
        [
            [lambda_rho * ct, lambda_rho * st, -lambda_rho * rho, r2 * st, -r2 * ct, 0.0],
            [lambda_theta * ct, lambda_theta * st, -lambda_theta * rho, -rho * ct, -rho * st, -1.0],
        ]
    )


# ---- the same for N lines at once (the batched forms; same formulas and degenerate cases) ---------------------


def lines_from_normals(n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`line_from_normal` for N normals (N x 3): ``rho``, ``theta`` and where they are degenerate."""
    a, b, c = n[:, 0], n[:, 1], n[:, 2]
    k = np.hypot(a, b)
    bad = ~(k > MIN_IMAGE_SLOPE * np.sqrt(k * k + c * c))
    theta = np.arctan2(b, a)
    theta[theta == -np.pi] = np.pi
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = -c / k
    return rho, theta, bad


def lines_lambdas(rho: np.ndarray, theta: np.ndarray, plane: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`line_lambdas` for N lines and their second planes (N x 4)."""
    a2, b2, c2, d2 = plane[:, 0], plane[:, 1], plane[:, 2], plane[:, 3]
    ct, st = np.cos(theta), np.sin(theta)
    return (a2 * rho * ct + b2 * rho * st + c2) / d2, (a2 * st - b2 * ct) / d2


def lines_interaction(rho: np.ndarray, theta: np.ndarray, lr: np.ndarray, lt: np.ndarray) -> np.ndarray:
    """:func:`line_interaction` (Eq. 9) for N lines: (N x 2 x 6)."""
    ct, st = np.cos(theta), np.sin(theta)
    r2 = 1.0 + rho * rho
    L = np.empty((rho.size, 2, 6))
    L[:, 0, 0], L[:, 0, 1], L[:, 0, 2] = lr * ct, lr * st, -lr * rho
    L[:, 0, 3], L[:, 0, 4], L[:, 0, 5] = r2 * st, -r2 * ct, 0.0
    L[:, 1, 0], L[:, 1, 1], L[:, 1, 2] = lt * ct, lt * st, -lt * rho
    L[:, 1, 3], L[:, 1, 4], L[:, 1, 5] = -rho * ct, -rho * st, -1.0
    return L


def lines_cross(view, rho: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``view.line_crosses`` (a :class:`vservo_sim.pinhole.visibility.FieldOfView`) for N lines."""
    c, s = np.cos(theta), np.sin(theta)
    sides = np.stack([X * c + Y * s - rho for X, Y in view.corners])
    return (sides.min(axis=0) <= 0.0) & (sides.max(axis=0) >= 0.0)


def point_and_direction(hT: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A point ``R p + t`` and a direction ``R u`` in the camera frame for N poses given as rows (3 x 4 x N),
    N x 3 each, with ``hT = [[p, 1], [u, 0]]``."""
    pu = hT @ P
    return pu[:, 0].T, pu[:, 1].T


class Line(Feature):
    """A 3D straight line through ``point`` along ``direction`` (object frame), seen as ``s = (rho, theta)``.

    Args:
        point: any point of the line (m).
        direction: its direction; only its orientation matters (it fixes the sign of ``(rho, theta)``).

    Raises:
        DegenerateGeometryError: a zero or non-finite direction.
    """

    kind: ClassVar[str] = "line"
    labels: ClassVar[tuple[str, ...]] = ("rho", "theta")
    angles: ClassVar[tuple[bool, ...]] = (False, True)
    dims: ClassVar[tuple[int, ...]] = (1, 0)

    def __init__(self, point, direction) -> None:
        self.point = np.asarray(point, dtype=float).reshape(3)
        self.direction = unit_vector(direction, "line direction")
        self._hT = np.array([[*self.point, 1.0], [*self.direction, 0.0]])

    def _camera_normal(self, cMo: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Plane 1 normal ``n = P x u`` and the direction ``u``, in the camera frame."""
        M = as_matrix(cMo)
        R = M[:3, :3]
        px, py, pz = (R @ self.point + M[:3, 3]).tolist()
        ux, uy, uz = (R @ self.direction).tolist()
        n = (py * uz - pz * uy, pz * ux - px * uz, px * uy - py * ux)
        if not math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) > MIN_DISTANCE:
            raise DegenerateGeometryError(
                "the line passes through the optical centre: its image is a point, (rho, theta) is undefined"
            )
        if abs(uz) < MIN_IMAGE_SLOPE and pz < 0.0:
            raise DegenerateGeometryError(
                f"the line is parallel to the image plane at depth z={pz:g} m: it is behind the camera"
            )
        return n, (ux, uy, uz)

    def interpretation_plane(self, cMo: np.ndarray) -> np.ndarray:
        """``(a1, b1, c1)`` of Eq. 7's first plane, ``P x u`` in the camera frame."""
        return np.array(self._camera_normal(cMo)[0])

    def second_plane(self, cMo: np.ndarray) -> np.ndarray:
        """``(a2, b2, c2, d2)`` of Eq. 7's second plane as chosen here: normal ``u x n``, ``d2 = -|n|^2``."""
        (a, b, c), (ux, uy, uz) = self._camera_normal(cMo)
        return np.array([uy * c - uz * b, uz * a - ux * c, ux * b - uy * a, -(a * a + b * b + c * c)])

    def project(self, cMo: np.ndarray) -> np.ndarray:
        n, _ = self._camera_normal(cMo)
        return np.array(line_from_normal(*n))

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        s = self.project(cMo)
        lambda_rho, lambda_theta = line_lambdas(s, self.second_plane(cMo))
        return {"lambda_rho": lambda_rho, "lambda_theta": lambda_theta}

    def interaction_from(self, s: np.ndarray, *, lambda_rho: float, lambda_theta: float) -> np.ndarray:
        """Eq. 9 from the measured ``(rho, theta)`` and the lambdas of :func:`line_lambdas`."""
        return line_interaction(s, lambda_rho, lambda_theta)

    def shift_principal_point(self, s: np.ndarray, dX: float, dY: float) -> np.ndarray:
        """``rho - (dX cos(theta) + dY sin(theta))``, ``theta`` (:func:`shift_line`)."""
        return np.array(shift_line(float(s[0]), float(s[1]), dX, dY))

    def image_shapes(self, s: np.ndarray) -> list[ImageShape]:
        return [ImageLine(float(s[0]), float(s[1]))]

    def solids(self) -> list[Solid]:
        return [SolidLine(xyz(self.point), xyz(self.direction))]

    def describe(self) -> str:
        return f"line through {np.round(self.point, 4).tolist()} along {np.round(self.direction, 4).tolist()}"

    # batched forms (:class:`Feature`), vectorised over the poses
    def _normals_batch(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[int, str]]:
        p, u = point_and_direction(self._hT, P)
        n = np.cross(p, u)
        lost: dict[int, str] = {}
        for i in np.flatnonzero(~(np.sqrt(np.einsum("ij,ij->i", n, n)) > MIN_DISTANCE)):
            lost[int(i)] = "the line passes through the optical centre: its image is a point, (rho, theta) is undefined"
        for i in np.flatnonzero((np.abs(u[:, 2]) < MIN_IMAGE_SLOPE) & (p[:, 2] < 0.0)):
            lost.setdefault(int(i), f"the line is parallel to the image plane at depth z={p[i, 2]:g} m: it is behind"
                            " the camera")
        return n, u, lost

    def project_batch(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        n, _, lost = self._normals_batch(P)
        rho, theta, bad = lines_from_normals(n)
        for i in np.flatnonzero(bad):
            lost.setdefault(int(i), str(_axial(*n[i].tolist())))
        return np.stack([rho, theta]), lost

    def terms_batch(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        """The lambdas (N x 2) of Eq. 9 for the second plane of :meth:`second_plane`."""
        n, u, _ = self._normals_batch(P)
        rho, theta, _ = lines_from_normals(n)
        plane = np.concatenate([np.cross(u, n), -np.einsum("ij,ij->i", n, n)[:, None]], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            lr, lt = lines_lambdas(rho, theta, plane)
        return np.stack([lr, lt], axis=1), {}

    def interaction_from_batch(self, s: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        return lines_interaction(s[:, 0], s[:, 1], lam[:, 0], lam[:, 1]), {}

    def outside_batch(self, view, s: np.ndarray) -> np.ndarray:
        return ~lines_cross(view, s[:, 0], s[:, 1])


# -- the scenario file's target: type = "line" ---------------------------------------------------------------


class LineTarget(TargetModel, _Axis):
    type: Literal["line"]

    def build(self) -> list[Feature]:
        return [Line(np.asarray(self.point), np.asarray(self.direction))]
