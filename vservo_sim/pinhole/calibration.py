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

from ..features import Feature, FeatureSet
from ..features.base import pose_of_rows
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

    def scale_of(self, features: FeatureSet) -> np.ndarray:
        """``focal_scale^-dim`` per component of a feature set's ``s`` (:attr:`vservo_sim.features.Feature.dims`)."""
        dims = np.concatenate([np.array(f.dims, dtype=float) for f in features.features])
        return self.focal_scale**-dims

    def perceive_features(
        self, features: FeatureSet, cMo: np.ndarray, s_true: np.ndarray, K: Intrinsics | None,
        scale: np.ndarray | None = None,
    ) -> np.ndarray:
        """The values of a feature set that this belief reads for its exact values ``s_true`` at ``cMo``: the
        shift acts on the feature the image measures for each feature (a selection shifts with its base),
        reduced to the feature; then each component scales by ``focal_scale^-dim`` (``scale``: a precomputed
        :meth:`scale_of`). What the ideal camera, the exact-feature mode of the rendered plants and the batch
        read. An :attr:`~vservo_sim.features.Feature.estimated` feature (a pose from the image) is estimated from
        its measured values as this belief reads them."""
        scale = self.scale_of(features) if scale is None else scale
        estimated = any(f.estimated for f in features.features)
        if self.exact or (not self.shifted and not estimated):
            return s_true * scale
        dX, dY = self.shift(K) if self.shifted else (0.0, 0.0)
        parts = []
        for f, sl in zip(features.features, features.slices):
            m = f.measured()
            s_m = s_true[sl] if m is f else m.project(cMo)
            if f.estimated:  # a pose from the image: estimated from the points as this belief reads them
                parts.append(f.from_measured(self.perceive(m, s_m, K)) / scale[sl])
                continue
            parts.append(f.from_measured(m.shift_principal_point(s_m, dX, dY) if self.shifted else s_m))
        return np.concatenate(parts) * scale

    def perceive_features_batch(
        self, features: FeatureSet, P: np.ndarray, s_true: np.ndarray, K: Intrinsics | None, scale: np.ndarray
    ) -> np.ndarray:
        """:meth:`perceive_features` for N poses given as rows (3 x 4 x N), ``s_true`` by rows (k x N)."""
        if self.exact or (not self.shifted and not any(f.estimated for f in features.features)):
            return s_true * scale[:, None]
        return np.stack([self.perceive_features(features, pose_of_rows(P, i), s_true[:, i], K, scale)
                         for i in range(P.shape[2])], axis=1)
