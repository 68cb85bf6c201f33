"""What the controller reads of the true features: the scenario's ``[perturbations]``, applied in one place for
the ideal camera, the rendered plants and the batch (docs/robustness.md).

- belief: the controller converts pixels with the intrinsics it believes
  (:class:`vservo_sim.pinhole.calibration.CameraBelief`): each feature moves as its class says
  (``shift_principal_point`` on the feature the image measures for it, then ``dims`` for the focal scale);
- noise: Gaussian, ``sigma`` pixels (``sigma / fx`` normalized), per component as each class's
  :meth:`vservo_sim.features.Feature.noise_sigma` says, drawn from the run's seeded generator;
- latency: the features (and their 3D terms) observed are those of ``latency_frames`` periods earlier.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from ..features import FeatureSet
from ..features.base import pose_of_rows
from ..pinhole.calibration import CameraBelief
from ..pinhole.intrinsics import Intrinsics

__all__ = ["believed_features", "believed_features_batch", "belief_scale", "noise_sigma", "Delay"]


def belief_scale(belief: CameraBelief, features: FeatureSet) -> np.ndarray:
    """``focal_scale^-dim`` per component of ``s`` (:attr:`vservo_sim.features.Feature.dims`)."""
    dims = np.concatenate([np.array(f.dims, dtype=float) for f in features.features])
    return belief.focal_scale**-dims


def believed_features(
    belief: CameraBelief, features: FeatureSet, cMo: np.ndarray, s_true: np.ndarray, K: Intrinsics | None,
    scale: np.ndarray | None = None,
) -> np.ndarray:
    """The values a controller with ``belief`` reads for the exact features ``s_true`` at ``cMo``.

    The principal-point shift acts on the feature the image measures for each feature (a selection shifts with
    its base), reduced to the feature; then each component scales by ``focal_scale^-dim``. ``scale``: a
    precomputed :func:`belief_scale`."""
    scale = belief_scale(belief, features) if scale is None else scale
    if not belief.shifted:
        return s_true * scale
    dX, dY = belief.shift(K)
    parts = []
    for f, sl in zip(features.features, features.slices):
        m = f.measured()
        s_m = s_true[sl] if m is f else m.project(cMo)
        parts.append(f.from_measured(m.shift_principal_point(s_m, dX, dY)))
    return np.concatenate(parts) * scale


def believed_features_batch(
    belief: CameraBelief, features: FeatureSet, P: np.ndarray, s_true: np.ndarray, K: Intrinsics | None,
    scale: np.ndarray,
) -> np.ndarray:
    """:func:`believed_features` for N poses given as rows (3 x 4 x N), ``s_true`` by rows (k x N)."""
    if not belief.shifted:
        return s_true * scale[:, None]
    return np.stack([believed_features(belief, features, pose_of_rows(P, i), s_true[:, i], K, scale)
                     for i in range(P.shape[2])], axis=1)


def noise_sigma(features: FeatureSet, s: np.ndarray, sigma: float | np.ndarray) -> np.ndarray | float:
    """Per-component standard deviation of ``sigma`` (normalized) pixel noise on ``s`` (k, or N x k with
    ``sigma`` N x 1): each feature's :meth:`~vservo_sim.features.Feature.noise_sigma`; ``sigma`` itself when
    no feature has second moments (every component gets it)."""
    if not any(2 in f.dims for f in features.features):
        return sigma
    return np.concatenate(
        [f.noise_sigma(s[..., sl], sigma) for f, sl in zip(features.features, features.slices)], axis=-1
    )


class Delay:
    """``latency_frames`` periods of delay: :meth:`push` gives back what was pushed that many calls earlier
    (the first pushes give the first value)."""

    def __init__(self, latency_frames: int) -> None:
        self.latency_frames = int(latency_frames)
        self._buffer: deque = deque(maxlen=self.latency_frames + 1)

    def push(self, *values: Any) -> tuple:
        if not self.latency_frames:
            return values
        self._buffer.append(values)
        return self._buffer[0]

    def clear(self) -> None:
        self._buffer.clear()
