"""The trace of a run: one row per twist sent, then one final row with the state the run ended in.

A row holds ``s``, ``s_d`` and ``s - s_d`` over every feature of the run (NaN where its phase does not use a
feature, or where no observation was made: a joint-space move, the end state after a lost feature or a plant stop),
``||s - s_d||``, the twist sent from it (zero on the final row), the true pose before the twist, whether a velocity
limit scaled it, and its phase; on a robot, also the joint velocities ``qdot`` that the twist commanded and the
joint values ``q`` at the end of its period (the plant's ``StepInfo``; NaN on the final row). A row is added at each
observation; the twist completes it. A row left without a twist is the final one when the run ends there, and is
dropped when a phase ends and the next one observes again.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Trace"]


class Trace:
    """Preallocated rows (at most ``cap``) over ``k`` feature components."""

    def __init__(self, cap: int, k: int) -> None:
        self.E = np.empty((cap, k))  # each row written whole when it is added: pages are touched as the run goes
        self.S = np.empty((cap, k))
        self.SD = np.empty((cap, k))
        self.ST = np.empty((cap, k))  #: the exact features of the same instant (ground truth), for estimate errors
        self.Q: np.ndarray | None = None  #: (cap, nq), made at the first joint values a plant reports
        self.QD: np.ndarray | None = None  #: (cap, nqdot), made at the first joint velocities it reports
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

    def observed(
        self,
        phase: int,
        cMo: np.ndarray,
        sl: slice | None = None,
        e=None,
        en: float = np.nan,
        s=None,
        s_d=None,
        s_true=None,
    ) -> int:
        """A new row: the pose (and ``s``, ``s_d``, the error, the exact ``s_true``) of an observation, or of a
        period without one; its index."""
        i = self.n
        self.CM[i], self.PH[i] = cMo, phase
        if sl is None:
            self.E[i] = self.S[i] = self.SD[i] = self.ST[i] = np.nan
            self.EN[i], self.OBS[i] = np.nan, False
        else:
            if sl.stop - sl.start != self.E.shape[1]:
                self.E[i] = self.S[i] = self.SD[i] = self.ST[i] = np.nan
            self.E[i, sl], self.EN[i], self.OBS[i] = e, en, True
            self.S[i, sl] = np.nan if s is None else s
            self.SD[i, sl] = np.nan if s_d is None else s_d
            self.ST[i, sl] = np.nan if s_true is None else s_true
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

    def sent(self, T: np.ndarray, limited: bool, info=None) -> None:
        """The twist sent from the last row; on a robot, the joint velocities it commanded and the joint values
        it led to (``info``: the plant's :class:`~vservo_sim.sim.plant.StepInfo`)."""
        i = self.n - 1
        self.TS[i], self.LIM[i] = T, limited
        if info is not None:
            if info.q is not None:
                self.Q = self._put(self.Q, i, info.q)
            if info.qdot is not None:
                self.QD = self._put(self.QD, i, info.qdot)
        self.open = False

    def _put(self, a: np.ndarray | None, i: int, v: np.ndarray) -> np.ndarray:
        """``a[i] = v``; ``a`` made at the first call (NaN, one row per row of the trace)."""
        v = np.asarray(v, dtype=float).reshape(-1)
        if a is None:
            a = np.full((len(self.EN), v.size), np.nan)
        a[i] = v
        return a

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

