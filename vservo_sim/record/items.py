"""What the ``log_*`` calls hand to the writer, in order, through the queue (or inline)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class _Step:
    """One control period, copied: the caller may reuse its buffers once log_step returns. Its vectors are
    packed in one array (``values``: ``s``, ``s_d``, ``error`` of ``n`` values each, ``T_S``, ``wMc`` row by
    row, then ``s_true`` if any), which a batch pickles as one buffer, not six."""

    iteration: int
    t: float
    values: np.ndarray
    n: int
    error_norm: float
    image: np.ndarray | None
    scalars: tuple[tuple[str, float], ...]
    view: bool  #: a view step (``view_every``): the image and the drawings are logged with it

    @staticmethod
    def pack(s, s_d, error, T_S, wMc: np.ndarray, s_true=None) -> np.ndarray:
        """The ``values`` of a step (a new array), in the order the properties read them."""
        parts = [np.ravel(s), np.ravel(s_d), np.ravel(error), np.ravel(T_S), np.ravel(wMc)]
        return np.concatenate(parts if s_true is None else [*parts, np.ravel(s_true)], dtype=float)

    @property
    def s(self) -> np.ndarray:
        return self.values[: self.n]

    @property
    def s_d(self) -> np.ndarray:
        return self.values[self.n : 2 * self.n]

    @property
    def error(self) -> np.ndarray:
        return self.values[2 * self.n : 3 * self.n]

    @property
    def T_S(self) -> np.ndarray:
        return self.values[3 * self.n : 3 * self.n + 6]

    @property
    def wMc(self) -> np.ndarray:
        return self.values[3 * self.n + 6 : 3 * self.n + 22].reshape(4, 4)

    @property
    def s_true(self) -> np.ndarray | None:
        return self.values[3 * self.n + 22 :] if len(self.values) > 3 * self.n + 22 else None


@dataclass(frozen=True)
class _View:
    """The view of the run's last step when it was not a view step, logged at close: its image, its
    features drawn, the camera path to it, and the robot's links at it."""

    step: _Step
    links: _Links | None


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


@dataclass(frozen=True)
class _Batch:
    """Items handed to a worker at once, numbered in order: a batch handed over twice (after an interruption
    in the middle of a hand-over) is written once."""

    seq: int
    items: list


@dataclass(frozen=True)
class _Close:
    """The last frame to the recording process: write everything, log ``summary_text`` (strict JSON, or
    None), finish the file."""

    summary_text: str | None


_STOP = object()


def _describe(item: object) -> str:
    """Where a failure happened, for the error message: ``iteration <i>``, the robot links, or the scalars."""
    if isinstance(item, _Step):
        return f"iteration {item.iteration}"
    if isinstance(item, _View):
        return f"iteration {item.step.iteration}"
    if isinstance(item, _Phase):
        return f"the phase {item.name!r}"
    return "the robot links" if isinstance(item, _Links) else "the extra scalars"
