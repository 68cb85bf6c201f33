"""Image segment (paper §2.2.2, Eq. 6).

A 3D segment from ``p1`` to ``p2`` is seen as ``s = (Xc, Yc, l, alpha)``: the centre of its two image end
points, its image length and the direction ``alpha`` from image end 1 to image end 2, so that
``X1 = Xc - (l/2)(cos alpha, sin alpha)`` and ``X2 = Xc + (l/2)(cos alpha, sin alpha)``.

Eq. 6's transcription is a broken two-column layout: each ``L^T`` is six entries read row by row. With
``alpha`` from end 1 to end 2 and ``lambda_1 = (z1 - z2)/(z1 z2)`` as printed, every ``lambda_1`` term of the
printed Eq. 6 has the wrong sign (the finite-difference derivative says so); :func:`segment_interaction` is
the corrected matrix.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from ..geometry import as_matrix
from ..values import Positive, Vec3, _integer
from .base import DegenerateGeometryError, Feature
from .point import MIN_DEPTH
from .shapes import ImagePoint, ImageSegment, ImageShape, Solid, SolidSegment, xyz
from .target import TargetModel

__all__ = ["Segment", "segment_interaction"]

#: Smallest 3D length (m) of a segment.
MIN_LENGTH = 1e-9
#: Smallest image length (normalized units) for which ``alpha`` is defined.
MIN_IMAGE_LENGTH = 1e-12


def _check_depths(z1: float, z2: float) -> None:
    for i, z in ((1, z1), (2, z2)):
        if not z > MIN_DEPTH:
            raise DegenerateGeometryError(f"segment end {i} has depth z={z:g} m: it is on or behind the image plane")


def segment_interaction(s: Sequence[float], z1: float, z2: float) -> np.ndarray:
    """Interaction matrix of a segment (Eq. 6, corrected), rows ``(Xc, Yc, l, alpha)`` in the order of ``s``.

    With ``c, s = cos(alpha), sin(alpha)``, ``lambda_1 = (z1 - z2)/(z1 z2)``, ``lambda_2 = (z1 + z2)/(2 z1 z2)``:

    .. math::
        L_{X_c} = [-\\lambda_2, 0, \\lambda_2 X_c + \\lambda_1 l c/4, X_c Y_c + l^2 c s/4,
                   -(1 + X_c^2 + l^2 c^2/4), Y_c]

        L_{Y_c} = [0, -\\lambda_2, \\lambda_2 Y_c + \\lambda_1 l s/4, 1 + Y_c^2 + l^2 s^2/4,
                   -X_c Y_c - l^2 c s/4, -X_c]

        L_l = [-\\lambda_1 c, -\\lambda_1 s, \\lambda_2 l + \\lambda_1 (X_c c + Y_c s),
               l (X_c c s + Y_c (1 + s^2)), -l (X_c (1 + c^2) + Y_c c s), 0]

        L_\\alpha = [\\lambda_1 s / l, -\\lambda_1 c / l, \\lambda_1 (Y_c c - X_c s) / l,
                    -X_c s^2 + Y_c c s, X_c c s - Y_c c^2, -1]

    Raises:
        DegenerateGeometryError: an end on or behind the image plane, or ``l <= 0``.
    """
    Xc, Yc, l, alpha = (float(v) for v in s)
    _check_depths(z1, z2)
    if not l > MIN_IMAGE_LENGTH:
        raise DegenerateGeometryError(f"segment image length l={l:g}: its orientation alpha is undefined")
    c, sn = math.cos(alpha), math.sin(alpha)
    lam1 = (z1 - z2) / (z1 * z2)
    lam2 = (z1 + z2) / (2.0 * z1 * z2)
    lc4, ls4, l24 = l * c / 4.0, l * sn / 4.0, l * l / 4.0
    return np.array(
        [
            [-lam2, 0.0, lam2 * Xc + lam1 * lc4, Xc * Yc + l24 * c * sn, -(1.0 + Xc * Xc + l24 * c * c), Yc],
            [0.0, -lam2, lam2 * Yc + lam1 * ls4, 1.0 + Yc * Yc + l24 * sn * sn, -Xc * Yc - l24 * c * sn, -Xc],
            [
                -lam1 * c,
                -lam1 * sn,
                lam2 * l + lam1 * (Xc * c + Yc * sn),
                l * (Xc * c * sn + Yc * (1.0 + sn * sn)),
                -l * (Xc * (1.0 + c * c) + Yc * c * sn),
                0.0,
            ],
            [
                lam1 * sn / l,
                -lam1 * c / l,
                lam1 * (Yc * c - Xc * sn) / l,
                -Xc * sn * sn + Yc * c * sn,
                Xc * c * sn - Yc * c * c,
                -1.0,
            ],
        ]
    )


class Segment(Feature):
    """A 3D segment from ``p1`` to ``p2`` (object frame), seen as ``s = (Xc, Yc, l, alpha)``.

    Raises:
        DegenerateGeometryError: coincident end points.
    """

    kind: ClassVar[str] = "segment"
    labels: ClassVar[tuple[str, ...]] = ("Xc", "Yc", "l", "alpha")
    angles: ClassVar[tuple[bool, ...]] = (False, False, False, True)
    dims: ClassVar[tuple[int, ...]] = (1, 1, 1, 0)

    def __init__(self, p1, p2) -> None:
        self.p1 = np.asarray(p1, dtype=float).reshape(3)
        self.p2 = np.asarray(p2, dtype=float).reshape(3)
        length = float(np.linalg.norm(self.p2 - self.p1))
        if not length > MIN_LENGTH:
            raise DegenerateGeometryError(
                f"segment end points {self.p1.tolist()} and {self.p2.tolist()} coincide (length {length:g} m)"
            )

    def camera_points(self, cMo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The two end points in the camera frame."""
        M = as_matrix(cMo)
        R, t = M[:3, :3], M[:3, 3]
        return R @ self.p1 + t, R @ self.p2 + t

    def project(self, cMo: np.ndarray) -> np.ndarray:
        q1, q2 = self.camera_points(cMo)
        x1, y1, z1 = q1.tolist()
        x2, y2, z2 = q2.tolist()
        _check_depths(z1, z2)
        X1, Y1, X2, Y2 = x1 / z1, y1 / z1, x2 / z2, y2 / z2
        dX, dY = X2 - X1, Y2 - Y1
        l = math.hypot(dX, dY)
        if not l > MIN_IMAGE_LENGTH:
            raise DegenerateGeometryError(
                "segment projects to a single image point (zero image length): it lies on a ray through the optical "
                "centre"
            )
        alpha = math.atan2(dY, dX)
        if alpha == -math.pi:
            alpha = math.pi
        return np.array([0.5 * (X1 + X2), 0.5 * (Y1 + Y2), l, alpha])

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        q1, q2 = self.camera_points(cMo)
        return {"z1": float(q1[2]), "z2": float(q2[2])}

    def interaction_from(self, s: np.ndarray, *, z1: float, z2: float) -> np.ndarray:
        """Eq. 6 (corrected) from the measured ``(Xc, Yc, l, alpha)`` and the end-point depths ``z1, z2`` (m)."""
        return segment_interaction(s, z1, z2)

    def shift_principal_point(self, s: np.ndarray, dX: float, dY: float) -> np.ndarray:
        """The centre shifts, ``(Xc - dX, Yc - dY)``; the length ``l`` and direction ``alpha`` of the end points'
        difference do not."""
        Xc, Yc, l, alpha = (float(v) for v in s)
        return np.array([Xc - dX, Yc - dY, l, alpha])

    def image_shapes(self, s: np.ndarray) -> list[ImageShape]:
        """The segment from end point 1, ``c - (l/2)(cos alpha, sin alpha)``, to end point 2, and its centre."""
        Xc, Yc, l, alpha = (float(v) for v in s)
        dX, dY = 0.5 * l * math.cos(alpha), 0.5 * l * math.sin(alpha)
        return [ImageSegment(Xc - dX, Yc - dY, Xc + dX, Yc + dY), ImagePoint(Xc, Yc)]

    def solids(self) -> list[Solid]:
        return [SolidSegment(xyz(self.p1), xyz(self.p2))]

    def describe(self) -> str:
        return f"segment {np.round(self.p1, 4).tolist()} -> {np.round(self.p2, 4).tolist()}"


