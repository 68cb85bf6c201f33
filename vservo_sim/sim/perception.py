"""What the controller reads of the true features: the scenario's ``[perturbations]``, applied in one place for
the ideal camera, the rendered plants and the batch (docs/robustness.md).

- belief: the controller converts pixels with the intrinsics it believes
  (:meth:`vservo_sim.pinhole.calibration.CameraBelief.perceive_features`, and its batched form): each feature
  moves as its class says (``shift_principal_point`` on the feature the image measures for it, then ``dims``
  for the focal scale);
- noise: Gaussian, ``sigma`` pixels (``sigma / fx`` normalized), per component as each class's
  :meth:`vservo_sim.features.Feature.noise_sigma` says, drawn from the run's seeded generator;
- latency: the features (and their 3D terms) observed are those of ``latency_frames`` periods earlier.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from ..features import FeatureSet

__all__ = ["noise_sigma", "Delay"]


def noise_sigma(features: FeatureSet, s: np.ndarray, sigma: float | np.ndarray) -> np.ndarray | float:
    """Per-component standard deviation of ``sigma`` (normalized) pixel noise on ``s`` (k, or N x k with
    ``sigma`` N x 1): each feature's :meth:`~vservo_sim.features.Feature.noise_sigma`; ``sigma`` itself when
    no feature has second moments or is estimated from others (every component gets it)."""
    if not any(2 in f.dims or f.estimated for f in features.features):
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
