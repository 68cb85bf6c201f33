"""Features and primitives as drawable polylines: image features ``s`` in pixels, 3D targets in the world.

Pure numpy (no Rerun, no MuJoCo): :mod:`vservo_sim.record` turns the results into Rerun archetypes.

Image features are drawn from the shapes their class says they describe
(:meth:`vservo_sim.features.Feature.image_shapes`, :mod:`vservo_sim.features.shapes`), so this module knows no
feature type:

- a point (Eq. 4) -> a point;
- a line ``X cos(theta) + Y sin(theta) = rho`` (Eq. 8) -> a polyline clipped to the image rectangle;
- an ellipse of moments ``mu`` (Eq. 14) -> the curve ``(X - c)^T mu^-1 (X - c) = 1``;
- a segment -> its two end points joined.

A selection of components draws the shapes its kept components determine (a reduced sphere ``(Xc, Yc, mu)``
as a circle of radius ``sqrt(mu)``; a segment's length alone, nothing).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..features import Feature
from ..features.shapes import (
    ImageConic,
    ImageLine,
    ImagePoint,
    ImageSegment,
    ImageShape,
    Solid,
    SolidCircle,
    SolidCylinder,
    SolidLine,
    SolidPoint,
    SolidSegment,
    SolidSphere,
)
from ..geometry import as_matrix
from .intrinsics import Intrinsics, clip_line_to_image

__all__ = [
    "Drawing2D",
    "Drawing3D",
    "draw_feature",
    "draw_shapes",
    "draw_target",
    "ellipse_polyline",
    "clip_line_to_image",
    "image_border",
]

log = logging.getLogger(__name__)

#: Vertices of a closed curve (ellipse, circle).
CURVE_VERTICES = 64
#: Half length (m) of the piece of an infinite 3D line (or cylinder) drawn in the scene.
LINE_HALF_LENGTH = 1.0


@dataclass
class Drawing2D:
    """Polylines ``(n, 2)`` and points ``(m, 2)`` in pixels."""

    strips: list[np.ndarray] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)

    def extend(self, other: Drawing2D) -> None:
        self.strips += other.strips
        self.points += other.points


@dataclass
class Drawing3D:
    """Polylines ``(n, 3)`` and points ``(m, 3)`` in the world frame."""

    strips: list[np.ndarray] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)


def image_border(K: Intrinsics) -> np.ndarray:
    """The closed image rectangle (pixel edges at -0.5 and W - 0.5)."""
    x0, y0, x1, y1 = -0.5, -0.5, K.width - 0.5, K.height - 0.5
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])


def ellipse_polyline(center: Sequence[float], mu: np.ndarray, n: int = CURVE_VERTICES) -> np.ndarray | None:
    """Closed polyline of ``(X - c)^T mu^-1 (X - c) = 1`` for a 2x2 moment matrix ``mu`` (Eq. 14 convention).

    Returns ``None`` when ``mu`` is not positive definite (no ellipse to draw).
    """
    mu = np.asarray(mu, dtype=float)
    if not np.all(np.isfinite(mu)):
        return None
    w, V = np.linalg.eigh(0.5 * (mu + mu.T))
    if not w.min() > 0.0:
        return None
    t = np.linspace(0.0, 2.0 * np.pi, n + 1)
    unit = np.stack([np.cos(t), np.sin(t)])
    return (np.asarray(center, dtype=float)[:, None] + (V * np.sqrt(w)) @ unit).T


def draw_shapes(shapes: Sequence[ImageShape], K: Intrinsics) -> Drawing2D:
    """The image drawing (pixels) of normalized image shapes; a shape with a non-finite parameter draws nothing."""
    out = Drawing2D()
    for shape in shapes:
        if not shape.finite():
            continue
        if isinstance(shape, ImagePoint):
            out.points.append(K.to_pixels(np.array([shape.X, shape.Y])))
        elif isinstance(shape, ImageLine):
            seg = clip_line_to_image(shape.rho, shape.theta, K)
            if seg is not None:
                out.strips.append(seg)
        elif isinstance(shape, ImageSegment):
            out.strips.append(K.to_pixels(np.array([[shape.X1, shape.Y1], [shape.X2, shape.Y2]])))
        elif isinstance(shape, ImageConic):
            curve = ellipse_polyline((shape.Xc, shape.Yc), shape.mu)
            if curve is not None:
                out.strips.append(K.to_pixels(curve))
    return out


def draw_feature(feature: Feature, s: np.ndarray, K: Intrinsics) -> Drawing2D:
    """The image drawing (pixels) of one feature's values ``s``: its class's image shapes
    (:meth:`vservo_sim.features.Feature.image_shapes`), never guessed from its component labels. Non-finite
    values draw nothing."""
    return draw_shapes(feature.image_shapes(np.asarray(s, dtype=float).reshape(-1)), K)


# --- 3D targets -----------------------------------------------------------------------------------------


def _circle3d(c: np.ndarray, normal: np.ndarray, r: float, n: int = CURVE_VERTICES) -> np.ndarray:
    normal = normal / np.linalg.norm(normal)
    a = np.cross(normal, [1.0, 0.0, 0.0])
    if np.linalg.norm(a) < 1e-6:
        a = np.cross(normal, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    t = np.linspace(0.0, 2.0 * np.pi, n + 1)[:, None]
    return c + r * (np.cos(t) * a + np.sin(t) * b)


def _line_piece(p: np.ndarray, u: np.ndarray, half: float = LINE_HALF_LENGTH) -> tuple[np.ndarray, np.ndarray]:
    """Centre of the drawn piece (the line's point closest to the object origin) and its unit direction."""
    u = u / np.linalg.norm(u)
    centre = p - np.dot(p, u) * u
    return centre, u * half


def draw_target(target: object, wMo: np.ndarray) -> Drawing3D:
    """The 3D drawing of a target primitive, in the world frame, from its solids
    (:meth:`vservo_sim.features.Feature.solids`).

    A point as a point, a line as a long strip, a cylinder as its axis, four generating lines and three
    circles, a circle as a circle, a sphere as three great circles and its centre, a segment as its two end
    points joined. An object that is not a feature draws nothing, with a warning.
    """
    if not isinstance(target, Feature):
        log.warning("no 3D drawing for %r: not a feature", target)
        return Drawing3D()
    out = Drawing3D()
    for solid in target.solids():
        _draw_solid(solid, out)
    M = as_matrix(wMo)
    R, t = M[:3, :3], M[:3, 3]
    out.strips = [np.asarray(s, dtype=float) @ R.T + t for s in out.strips]
    out.points = [R @ np.asarray(p, dtype=float) + t for p in out.points]
    return out


def _draw_solid(solid: Solid, out: Drawing3D) -> None:
    """Append the polylines and points of one solid (object frame) to ``out``."""
    if isinstance(solid, SolidPoint):
        out.points.append(np.array(solid.xyz))
    elif isinstance(solid, SolidSegment):
        out.strips.append(np.array([solid.p1, solid.p2]))
    elif isinstance(solid, SolidLine | SolidCylinder):
        c, h = _line_piece(np.array(solid.point), np.array(solid.direction))
        out.strips.append(np.array([c - h, c + h]))
        if isinstance(solid, SolidCylinder):
            rings = [_circle3d(c + k * h, h, solid.radius) for k in (-1.0, 0.0, 1.0)]
            out.strips += rings
            for j in range(0, CURVE_VERTICES, CURVE_VERTICES // 4):
                out.strips.append(np.array([rings[0][j], rings[2][j]]))
    elif isinstance(solid, SolidCircle):
        out.strips.append(_circle3d(np.array(solid.center), np.array(solid.normal), solid.radius))
    elif isinstance(solid, SolidSphere):
        c = np.array(solid.center)
        out.strips += [_circle3d(c, np.eye(3)[i], solid.radius) for i in range(3)]
        out.points.append(c)
