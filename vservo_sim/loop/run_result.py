"""What a run produces (:class:`RunResult`: the trace and the summary), its statuses, and the pieces of a
summary (:mod:`vservo_sim.loop.runner` builds it)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..control.filters import FilterError
from ..control.task import TaskError
from ..errors import RecordingError
from ..features import DegenerateGeometryError
from ..sim.plant import Plant

__all__ = ["RunResult", "STATUSES", "PLANT_STOPS"]

#: Errors that end a run with status ``error`` (anything else is a bug and propagates): the control law's, and
#: a recorder's failure (the run cannot give what was asked of it).
RUN_ERRORS = (
    TaskError, DegenerateGeometryError, FilterError, np.linalg.LinAlgError, FloatingPointError, RecordingError,
)  # fmt: skip

#: Plant stops that are run statuses of their own (anything else a plant reports is ``error``).
PLANT_STOPS = ("joint_limit", "singular", "collision", "slip")
#: Every status a run can end with (``completed``: its last phase ran its duration, or its joint move arrived;
#: ``timeout``: a joint move had not arrived after its ``max_duration``).
STATUSES = (
    "converged", "max_iterations", "completed", "lost", "diverged", *PLANT_STOPS, "timeout", "error", "interrupted",
)  # fmt: skip


@dataclass
class RunResult:
    """What a run produced: the per-period trace (arrays) and the summary (JSON-ready)."""

    summary: dict[str, Any]
    labels: list[str]
    iters: np.ndarray
    t: np.ndarray
    error: np.ndarray  #: (n, k) s - s_d, angles wrapped
    error_norm: np.ndarray
    T_S: np.ndarray  #: (n, 6) the twist sent
    cMo: np.ndarray  #: (n, 4, 4) before the twist
    limited: np.ndarray  #: (n,) bool, a velocity limit scaled this twist
    phase: np.ndarray | None = None  #: (n,) index of each row's phase (phased runs only)
    phase_names: list[str] | None = None
    terms_labels: list[str] | None = None  #: the estimated 3D terms (``task.terms = "estimated"``), else None
    terms_estimated: np.ndarray | None = None  #: (n, m) their estimates at each observation (NaN: none)
    terms_true: np.ndarray | None = None  #: (n, m) the ground truth at the same instants

    @property
    def status(self) -> str:
        return self.summary["status"]

    def cMo_tu(self) -> np.ndarray:
        """(n, 6): translation and theta-u (radians) of each recorded cMo."""
        out = np.empty((len(self.iters), 6))
        out[:, :3] = self.cMo[:, :3, 3]
        for i, M in enumerate(self.cMo):
            out[i, 3:] = pin.log3(M[:3, :3])
        return out


def pose_dict(cMo: np.ndarray) -> dict[str, list[float]]:
    return {
        "t": [float(x) for x in cMo[:3, 3]],
        "thetau_deg": [float(x) for x in np.rad2deg(pin.log3(cMo[:3, :3]))],
    }


def step_scalars(info) -> dict[str, float] | None:
    """What a robot plant reports per step, for the recording: joint velocities and cond(J)."""
    out: dict[str, float] = {}
    if info.qdot is not None:
        out.update({f"qdot/{j}": float(v) for j, v in enumerate(info.qdot)})
    if info.cond is not None:
        out["cond_J"] = float(info.cond)
    out.update(info.scalars)
    return out or None


def true_pose(plant: Plant) -> np.ndarray | None:
    try:
        return np.array(plant.cMo_true, dtype=float)
    except Exception:  # noqa: BLE001 (the pose is a nicety; the run's status and trace are what matter)
        return None


def plant_summary(plant: Plant, into: dict[str, Any]) -> None:
    """Merge ``plant.summary()`` into the run summary's ``plant`` entry; a failing summary is noted, not raised
    (the summary must not lose the run)."""
    try:
        into.update(plant.summary())
    except Exception as exc:  # noqa: BLE001
        into["summary_error"] = f"{type(exc).__name__}: {exc}"


def summary_head(sc, plant: Plant, status: str, message: str, periods: int) -> dict[str, Any]:
    """The first keys of every run summary: what ran, on which plant, how it ended, how long."""
    return {
        "scenario": sc.name,
        "path": str(sc.path),
        "robot": plant.robot,
        "status": status,
        "message": message,
        "iterations": periods,
        "sim_time": float(periods * sc.dt),
    }