# -- the scenario file's target: type = "segment" ------------------------------------------------------------


class SegmentTarget(TargetModel):
    type: Literal["segment"]
    p1: Vec3 = Field(description="end point 1 (m)")
    p2: Vec3 = Field(description="end point 2 (m); alpha is the direction from p1 to p2")

    #: ``features = "length"``: the length alone (Eq. 37).
    presets: ClassVar[dict[str, tuple[str, ...]]] = {"length": ("l",)}

    def build(self) -> list[Feature]:
        return [Segment(np.asarray(self.p1), np.asarray(self.p2))]


class MeshTarget(TargetModel):
    """A regular planar mesh of equilateral triangles in the plane z = 0 of the object frame (§3.2.5, Fig. 4): one
    segment per edge. Vertex ``(i, j)`` is at ``origin + (i side + (j mod 2) side / 2, j side sqrt(3) / 2, 0)``,
    ``i < columns``, ``j < rows``; the edges join each vertex to its right neighbour and to the two above it."""

    type: Literal["mesh"]
    side: Positive = Field(description="the edges' length (m)")
    columns: _integer(2, 100) = Field(description="vertices per row")
    rows: _integer(2, 100) = Field(description="rows of vertices")
    origin: Vec3 = Field(default=[0.0, 0.0, 0.0], description="vertex (0, 0) (m)")

    #: ``features = "length"``: each edge's length alone (Eq. 37), as the paper chooses.
    presets: ClassVar[dict[str, tuple[str, ...]]] = {"length": ("l",)}

    def build(self) -> list[Feature]:
        o, a = np.asarray(self.origin, dtype=float), float(self.side)

        def vertex(i: int, j: int) -> np.ndarray:
            return o + np.array([i * a + (j % 2) * a / 2.0, j * a * math.sqrt(3.0) / 2.0, 0.0])

        edges = []
        for j in range(self.rows):
            for i in range(self.columns):
                if i + 1 < self.columns:
                    edges.append((vertex(i, j), vertex(i + 1, j)))
                if j + 1 < self.rows:  # the two vertices above: (i - 1 + j mod 2) and (i + j mod 2) of row j + 1
                    for di in (j % 2 - 1, j % 2):
                        if 0 <= i + di < self.columns:
                            edges.append((vertex(i, j), vertex(i + di, j + 1)))
        return [Segment(p1, p2) for p1, p2 in edges]
