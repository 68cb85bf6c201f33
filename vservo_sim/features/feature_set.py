"""A stack of features with their desired values (the ``s`` and ``s_d`` of Eq. 43)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..geometry import as_matrix, wrap_angle
from .base import Feature
from .point import Point, PointGroup, points_interaction

__all__ = ["FeatureSet"]


class FeatureSet:
    """Several features stacked: ``s = (s_1, ..., s_p)``, ``L = [L_1; ...; L_p]``.

    ``labels`` names each component of ``s``, ``kind``, index in the set, the type's component name
    (``cylinder0.rho1``); the feature sets of a run's phases, stacked (:meth:`stack`), prefix each with its
    phase (``wall.line0.rho``, ``corner.segment0.Xc``). These are the names of ``s``, ``s_d`` and ``s - s_d``
    everywhere: the trace's columns, the recording's series, the summary's ``features``.

    Args:
        features: the primitives, in stacking order.
        s_d: optional desired features (or use :meth:`set_desired_pose`).
    """

    def __init__(self, features: Sequence[Feature], s_d: np.ndarray | None = None) -> None:
        if not features:
            raise ValueError("a FeatureSet needs at least one feature")
        self.features: list[Feature] = list(features)
        self.slices: list[slice] = []
        i = 0
        for f in self.features:
            self.slices.append(slice(i, i + f.size))
            i += f.size
        self.size = i
        self.angle_mask = np.concatenate([f.angle_mask for f in self.features])
        self.labels: list[str] = []
        for k, f in enumerate(self.features):
            self.labels += [f"{f.kind}{k}.{lab}" for lab in f.labels]
        # a set made only of points gets its terms and L in one vectorised step (same values as per point)
        only_points = all(type(f) is Point for f in self.features)
        self._points = PointGroup(self.features) if only_points else None
        self._xyz = self._points.xyz if only_points else None
        self._parts: list[tuple[Any, slice, int]] | None = None
        self.s_d: np.ndarray | None = None
        if s_d is not None:
            self.set_desired(s_d)

    @classmethod
    def stack(cls, named: Sequence[tuple[str, FeatureSet]]) -> FeatureSet:
        """The sets ``(name, set)`` (a run's visual phases) stacked in order, each component named
        ``name.label`` after its own set's label."""
        out = cls([f for _, fs in named for f in fs.features])
        out.labels = [f"{name}.{lab}" for name, fs in named for lab in fs.labels]
        return out

    def set_desired(self, s_d: np.ndarray) -> None:
        s_d = np.asarray(s_d, dtype=float).reshape(-1)
        if s_d.shape != (self.size,):
            raise ValueError(f"desired features: expected {self.size} values ({self.labels}), got {s_d.size}")
        self.s_d = s_d

    def set_desired_pose(self, cdMo: np.ndarray) -> None:
        """Set ``s_d`` to the features seen from the desired pose ``cdMo`` (which each feature takes first:
        :meth:`Feature.at_desired_pose`)."""
        for f in self.features:
            f.at_desired_pose(as_matrix(cdMo))
        self.s_d = self.project(cdMo)

    def project(self, cMo: np.ndarray) -> np.ndarray:
        cMo = as_matrix(cMo)
        return np.concatenate([f.project(cMo) for f in self.features])

    def observe(self, cMo: np.ndarray, terms: bool = False) -> tuple[np.ndarray, list[dict[str, Any]] | None]:
        """``s`` and, if asked, the terms at ``cMo`` (4 x 4): for a set of points one product for both (the
        depths of the projection), else :meth:`project` and :meth:`terms`.

        Raises:
            DegenerateGeometryError: a feature has no image (the first in stacking order).
        """
        if self._points is None:
            return self.project(cMo), (self.terms(cMo) if terms else None)
        s, z = self._points.project_one(cMo)
        return s, ([{"z": zi} for zi in z.tolist()] if terms else None)

    def terms(self, cMo: np.ndarray) -> list[dict[str, Any]]:
        cMo = as_matrix(cMo)
        if self._xyz is not None:
            z = cMo[2, :3] @ self._xyz + cMo[2, 3]
            return [{"z": zi} for zi in z.tolist()]
        return [f.terms(cMo) for f in self.features]

    def interaction_from(self, s: np.ndarray, terms: Sequence[dict[str, Any]]) -> np.ndarray:
        if self._xyz is not None:
            return points_interaction(s, [t["z"] for t in terms])
        return np.vstack([f.interaction_from(s[sl], **t) for f, sl, t in zip(self.features, self.slices, terms)])

    def interaction(self, cMo: np.ndarray) -> np.ndarray:
        cMo = as_matrix(cMo)
        return np.vstack([f.interaction(cMo) for f in self.features])

    def error(self, s: np.ndarray, s_d: np.ndarray | None = None) -> np.ndarray:
        """``s - s_d`` with the angle components wrapped to (-pi, pi]."""
        if s_d is None:
            if self.s_d is None:
                raise ValueError("no desired features set: call set_desired or set_desired_pose first")
            s_d = self.s_d
        e = np.asarray(s, dtype=float) - s_d
        if self.angle_mask.any():
            m = self.angle_mask
            e[m] = wrap_angle(e[m])
        return e

    def __len__(self) -> int:
        return self.size

    def batch_parts(self) -> list[tuple[Any, slice, int]]:
        """The evaluators of the batched forms (:class:`Feature`'s ``project_batch``, ``terms_batch``,
        ``interaction_from_batch``, ``out_of_view_batch``), with the slice of ``s`` each covers and the index of
        its first feature: consecutive points as one :class:`PointGroup` (one product for all), any other
        feature itself."""
        if self._parts is None:
            parts: list[tuple[Any, slice, int]] = []
            k = 0
            while k < len(self.features):
                sl = self.slices[k]
                if type(self.features[k]) is Point:
                    j = k
                    while j < len(self.features) and type(self.features[j]) is Point:
                        j += 1
                    parts.append((PointGroup(self.features[k:j]), slice(sl.start, self.slices[j - 1].stop), k))
                    k = j
                    continue
                parts.append((self.features[k], sl, k))
                k += 1
            self._parts = parts
        return self._parts
