"""Is each feature of ``s`` inside the image? (The ideal camera's field of view; the rendered plants find out
from the image itself.)"""

from __future__ import annotations

import math

import numpy as np

from ..features import Feature, FeatureSet
from .intrinsics import Intrinsics

__all__ = ["FieldOfView", "out_of_view", "smoothstep"]


def smoothstep(x: np.ndarray) -> np.ndarray:
    """``3 x^2 - 2 x^3`` on [0, 1], 0 below and 1 above: a weight that rises with zero slope at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


class FieldOfView:
    """The image rectangle of ``K`` in normalized coordinates (pixel centres at integers, so the image spans
    ``-0.5 .. W - 0.5`` and ``-0.5 .. H - 0.5``), with cheap tests for the features of a :class:`FeatureSet`.

    What must be in view is said by each feature's image shapes (:mod:`vservo_sim.features.shapes`): points
    and segment end points must be in the image, lines (a cylinder's limbs) must cross it, an ellipse's centre
    must be in it.
    """

    def __init__(self, K: Intrinsics) -> None:
        (x0, y0), (x1, y1) = K.to_normalized(np.array([[-0.5, -0.5], [K.width - 0.5, K.height - 0.5]]))
        self.x0, self.x1, self.y0, self.y1 = float(x0), float(x1), float(y0), float(y1)
        self.corners = ((self.x0, self.y0), (self.x1, self.y0), (self.x0, self.y1), (self.x1, self.y1))
        self.fx = float(K.fx)

    def point_in(self, X: float, Y: float) -> bool:
        return self.x0 <= X <= self.x1 and self.y0 <= Y <= self.y1

    def depth(self, X: float, Y: float) -> float:
        """How far ``(X, Y)`` is inside the image: its distance to the nearest border (negative outside)."""
        return min(X - self.x0, self.x1 - X, Y - self.y0, self.y1 - Y)

    def line_crosses(self, rho: float, theta: float) -> bool:
        """``X cos(theta) + Y sin(theta) = rho`` (Eq. 8) has image corners on both sides (or through one)."""
        c, s = math.cos(theta), math.sin(theta)
        sides = [X * c + Y * s - rho for X, Y in self.corners]
        return min(sides) <= 0.0 <= max(sides)

    def why_out(self, feature: Feature, s: np.ndarray) -> str | None:
        """Why one feature (with values ``s``) is not in the image, or None: the first of its image shapes
        (:meth:`vservo_sim.features.Feature.image_shapes`) that is not in view. Shapes that the values leave
        unknown (components a selection dropped) are not checked."""
        for shape in feature.image_shapes(s):
            if shape.finite():
                why = shape.why_outside(self)
                if why is not None:
                    return why
        return None

    def out_of_view(self, features: FeatureSet, s: np.ndarray, cMo: np.ndarray | None = None) -> str | None:
        """A message naming the first feature of ``s`` that is not inside the image, or None.

        With the pose ``cMo``, a derived feature (a selection of components) is checked as the feature the
        image measures for it (:meth:`vservo_sim.features.Feature.measured`): a segment whose length alone is
        kept is in view when both its ends are.
        """
        for k, (f, sl) in enumerate(zip(features.features, features.slices)):
            m = f.measured()
            why = self.why_out(f, s[sl]) if cMo is None or m is f else self.why_out(m, m.project(cMo))
            if why is not None:
                return f"feature {k} ({f.kind}) left the field of view: {why}"
        return None


    def _measured_shapes(self, features: FeatureSet, s: np.ndarray, cMo: np.ndarray | None):
        """Each feature and the image shapes of what the image measures for it (as :meth:`out_of_view`)."""
        for f, sl in zip(features.features, features.slices):
            m = f.measured()
            yield f, sl, (f.image_shapes(s[sl]) if cMo is None or m is f else m.image_shapes(m.project(cMo)))

    def weights(self, features: FeatureSet, s: np.ndarray, cMo: np.ndarray | None, band_px: float) -> np.ndarray:
        """One weight per component of ``s`` in [0, 1] (§3.2.5's features that appear and disappear smoothly):
        each feature's is :func:`smoothstep` of how far inside the image its shapes are, over a band of
        ``band_px`` pixels along the border (0 on or outside it, 1 from ``band_px`` inside), after Garcia-Aracil,
        Malis, Aracil-Santonja and Perez-Vidal (2005), "Continuous visual servoing despite the changes of
        visibility in image features", IEEE T-RO 21(6)."""
        w = np.ones(s.size)
        band = band_px / self.fx
        for _, sl, shapes in self._measured_shapes(features, s, cMo):
            depths = [shape.inside(self) for shape in shapes if shape.finite()]
            w[sl] = smoothstep(min(depths, default=math.inf) / band)
        return w


def out_of_view(features: FeatureSet, s: np.ndarray, K: Intrinsics, cMo: np.ndarray | None = None) -> str | None:
    """:meth:`FieldOfView.out_of_view` for a one-off check."""
    return FieldOfView(K).out_of_view(features, s, cMo)
