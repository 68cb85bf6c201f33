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
    """What a run produced: the per-period trace (arrays, one row per period, :mod:`vservo_sim.loop.trace`) and
    the summary (JSON-ready).

    The columns of ``s``, ``s_d`` and ``e`` are the feature components named in ``labels`` (``cylinder0.rho1``,
    ...: :attr:`vservo_sim.features.FeatureSet.labels`); :meth:`named` gives them by name. A row holds NaN where
    no observation was made (a joint-space move, the state after a lost feature) or where its phase does not use
    a feature. ``T_S`` is zero on the final row (the state the run ended in: no twist was sent from it).
    """

    summary: dict[str, Any]
    """What ``summary.json`` holds (JSON-ready): status, message, iterations, final error, the plant's part..."""
    labels: list[str]
    """The feature components, one per column of ``s``, ``s_d`` and ``e``."""
    iters: np.ndarray
    """(n,) the row's iteration."""
    t: np.ndarray
    """(n,) time (s) of the row's observation."""
    error: np.ndarray
    """(n, k) ``e = s - s_d``, angles wrapped to (-pi, pi]."""
    error_norm: np.ndarray
    """(n,) ``||s - s_d||``."""
    T_S: np.ndarray
    """(n, 6) the twist sent ``(v, omega)``, camera frame."""
    cMo: np.ndarray
    """(n, 4, 4) the true pose of the target in the camera frame, before the twist (ground truth)."""
    limited: np.ndarray
    """(n,) whether a velocity limit scaled this twist."""
    phase: np.ndarray | None = None
    """(n,) index of each row's phase (phased runs only)."""
    phase_names: list[str] | None = None
    """The phases' names, by index (phased runs only)."""
    s: np.ndarray | None = None
    """(n, k) the features ``s`` the controller measured (from the image on a rendered plant)."""
    s_d: np.ndarray | None = None
    """(n, k) the desired features ``s_d`` the row's error was taken against."""
    s_true: np.ndarray | None = None
    """(n, k) the exact features of the same instants (ground truth: the projection of the true pose), for the
    error of what the controller measured or estimated."""
    estimated: np.ndarray | None = None
    """(k,) which components are estimated from other measurements (a pose from the image points: PBVS, 2½-D);
    the trace gives their error against ``s_true``."""
    q: np.ndarray | None = None
    """(n, nq) a robot's joint values at the end of the row's period (``StepInfo.q``); None on the ideal camera."""
    qdot: np.ndarray | None = None
    """(n, nqdot) the joint velocities the row's twist commanded (``StepInfo.qdot``: the UR5's six joints; the
    cart's ``(v, omega, q1dot, q2dot, q3dot)``); None on the ideal camera."""
    terms_labels: list[str] | None = None  #: the estimated 3D terms (``task.terms = "estimated"``), else None
    terms_estimated: np.ndarray | None = None  #: (n, m) their estimates at each observation (NaN: none)
    terms_true: np.ndarray | None = None  #: (n, m) the ground truth at the same instants

    @property
    def status(self) -> str:
        """How the run ended (one of :data:`STATUSES`)."""
        return self.summary["status"]

    @property
    def e(self) -> np.ndarray:
        """(n, k) ``s - s_d`` (the same array as :attr:`error`)."""
        return self.error

    def named(self, array: str = "e") -> dict[str, np.ndarray]:
        """The columns of ``"s"``, ``"s_d"`` or ``"e"`` by feature component: ``{"cylinder0.rho1": (n,), ...}``.

        Raises:
            ValueError: another name.
        """
        if array not in ("s", "s_d", "e"):
            raise ValueError(f"named: expected 's', 's_d' or 'e', got {array!r}")
        values = getattr(self, array)
        return {label: values[:, j] for j, label in enumerate(self.labels)}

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
