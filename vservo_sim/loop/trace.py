"""The trace of a run: one row per twist sent, then one final row with the state the run ended in.

A row holds ``s - s_d`` over every feature of the run (NaN where its phase does not use a feature, or where no
observation was made: a joint-space move, the end state after a lost feature or a plant stop), ``||s - s_d||``,
the twist sent from it (zero on the final row), the true pose before the twist, whether a velocity limit scaled
it, and its phase. A row is added at each observation; the twist completes it. A row left without a twist is the
final one when the run ends there, and is dropped when a phase ends and the next one observes again.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Trace"]


class Trace:
    """Preallocated rows (at most ``cap``) over ``k`` feature components."""

    def __init__(self, cap: int, k: int) -> None:
        self.E = np.empty((cap, k))  # each row written whole when it is added: pages are touched as the run goes
        self.EN = np.empty(cap)
        self.TS = np.zeros((cap, 6))
        self.CM = np.empty((cap, 4, 4))
        self.LIM = np.zeros(cap, dtype=bool)
        self.PH = np.zeros(cap, dtype=int)
        self.OBS = np.zeros(cap, dtype=bool)  #: the row is an observation's
        self.terms_labels: list[str] | None = None  #: estimated 3D terms (:meth:`with_terms`), else None
        self.TE = self.TT = np.empty((cap, 0))  #: their estimates and ground truth per row (NaN: none)
        self.n = 0  #: rows
        self.open = False  #: the last row has no twist yet

    def observed(self, phase: int, cMo: np.ndarray, sl: slice | None = None, e=None, en: float = np.nan) -> int:
        """A new row: the pose (and the error) of an observation, or of a period without one; its index."""
        i = self.n
        self.CM[i], self.PH[i] = cMo, phase
        if sl is None:
            self.E[i], self.EN[i], self.OBS[i] = np.nan, np.nan, False
        else:
            if sl.stop - sl.start != self.E.shape[1]:
                self.E[i] = np.nan
            self.E[i, sl], self.EN[i], self.OBS[i] = e, en, True
        self.n += 1
        self.open = True
        return i

    def with_terms(self, labels: list[str]) -> None:
        """Hold the estimated 3D terms ``labels`` and their ground truth from now on (NaN in rows without)."""
        self.terms_labels = list(labels)
        self.TE = np.full((len(self.EN), len(labels)), np.nan)
        self.TT = np.full((len(self.EN), len(labels)), np.nan)

    def terms(self, i: int, estimated, true) -> None:
        """Row ``i``'s estimated 3D terms and their ground truth (None: not known)."""
        self.TE[i] = estimated
        self.TT[i] = np.nan if true is None else true

    def sent(self, T: np.ndarray, limited: bool) -> None:
        """The twist sent from the last row."""
        i = self.n - 1
        self.TS[i], self.LIM[i] = T, limited
        self.open = False

    def drop_open(self) -> None:
        """Remove the last row if it has no twist (its phase ended there, and the run goes on)."""
        if self.open:
            self.n -= 1
            self.OBS[self.n] = False
            self.open = False

    def last_norm(self) -> float | None:
        """``||s - s_d||`` of the run's last observation (NaN when it overflowed), or None if there was none."""
        rows = np.flatnonzero(self.OBS[: self.n])
        return float(self.EN[rows[-1]]) if rows.size else None
