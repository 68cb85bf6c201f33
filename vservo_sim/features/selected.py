"""A feature that keeps some components of another (e.g. only the length of a segment, Eq. 37, or
(Xc, Yc) of an ellipse)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import DegenerateGeometryError, Feature
from .shapes import ImageShape, Solid

__all__ = ["SelectedFeature"]


class SelectedFeature(Feature):
    """Keep some components of another feature (e.g. only the length ``l`` of a segment, Eq. 37).

    The kept components' interaction rows are the base feature's rows; the other components of the base
    ``s`` (needed by those rows) travel in the terms as ``full_s``. The image measures the base feature
    (:meth:`measured`), of which the selection keeps its components: a selection is tracked, drawn and
    checked in view wherever its base is. ``kind`` is the base's, for names and reports only.
    """

    def __init__(self, base: Feature, labels: list[str]) -> None:
        unknown = [lab for lab in labels if lab not in base.labels]
        if unknown or not labels:
            raise ValueError(f"{base.kind}: no component(s) {unknown or labels} (it has {list(base.labels)})")
        self.base = base
        self.index = np.array([base.labels.index(lab) for lab in labels])
        self.labels = tuple(labels)  # type: ignore[misc]
        self.angles = tuple(bool(base.angles[i]) for i in self.index)  # type: ignore[misc]
        self.dims = tuple(int(base.dims[i]) for i in self.index)  # type: ignore[misc]
        self.kind = base.kind  # type: ignore[misc]

    def project(self, cMo: np.ndarray) -> np.ndarray:
        return self.base.project(cMo)[self.index]

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        return {"full_s": self.base.project(cMo), "base_terms": self.base.terms(cMo)}

    def interaction_from(self, s: np.ndarray, *, full_s: np.ndarray, base_terms: dict[str, Any]) -> np.ndarray:
        full = np.array(full_s, dtype=float)
        full[self.index] = s
        return self.base.interaction_from(full, **base_terms)[self.index]

    def shift_principal_point(self, s: np.ndarray, dX: float, dY: float) -> np.ndarray:
        """The kept components as the base shifts them, where they alone determine it (a centre, a length, an
        angle); plants shift the measured base instead (:meth:`measured`), which always can.

        Raises:
            DegenerateGeometryError: a kept component's shift needs a component not kept (a line's ``rho``
                without its ``theta``).
        """
        full = np.full(self.base.size, np.nan)
        full[self.index] = s
        out = self.base.shift_principal_point(full, dX, dY)[self.index]
        if np.isnan(out).any():
            raise DegenerateGeometryError(
                f"{self.describe()}: the shift of a principal point on these components needs the others"
            )
        return out

    def image_shapes(self, s: np.ndarray) -> list[ImageShape]:
        """The base's shapes that the kept components determine (the others are unknown, NaN)."""
        full = np.full(self.base.size, np.nan)
        full[self.index] = s
        return self.base.image_shapes(full)

    def solids(self) -> list[Solid]:
        return self.base.solids()

    def measured(self) -> Feature:
        return self.base.measured()

    @property
    def estimated(self) -> bool:  # type: ignore[override]
        return self.base.estimated

    def at_desired_pose(self, cdMo: np.ndarray) -> None:
        self.base.at_desired_pose(cdMo)

    def from_measured(self, s_m: np.ndarray) -> np.ndarray:
        return self.base.from_measured(s_m)[self.index]

    def to_measured(self, s: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
        """The measured base's values with the kept components set from ``s`` and the others from ``prior``.

        Raises:
            DegenerateGeometryError: no ``prior``: the kept components alone do not give the base.
        """
        if prior is None:
            raise DegenerateGeometryError(
                f"{self.describe()}: the components {list(self.labels)} alone do not determine the full feature "
                "(start the tracker from a pose: init(image, cMo=...))"
            )
        full = np.array(self.base.from_measured(prior), dtype=float)
        full[self.index] = s
        return self.base.to_measured(full, prior)

    def describe(self) -> str:
        return f"{self.base.describe()} [{', '.join(self.labels)}]"
