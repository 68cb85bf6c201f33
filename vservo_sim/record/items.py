"""What the ``log_*`` calls hand to the writer, in order, through the queue (or inline)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class _Step:
    """One control period, copied: the caller may reuse its buffers once log_step returns."""

    iteration: int
    t: float
    s: np.ndarray
    s_d: np.ndarray
    error: np.ndarray
    error_norm: float
    T_S: np.ndarray
    wMc: np.ndarray
    image: np.ndarray | None
    scalars: tuple[tuple[str, float], ...]
    s_true: np.ndarray | None


@dataclass(frozen=True)
class _Image:
    """A camera image held back by ``image_every`` and logged at close: the run's last image."""

    iteration: int
    t: float
    image: np.ndarray


@dataclass(frozen=True)
class _Phase:
    """A phase or task transition, named, at the latest step's time."""

    name: str


@dataclass(frozen=True)
class _Links:
    """World poses ``(n, 4, 4)`` of the named robot links, at the latest step's time."""

    names: tuple[str, ...]
    poses: np.ndarray


@dataclass(frozen=True)
class _Series:
    """Extra scalars at the latest step's time."""

    items: tuple[tuple[str, float], ...]


_STOP = object()


def _describe(item: object) -> str:
    """Where a failure happened, for the error message: ``iteration <i>``, the robot links, or the scalars."""
    if isinstance(item, _Step | _Image):
        return f"iteration {item.iteration}"
    if isinstance(item, _Phase):
        return f"the phase {item.name!r}"
    return "the robot links" if isinstance(item, _Links) else "the extra scalars"
