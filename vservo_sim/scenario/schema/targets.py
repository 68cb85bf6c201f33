"""The scenario file's ``[[targets]]`` tables: one model per primitive, tagged by ``type``."""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field

from ...values import Direction, Radius, Vec3, _Axis, _Round, _Target


class PointTarget(_Target):
    type: Literal["point"]
    point: Vec3 = Field(description="the point, in the object frame (m)")


class PointsTarget(_Target):
    type: Literal["points"]
    points: Annotated[list[Vec3], Field(min_length=1, max_length=1000)] = Field(
        description="one point feature per entry, [[x, y, z], ...] (m)"
    )


class SegmentTarget(_Target):
    type: Literal["segment"]
    p1: Vec3 = Field(description="end point 1 (m)")
    p2: Vec3 = Field(description="end point 2 (m); alpha is the direction from p1 to p2")



class LineTarget(_Target, _Axis):
    type: Literal["line"]


class CircleTarget(_Target, _Round):
    type: Literal["circle"]
    normal: Direction = Field(description="the normal of its plane")


class SphereTarget(_Target, _Round):
    type: Literal["sphere"]


class CylinderTarget(_Target, _Axis):
    type: Literal["cylinder"]
    radius: Radius = Field(description="the radius (m)")


Target = Annotated[
    Union[PointTarget, PointsTarget, SegmentTarget, LineTarget, CircleTarget, SphereTarget, CylinderTarget],  # noqa: UP007
    Field(discriminator="type"),
]
