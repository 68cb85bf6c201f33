"""A feature that keeps some components of another (e.g. only the length of a segment, Eq. 37, or
(Xc, Yc) of an ellipse)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from .base import Feature

__all__ = ["SelectedFeature"]


class SelectedFeature(Feature):
    """Keep some components of another feature (e.g. only the length ``l`` of a segment, Eq. 37).

    The kept components' interaction rows are the base feature's rows; the other components of the base
    ``s`` (needed by those rows) travel in the terms as ``full_s``.
    """

    kind: ClassVar[str] = "selected"

    def __init__(self, base: Feature, labels: list[str]) -> None:
        unknown = [lab for lab in labels if lab not in base.labels]
        if unknown or not labels:
            raise ValueError(f"{base.kind}: no component(s) {unknown or labels} (it has {list(base.labels)})")
        self.base = base
        self.index = np.array([base.labels.index(lab) for lab in labels])
        self.labels = tuple(labels)  # type: ignore[misc]
        self.angles = tuple(bool(base.angles[i]) for i in self.index)  # type: ignore[misc]
        self.kind = base.kind  # type: ignore[misc]

    def project(self, cMo: np.ndarray) -> np.ndarray:
        return self.base.project(cMo)[self.index]

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        return {"full_s": self.base.project(cMo), "base_terms": self.base.terms(cMo)}

    def interaction_from(self, s: np.ndarray, *, full_s: np.ndarray, base_terms: dict[str, Any]) -> np.ndarray:
        full = np.array(full_s, dtype=float)
        full[self.index] = s
        return self.base.interaction_from(full, **base_terms)[self.index]

    def describe(self) -> str:
        return f"{self.base.describe()} [{', '.join(self.labels)}]"
