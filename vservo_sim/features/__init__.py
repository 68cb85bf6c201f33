"""Visual features of the paper's §2: projection ``cMo -> s`` and interaction matrix ``L``.

One module per primitive; each class follows :class:`Feature` (``project``, ``terms``,
``interaction_from``, ``interaction``). Module functions give ``L`` from image-measured features and the
3D terms a controller can estimate (a depth, a plane, the lambdas of Eq. 9).

The names below are the shipped types, for convenience; a new type need not be added here. A scenario file names a
type through the target model its module declares (:mod:`.target`), which :func:`.target.target_models` finds by
walking this package.
"""

from .base import DegenerateGeometryError, Feature, wrap_angle
from .circle import Circle
from .cylinder import Cylinder, cylinder_interaction
from .ellipse import conic_moments, ellipse_interaction
from .feature_set import FeatureSet
from .line import Line, line_from_normal, line_interaction, line_lambdas
from .numeric import numerical_interaction
from .point import Point, point_interaction
from .segment import Segment, segment_interaction
from .selected import SelectedFeature
from .sphere import Sphere, sphere_moments

__all__ = [
    "Circle",
    "Cylinder",
    "DegenerateGeometryError",
    "Feature",
    "FeatureSet",
    "Line",
    "Point",
    "Segment",
    "SelectedFeature",
    "Sphere",
    "conic_moments",
    "cylinder_interaction",
    "ellipse_interaction",
    "line_from_normal",
    "line_interaction",
    "line_lambdas",
    "numerical_interaction",
    "point_interaction",
    "segment_interaction",
    "sphere_moments",
    "wrap_angle",
]
