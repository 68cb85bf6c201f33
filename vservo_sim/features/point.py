"""Image point (paper §2.2.1, Eqs. 4-5)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from ..geometry import as_matrix
from ..values import Vec3
from .base import DegenerateGeometryError, Feature
from .shapes import ImagePoint, ImageShape, Solid, SolidPoint, xyz
from .target import TargetModel

__all__ = ["Point", "PointGroup", "point_interaction", "points_interaction"]

#: Smallest depth (m) in front of the image plane that is accepted.
MIN_DEPTH = 1e-9


def _depth_error(z: float) -> DegenerateGeometryError:
    return DegenerateGeometryError(f"point depth z={z:g} m: the point is on or behind the image plane")


def _behind(xyz: np.ndarray, z: float) -> str:
    """What a point of the object frame ``xyz`` at depth ``z`` that has no image is told (Eq. 4)."""
    return f"point {xyz.tolist()} has depth z={z:g} m: it is on or behind the image plane"


def point_interaction(X: float, Y: float, z: float) -> np.ndarray:
    """Interaction matrix of an image point (Eq. 5; its two rows are ``L_X`` and ``L_Y``).

    Raises:
        DegenerateGeometryError: ``z <= 0`` (the point is on or behind the image plane).
    """
    return points_interaction((X, Y), (z,))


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
            raise DegenerateGeometryError(_behind(self.xyz, z))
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

    # batched forms (:class:`Feature`): those of a group of one
    def project_batch(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        return PointGroup([self]).project_batch(P)

    def terms_batch(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        return PointGroup([self]).terms_batch(P)

    def interaction_from_batch(self, s: np.ndarray, terms: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        return PointGroup([self]).interaction_from_batch(s, terms)

    def outside_batch(self, view, s: np.ndarray) -> np.ndarray:
        return PointGroup([self]).outside(view, s).any(axis=1)


def points_interaction(s: np.ndarray | Sequence[float], z: Sequence[float]) -> np.ndarray:
    """Eq. 5 for n points at once (2n x 6): ``s = (X_1, Y_1, ..., X_n, Y_n)`` and their depths ``z``.

    The same values as stacking :func:`point_interaction` per point, in scalar arithmetic (for a few points the
    per-point calls cost more than the algebra).

    Raises:
        DegenerateGeometryError: a depth is not beyond ``MIN_DEPTH`` (as :func:`point_interaction` does).
    """
    v = s.tolist() if isinstance(s, np.ndarray) else [float(x) for x in s]
    flat: list[float] = []  # the two rows of each point, one flat list (one conversion, no nested shapes)
    for i, zi in enumerate(z):
        X, Y = v[2 * i], v[2 * i + 1]
        if not zi > MIN_DEPTH:
            raise _depth_error(zi)
        iz = 1.0 / zi
        XY = X * Y
        flat += (-iz, 0.0, X * iz, XY, -1.0 - X * X, Y, 0.0, -iz, Y * iz, 1.0 + Y * Y, -XY, -X)
    return np.array(flat).reshape(-1, 6)


class PointGroup:
    """Consecutive points of a feature set seen as one: ``s = (X_1, Y_1, ..., X_n, Y_n)``, terms the depths.

    Eqs. 4-5 for one pose (:meth:`project_one`) or N poses given as rows (the batched forms of
    :class:`Feature`, with one stacked product ``n x 4`` by ``4 x N`` per coordinate for all points and poses).
    A point with no image is named as :meth:`Point.project` names it: the first in stacking order.
    """

    def __init__(self, points: Sequence[Point]) -> None:
        self.points = list(points)
        self.size = 2 * len(self.points)
        self.xyz = np.stack([p.xyz for p in self.points], axis=1)  # 3 x n
        self.hT = np.ascontiguousarray(np.vstack([self.xyz, np.ones(len(self.points))]).T)  # homogeneous, n x 4

    def _lost_one(self, z: np.ndarray) -> DegenerateGeometryError:
        j = int(np.argmax(~(z > MIN_DEPTH)))  # the first point with no image (NaN has none)
        return DegenerateGeometryError(_behind(self.xyz[:, j], float(z[j])))

    def project_one(self, cMo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``s`` (2n) and the depths (n) at one pose ``cMo`` (4 x 4).

        Raises:
            DegenerateGeometryError: a point is on or behind the image plane.
        """
        c = cMo[:3, :3] @ self.xyz + cMo[:3, 3:4]
        z = c[2]
        if not z.min() > MIN_DEPTH:
            raise self._lost_one(z)
        return (c[:2] / z).T.reshape(-1), z

    def project_batch(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        n = self.xyz.shape[1]
        c = self.hT @ P  # the points in the camera frame, by rows (3 x n x N)
        z = c[2]
        lost: dict[int, str] = {}
        if not z.min(initial=np.inf) > MIN_DEPTH:  # one reduction when every point is in front (NaN fails too)
            for i in np.flatnonzero((~(z > MIN_DEPTH)).any(axis=0)):
                lost[int(i)] = str(self._lost_one(z[:, i]))
        s = np.empty((n, 2, z.shape[1]))  # rows X_1, Y_1, X_2, ...
        if lost:
            with np.errstate(divide="ignore", invalid="ignore"):
                np.divide(c[:2], z, out=s.transpose(1, 0, 2))
        else:  # every depth beyond MIN_DEPTH: no division can fail
            np.divide(c[:2], z, out=s.transpose(1, 0, 2))
        return s.reshape(2 * n, -1), lost

    def terms_batch(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        return (self.hT @ P[2]).T, {}  # the depths, N x n

    select_terms = staticmethod(Feature.select_terms)

    def interaction_from_batch(self, s: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        """Eq. 5 for N poses: ``s`` (N x 2n) and the depths (N x n), each beyond ``MIN_DEPTH`` (the projection at
        the same pose checked it)."""
        X, Y, iz = s[:, 0::2], s[:, 1::2], 1.0 / z
        M, n = z.shape
        L = np.zeros((M, n, 2, 6))
        L[:, :, 0, 0], L[:, :, 0, 2], L[:, :, 0, 3], L[:, :, 0, 4], L[:, :, 0, 5] = -iz, X * iz, X * Y, -1.0 - X * X, Y
        L[:, :, 1, 1], L[:, :, 1, 2], L[:, :, 1, 3], L[:, :, 1, 4], L[:, :, 1, 5] = -iz, Y * iz, 1.0 + Y * Y, -X * Y, -X
        return L.reshape(M, 2 * n, 6), {}

    @staticmethod
    def outside(view, s: np.ndarray) -> np.ndarray:
        """Which points (N x n) of N observed ``s`` (N x 2n) are outside ``view``'s rectangle."""
        X, Y = s[:, 0::2], s[:, 1::2]
        return ~((view.x0 <= X) & (X <= view.x1) & (view.y0 <= Y) & (Y <= view.y1))

    def out_of_view_batch(self, view, s: np.ndarray, P: np.ndarray) -> dict[int, tuple[int, str]]:
        """``{pose: (j, why)}``, ``j`` the first point of the group outside ``view``."""
        out = self.outside(view, s)
        res = {}
        for i in np.flatnonzero(out.any(axis=1)):
            j = int(np.argmax(out[i]))
            res[int(i)] = (j, view.why_out(self.points[j], s[i, 2 * j : 2 * j + 2]))
        return res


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
