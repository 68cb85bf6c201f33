"""Is each feature of ``s`` inside the image? (The ideal camera's field of view; the rendered plants find out
from the image itself.)"""

from __future__ import annotations

import math

import numpy as np

from .features import FeatureSet
from .intrinsics import Intrinsics

__all__ = ["FieldOfView", "out_of_view"]


class FieldOfView:
    """The image rectangle of ``K`` in normalized coordinates (pixel centres at integers, so the image spans
    ``-0.5 .. W - 0.5`` and ``-0.5 .. H - 0.5``), with cheap tests for the features of a :class:`FeatureSet`.

    Points and segment end points must be in the image, lines (and a cylinder's limbs) must cross it, and an
    ellipse's centre must be in it. Components a selection dropped are not checked (a segment's length alone).
    """

    def __init__(self, K: Intrinsics) -> None:
        (x0, y0), (x1, y1) = K.to_normalized(np.array([[-0.5, -0.5], [K.width - 0.5, K.height - 0.5]]))
        self.x0, self.x1, self.y0, self.y1 = float(x0), float(x1), float(y0), float(y1)
        self.corners = ((self.x0, self.y0), (self.x1, self.y0), (self.x0, self.y1), (self.x1, self.y1))

    def point_in(self, X: float, Y: float) -> bool:
        return self.x0 <= X <= self.x1 and self.y0 <= Y <= self.y1

    def line_crosses(self, rho: float, theta: float) -> bool:
        """``X cos(theta) + Y sin(theta) = rho`` (Eq. 8) has image corners on both sides (or through one)."""
        c, s = math.cos(theta), math.sin(theta)
        sides = [X * c + Y * s - rho for X, Y in self.corners]
        return min(sides) <= 0.0 <= max(sides)

    def why_out(self, labels: tuple[str, ...], s: np.ndarray) -> str | None:
        """Why one feature (its component labels and values) is not in the image, or None."""
        v = dict(zip(labels, (float(x) for x in s)))
        if "X" in v and "Y" in v and not self.point_in(v["X"], v["Y"]):
            return "the point is outside the image"
        for r, t in (("rho", "theta"), ("rho1", "theta1"), ("rho2", "theta2")):
            if r in v and t in v and not self.line_crosses(v[r], v[t]):
                return f"the line ({r}, {t}) misses the image"
        if "Xc" in v and "Yc" in v:
            if "l" in v and "alpha" in v:  # a segment: both end points
                dx, dy = 0.5 * v["l"] * math.cos(v["alpha"]), 0.5 * v["l"] * math.sin(v["alpha"])
                if not (self.point_in(v["Xc"] - dx, v["Yc"] - dy) and self.point_in(v["Xc"] + dx, v["Yc"] + dy)):
                    return "an end of the segment is outside the image"
            elif not self.point_in(v["Xc"], v["Yc"]):
                return "its centre is outside the image"
        return None

    def out_of_view(self, features: FeatureSet, s: np.ndarray) -> str | None:
        """A message naming the first feature of ``s`` that is not inside the image, or None."""
        for k, (f, sl) in enumerate(zip(features.features, features.slices)):
            why = self.why_out(tuple(f.labels), s[sl])
            if why is not None:
                return f"feature {k} ({f.kind}) left the field of view: {why}"
        return None


def out_of_view(features: FeatureSet, s: np.ndarray, K: Intrinsics) -> str | None:
    """:meth:`FieldOfView.out_of_view` for a one-off check."""
    return FieldOfView(K).out_of_view(features, s)
