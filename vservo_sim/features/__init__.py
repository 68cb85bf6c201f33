"""Visual features of the paper's §2: projection ``cMo -> s`` and interaction matrix ``L``."""

from .base import DegenerateGeometryError, Feature, wrap_angle
from .feature_set import FeatureSet
from .numeric import numerical_interaction
from .point import Point, point_interaction

__all__ = [
    "DegenerateGeometryError",
    "Feature",
    "FeatureSet",
    "Point",
    "numerical_interaction",
    "point_interaction",
    "wrap_angle",
]
