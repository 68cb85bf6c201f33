"""What a feature looks like in the image, in normalized coordinates: the few plane shapes that every feature's
``s`` describes (a point, a line of Eq. 8, a segment, an ellipse of Eq. 14).

A feature class says which shapes its ``s`` draws (:meth:`vservo_sim.features.Feature.image_shapes`); the
drawing (:mod:`vservo_sim.pinhole.draw`) and the field-of-view check (:mod:`vservo_sim.pinhole.visibility`) read
only these shapes, so a new feature type needs no code of its own in either. Each shape decides whether it is in view
through a ``view`` with two tests, ``point_in(X, Y)`` and ``line_crosses(rho, theta)``
(:class:`vservo_sim.pinhole.visibility.FieldOfView`). A shape with a non-finite parameter (a component a selection
dropped) is not drawn and not checked.

The primitive itself, in the object frame, is one of a few solids (:meth:`vservo_sim.features.Feature.solids`),
which the 3D view draws (:func:`vservo_sim.pinhole.draw.draw_target`).
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass
from typing import Protocol

import numpy as np

__all__ = [
    "ImageConic",
    "ImageLine",
    "ImagePoint",
    "ImageSegment",
    "ImageShape",
    "Solid",
    "SolidCircle",
    "SolidCylinder",
    "SolidLine",
    "SolidPoint",
    "SolidSegment",
    "SolidSphere",
    "View",
    "conic_of_moments",
    "xyz",
]


class View(Protocol):
    """The image rectangle in normalized coordinates."""

    def point_in(self, X: float, Y: float) -> bool: ...

    def line_crosses(self, rho: float, theta: float) -> bool: ...

    def depth(self, X: float, Y: float) -> float:
        """How far ``(X, Y)`` is inside the image (normalized units; negative outside)."""
        ...


class _Shape:
    """What every shape has: its parameters are numbers, of which any may be unknown (NaN)."""

    def finite(self) -> bool:
        """Whether every parameter is known (finite)."""
        return all(math.isfinite(v) for v in astuple(self))


@dataclass(frozen=True)
class ImagePoint(_Shape):
    """An image point ``(X, Y)`` (Eq. 4)."""

    X: float
    Y: float

    def why_outside(self, view: View) -> str | None:
        return None if view.point_in(self.X, self.Y) else "the point is outside the image"

    def inside(self, view: View) -> float:
        """How far inside the image it is (normalized units; negative outside)."""
        return view.depth(self.X, self.Y)


@dataclass(frozen=True)
class ImageLine(_Shape):
    """The image line ``X cos(theta) + Y sin(theta) = rho`` (Eq. 8)."""

    rho: float
    theta: float

    def why_outside(self, view: View) -> str | None:
        if view.line_crosses(self.rho, self.theta):
            return None
        return f"the line (rho, theta) = ({self.rho:.4g}, {self.theta:.4g}) misses the image"

    def inside(self, view: View) -> float:
        """An infinite line is wholly in view where it crosses the image (inf), and nowhere else (-inf)."""
        return math.inf if view.line_crosses(self.rho, self.theta) else -math.inf


@dataclass(frozen=True)
class ImageSegment(_Shape):
    """The image segment from ``(X1, Y1)`` to ``(X2, Y2)``: both ends must be in view."""

    X1: float
    Y1: float
    X2: float
    Y2: float

    def why_outside(self, view: View) -> str | None:
        if view.point_in(self.X1, self.Y1) and view.point_in(self.X2, self.Y2):
            return None
        return "an end of the segment is outside the image"

    def inside(self, view: View) -> float:
        """How far inside the image its nearer-to-the-border end is."""
        return min(view.depth(self.X1, self.Y1), view.depth(self.X2, self.Y2))


@dataclass(frozen=True)
class ImageConic(_Shape):
    """The ellipse ``(X - c)^T mu^-1 (X - c) = 1`` of centre ``(Xc, Yc)`` and moment matrix
    ``mu = [[mu20, mu11], [mu11, mu02]]`` (Eq. 14); in view when its centre is."""

    Xc: float
    Yc: float
    mu20: float
    mu11: float
    mu02: float

    @property
    def mu(self) -> np.ndarray:
        return np.array([[self.mu20, self.mu11], [self.mu11, self.mu02]])

    def why_outside(self, view: View) -> str | None:
        return None if view.point_in(self.Xc, self.Yc) else "its centre is outside the image"

    def inside(self, view: View) -> float:
        """How far inside the image its centre is."""
        return view.depth(self.Xc, self.Yc)


ImageShape = ImagePoint | ImageLine | ImageSegment | ImageConic


def conic_of_moments(s: np.ndarray) -> list[ImageShape]:
    """The shapes of ellipse moments ``(Xc, Yc, mu20, mu11, mu02)``: the ellipse and its centre (the centre
    alone when the moments are unknown)."""
    Xc, Yc, m20, m11, m02 = (float(v) for v in s)
    return [ImageConic(Xc, Yc, m20, m11, m02), ImagePoint(Xc, Yc)]


# --- the primitives in the object frame, for the 3D view ---------------------------------------------------


@dataclass(frozen=True)
class SolidPoint:
    """A point of the object frame."""

    xyz: tuple[float, float, float]


@dataclass(frozen=True)
class SolidSegment:
    """The segment from ``p1`` to ``p2``."""

    p1: tuple[float, float, float]
    p2: tuple[float, float, float]


@dataclass(frozen=True)
class SolidLine:
    """The infinite line through ``point`` along ``direction``."""

    point: tuple[float, float, float]
    direction: tuple[float, float, float]


@dataclass(frozen=True)
class SolidCircle:
    """The circle of ``center``, plane ``normal`` and ``radius``."""

    center: tuple[float, float, float]
    normal: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class SolidCylinder:
    """The infinite cylinder about the line through ``point`` along ``direction``, of ``radius``."""

    point: tuple[float, float, float]
    direction: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class SolidSphere:
    """The sphere of ``center`` and ``radius``."""

    center: tuple[float, float, float]
    radius: float


Solid = SolidPoint | SolidSegment | SolidLine | SolidCircle | SolidCylinder | SolidSphere


def xyz(v: np.ndarray) -> tuple[float, float, float]:
    """A 3-vector as a tuple of floats."""
    x, y, z = (float(c) for c in np.asarray(v, dtype=float).reshape(3))
    return x, y, z
