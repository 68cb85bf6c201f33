"""One control period (§4), of a visual task or of a joint-space move: what the plant saw, what was sent, and
whether it ends the phase.

A visual period: observe ``s``; ``e_s = s - s_d`` (angles wrapped); the stop rules (:mod:`.stop`); unless the
period may send nothing more, ``T_S = -lambda e - de/dt`` from the task function (Eqs. 42-47), applied to the
plant. A joint-space period: the arm moves towards its target at a bounded speed, every joint arriving together.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..control.task import TaskError, TaskFunction
from ..control.terms import OnlineTerms
from ..features import FeatureSet, wrap_angle
from ..sim.plant import Observation, Plant, StepInfo
from .run_result import PLANT_STOPS
from .stop import arrived, diverged_message, error_stop, nonfinite_message

__all__ = ["VisualTask", "Period", "visual_period", "joint_period"]


@dataclass(slots=True)
class VisualTask:
    """A visual task as a period runs it: the features, ``s_d`` (None: the phase's first image), the task
    function, the stop rule (``error_sq_below`` None: no convergence rule) and, for ``terms = "estimated"``,
    the on-line estimator of the 3D terms (:mod:`vservo_sim.control.terms`; None: the plant's ground truth)."""

    features: FeatureSet
    s_d: np.ndarray | None
    task: TaskFunction
    error_sq_below: float | None
    diverge_above: float
    at_convergence: bool
    terms: OnlineTerms | None = None
    mask: np.ndarray = field(init=False)
    has_angles: bool = field(init=False)

    def __post_init__(self) -> None:
        self.mask = self.features.angle_mask
        self.has_angles = bool(self.mask.any())


@dataclass(slots=True)
class Period:
    """What one period did. ``end``: the status that ends its phase here (None: the phase goes on)."""

    obs: Observation | None = None
    e: np.ndarray | None = None
    en: float = math.nan
    T: np.ndarray | None = None  #: the twist sent (None: none was)
    info: StepInfo | None = None
    limited: bool = False
    cMo: np.ndarray | None = None  #: the true pose before the twist
    wMc: np.ndarray | None = None  #: the camera before the twist (when recording)
    links: dict | None = None  #: the robot's links before the twist (when recording)
    converged: bool = False  #: the error met the convergence rule (the phase ends there if ``at_convergence``)
    terms: list[dict] | None = None  #: the 3D terms the control used, when estimated (one dict per feature)
    end: str | None = None
    message: str = ""


def _plant_stop(p: Period, info: StepInfo) -> None:
    """A plant that reports a stop ends the phase: a status of its own (:data:`PLANT_STOPS`) or ``error``."""
    p.end = info.status if info.status in PLANT_STOPS else "error"
    p.message = f"plant: {info.status}: {info.message}"


def visual_period(
    plant: Plant, vt: VisualTask, it: int, *, send: bool, record: bool, on_frame: Callable[[], None] | None = None
) -> Period:
    """Observe, check the stop rules, and (when ``send``) compute and apply the twist; ``it`` is the run's row.

    Raises:
        TaskError: the task needs 3D terms (``current``, ``mean``) and the plant supplies none.
    """
    obs = plant.observe(on_frame=on_frame)
    if obs.status != "ok":
        return Period(obs=None, cMo=obs.cMo_true, end="lost", message=obs.message)
    if vt.s_d is None:  # the phase's first image: a constant extraction bias cancels out
        vt.s_d = np.array(obs.s, dtype=float)
    e_s = obs.s - vt.s_d
    if vt.has_angles:
        e_s[vt.mask] = wrap_angle(e_s[vt.mask])
    # weighted features (§3.2.5): the stop rules read the error the task drives, D (s - s_d)
    e_w = e_s if obs.weights is None else obs.weights * e_s
    en = math.sqrt(float(e_w @ e_w))
    p = Period(obs=obs, e=e_s, en=en, cMo=obs.cMo_true)
    if vt.terms is not None:  # every observation updates the estimate, whether a twist follows or not
        p.terms = vt.terms.observe(obs.s, obs.terms)
    if record:  # the state the image was taken in, before the twist moves it
        p.wMc, p.links = plant.wMc, plant.link_poses()
    rule = error_stop(en, vt.error_sq_below, vt.diverge_above)
    if rule == "diverged":
        p.end, p.message = "diverged", diverged_message(en, vt.diverge_above, it)
        return p
    if rule == "converged":
        p.converged = True
        if vt.at_convergence:
            p.end = "converged"
            return p
    if not send:
        return p
    task = vt.task
    L_c = None
    if task.mode != "desired":
        terms = obs.terms if p.terms is None else p.terms
        if terms is None:
            raise TaskError(f"interaction {task.mode!r} needs 3D terms, and the plant supplies none")
        L_c = vt.features.interaction_from(obs.s, terms)
    T = task.step(e_s, L_c) if obs.weights is None else task.step(e_s, L_c, obs.weights)
    if not math.isfinite(sum(T.tolist())):  # inf or NaN in any component (cheaper than np.isfinite on 6 values)
        p.end, p.message = "diverged", nonfinite_message("the twist T_S", it)
        return p
    p.T, p.limited = T, task.limited
    info = plant.apply(T)
    task.commit(info.T_S_applied)
    if vt.terms is not None:
        vt.terms.moved(info.T_S_applied)
    p.info = info
    if info.status != "ok":
        _plant_stop(p, info)
    return p


def joint_period(plant, target: np.ndarray, max_speed: float, tolerance: float, *, send: bool, record: bool) -> Period:
    """One period of a joint-space move to ``target``: ``end = "completed"`` once arrived (:func:`arrived`);
    otherwise (when ``send``) every joint moves so that all arrive together, the fastest at ``max_speed``."""
    q = plant.q
    if arrived(q, target, tolerance):
        return Period(end="completed")
    if not send:
        return Period()
    rem = target - q
    dt = plant.dt
    rate = rem / max(dt, float(np.max(np.abs(rem))) / max_speed)
    p = Period(cMo=plant.cMo_true)
    if record:
        p.wMc, p.links = plant.wMc, plant.link_poses()
    info = plant.apply_joint_velocity(rate)
    p.T, p.limited, p.info = info.T_S_applied, bool(info.limited), info
    if info.status != "ok":
        _plant_stop(p, info)
    return p
