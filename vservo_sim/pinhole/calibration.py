"""What the controller believes about its camera: an intrinsics error, and what it does to each feature.

The camera is ``K = (fx, fy, cx, cy)``; the controller believes it is ``K' = (k fx, k fy, cx + du, cy + dv)``
(``k``: ``perturbations.focal_scale``; ``(du, dv)``: ``perturbations.principal_point_px``). It reads a pixel
``u`` as

.. math::
    X' = (u - c_x - d_u) / (k f_x) = (X - dX) / k, \\qquad dX = d_u / f_x \\quad (\\text{and } Y' \\text{ alike}),

an affine change of image coordinates with equal scales, which carries points to points, lines to lines and
ellipses to ellipses. Each feature type says what it does to its values (the class, not a dispatch here):
:meth:`vservo_sim.features.Feature.shift_principal_point` for the moved origin (positions shift, a line's
``rho`` by ``-(dX cos theta + dY sin theta)``, lengths, angles and central moments do not), then
:attr:`vservo_sim.features.Feature.dims` for the scale (``k^-dim``). The map is exact; :meth:`CameraBelief.true_of`
undoes it.

With such an error the control law still drives the features it reads to ``s_d`` (the map's Jacobian is
positive definite), so the run converges, but to the true features ``true_of(s_d)``: another pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..features import Feature
from .intrinsics import Intrinsics

__all__ = ["CameraBelief"]


@dataclass(frozen=True)
class CameraBelief:
    """The controller's intrinsics relative to the true ones: ``focal_scale`` and ``principal_point_px``."""

    focal_scale: float = 1.0
    principal_point_px: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def of(cls, perturbations) -> CameraBelief:
        """From a scenario's ``[perturbations]`` (``vservo_sim.scenario.schema.Perturbations``)."""
        du, dv = perturbations.principal_point_px
        return cls(float(perturbations.focal_scale), (float(du), float(dv)))

    @property
    def exact(self) -> bool:
        """No error: the controller knows the camera."""
        return self.focal_scale == 1.0 and not self.shifted

    @property
    def shifted(self) -> bool:
        """The principal point is believed elsewhere."""
        return self.principal_point_px[0] != 0.0 or self.principal_point_px[1] != 0.0

    def believed(self, K: Intrinsics) -> Intrinsics:
        """The intrinsics the controller converts pixels with."""
        du, dv = self.principal_point_px
        k = self.focal_scale
        return Intrinsics(K.fx * k, K.fy * k, K.cx + du, K.cy + dv, K.width, K.height)

    def shift(self, K: Intrinsics) -> tuple[float, float]:
        """``(dX, dY) = (du / fx, dv / fy)``: the believed principal point in the true normalized coordinates."""
        return self.principal_point_px[0] / K.fx, self.principal_point_px[1] / K.fy

    def perceive(self, feature: Feature, s: np.ndarray, K: Intrinsics) -> np.ndarray:
        """The values a controller with this belief reads for the true values ``s`` of ``feature``."""
        s = np.asarray(s, dtype=float)
        if self.shifted:
            s = feature.shift_principal_point(s, *self.shift(K))
        return s * self.focal_scale ** -np.array(feature.dims, dtype=float)

    def true_of(self, feature: Feature, s_believed: np.ndarray, K: Intrinsics) -> np.ndarray:
        """The true values that this belief reads as ``s_believed`` (the inverse of :meth:`perceive`)."""
        s = np.asarray(s_believed, dtype=float) * self.focal_scale ** np.array(feature.dims, dtype=float)
        if self.shifted:
            dX, dY = self.shift(K)
            s = feature.shift_principal_point(s, -dX, -dY)
        return s

    def perceive_measured(self, feature: Feature, s_measured: np.ndarray, K: Intrinsics) -> np.ndarray:
        """``feature``'s values read from the true values of the feature the image measures for it
        (:meth:`vservo_sim.features.Feature.measured`: a selection's full base, a reduced sphere's moments),
        which always determine the shift of every component."""
        return feature.from_measured(self.perceive(feature.measured(), s_measured, K))
