"""The phases of a run: a scenario without ``[[phases]]`` is one visual phase; a scenario with them runs visual
tasks and joint-space moves in sequence on one plant (paper §5.3).

"The robot task is defined by two successive visual servoing sub-tasks": each visual phase has its own features,
desired value, secondary task and stop rule (a duration, a number of periods, or convergence), and starts from
wherever the previous phase left the robot; a joint-space phase moves the arm to given joint values (absolute, or
relative to where the phase starts) at a bounded speed, all joints arriving together.

A visual phase with ``desired = "start"`` takes ``s_d`` from its first image and ``L`` at ``s_d`` (with its kernel,
for a ``kernel`` secondary task) from the simulator's pose at the phase's start: ground truth, as the paper's
simulator does ("knowing the height of this segment, the simulator can compute the interaction matrix"), and
labelled ``L_d_from = "ground_truth"`` in the phase's summary. The control itself sees only the measured features.
The scenario is not written to: a phase's ``s_d`` is held by its :class:`~vservo_sim.loop.period.VisualTask`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.filters import make_filter
from ..control.task import TaskError, TaskFunction, VelocityLimits
from ..control.terms import OnlineTerms
from ..features import DegenerateGeometryError
from ..scenario.scenario import JointsPhaseSpec, Scenario, ScenarioError, VisualPhaseSpec
from ..scenario.task import make_task, phase_secondary
from ..sim.cart_metrics import MetricsError, corner_metrics, wall_metrics
from ..sim.plant import JointPlant, Plant
from .period import VisualTask

__all__ = ["Step", "check_phases", "plan", "start_visual", "joint_target", "positions_metrics"]


@dataclass(frozen=True)
class Step:
    """One phase as the loop runs it: at most ``budget`` twists, ending ``budget_status`` when they are spent;
    ``sl``: its features' columns in the run's trace; ``spec`` None for a scenario without phases."""

    index: int
    name: str
    kind: str
    budget: int
    budget_status: str
    sl: slice
    spec: VisualPhaseSpec | JointsPhaseSpec | None


def _budget(ph: VisualPhaseSpec | JointsPhaseSpec, dt: float) -> tuple[int, str]:
    if ph.kind == "joints":
        return max(1, round(ph.spec.max_duration / dt)), "timeout"
    stop = ph.spec.stop
    by_time = round(stop.duration / dt) if stop.duration is not None else None
    if stop.max_iterations is not None and (by_time is None or stop.max_iterations <= by_time):
        return max(1, stop.max_iterations), "max_iterations"
    return max(1, by_time), "completed"


def plan(sc: Scenario, max_iterations: int | None = None) -> list[Step]:
    """The phases of ``sc`` in order. Without ``[[phases]]``: one visual phase of ``task.stop.max_iterations``
    twists (``max_iterations`` overrides it); with them, ``max_iterations`` caps the whole run instead."""
    if sc.phases is None:
        n = sc.stop.max_iterations if max_iterations is None else int(max_iterations)
        return [Step(0, sc.name, "visual", n, "max_iterations", slice(0, sc.features.size), None)]
    steps, offset = [], 0
    for i, ph in enumerate(sc.phases):
        k = ph.features.size if ph.kind == "visual" else 0
        budget, status = _budget(ph, sc.dt)
        steps.append(Step(i, ph.name, ph.kind, budget, status, slice(offset, offset + k), ph))
        offset += k
    return steps


def check_phases(sc: Scenario, plant: Plant) -> None:
    """Refuse, before anything runs, a phase list that this plant cannot run (names the phase and the key).

    Raises:
        ScenarioError: a joint-space phase on a plant without an arm, a target of the wrong length, or an absolute
            joint target outside the joint limits.
    """
    for i, ph in enumerate(sc.phases or []):
        if ph.kind != "joints":
            continue
        key = f"{sc.path}: phases[{i}] ({ph.name})"
        if not isinstance(plant, JointPlant):
            raise ScenarioError(f"{key}: a joint-space phase needs a robot with an arm; robot {plant.robot!r} has none")
        lower, upper = plant.joint_limits
        target = np.asarray(ph.spec.target, dtype=float)
        if target.shape != lower.shape:
            raise ScenarioError(f"{key}.target: the arm has {lower.size} joints, got {target.size} values")
        rel = np.asarray(ph.spec.relative or [False] * target.size, dtype=bool)
        bad = [j for j in range(target.size) if not rel[j] and not lower[j] <= target[j] <= upper[j]]
        if bad:
            j = bad[0]
            raise ScenarioError(
                f"{key}.target: joint {j + 1} at {target[j]:.4f} rad is outside its limits"
                f" [{lower[j]:.4f}, {upper[j]:.4f}]"
            )


def start_visual(
    sc: Scenario, step: Step, plant: Plant, task: TaskFunction | None, entry: dict[str, Any]
) -> VisualTask | tuple[str, str]:
    """The task a visual phase runs, built where the plant is now; or ``(status, message)`` when it cannot start
    (its features have no image there, or its secondary task cannot be built)."""
    if step.spec is None:  # a scenario without phases: its own features, s_d and task
        stop = sc.stop
        task = make_task(sc) if task is None else task
        terms = None
        if sc.spec.task.terms == "estimated" and task.mode != "desired":
            terms = OnlineTerms(sc.features, sc.dt, sc.spec.task.terms_guess)
        return VisualTask(
            sc.features, sc.s_d, task, stop.error_sq_below, stop.diverge_above, stop.at_convergence, terms
        )
    ph: VisualPhaseSpec = step.spec  # type: ignore[assignment]
    feats = ph.features
    plant.set_features(feats, supply_terms=ph.interaction != "desired")
    if ph.from_start:
        cdMo = plant.cMo_true  # ground truth: L at the phase's start (see the module's docstring)
        try:
            feats.project(cdMo)
            L_d = feats.interaction(cdMo)
        except DegenerateGeometryError as exc:  # not in front of the camera: nothing to see, as a lost feature
            return "lost", f"its features have no image at the phase's start: {exc}"
        entry["L_d_from"] = "ground_truth"
        s_d = None  # the phase's first image
    else:
        cdMo, L_d, s_d = ph.desired_cMo, ph.L_d, ph.features.s_d
    estimator = None
    if sc.feedforward is not None:
        ff = sc.feedforward.model_dump()
        estimator = make_filter(ff.pop("filter"), feats.size, sc.dt, **ff)
    try:
        secondary = phase_secondary(ph, L_d, cdMo)
        task = TaskFunction(
            L_d, ph.lam, sc.dt, mode=ph.interaction, secondary=secondary,
            limits=None if ph.spec.limits is None else VelocityLimits(ph.spec.limits.max, ph.spec.limits.mode),
            estimator=estimator, allowed=ph.allowed, angle_mask=feats.angle_mask,
        )  # fmt: skip
    except (TaskError, ScenarioError) as exc:
        return "error", str(exc)
    stop = ph.spec.stop
    return VisualTask(feats, s_d, task, stop.error_sq_below, stop.diverge_above, sc.stop.at_convergence)


def joint_target(plant: JointPlant, spec) -> tuple[np.ndarray, str]:
    """A joint-space phase's target from where the arm is now, and why it cannot be reached ("" when it can)."""
    q_start = np.asarray(plant.q, dtype=float)
    target = np.asarray(spec.target, dtype=float) + np.where(
        np.asarray(spec.relative or [False] * len(spec.target), dtype=bool), q_start, 0.0
    )
    lower, upper = plant.joint_limits
    outside = np.flatnonzero((target < lower) | (target > upper))
    if outside.size:
        j = int(outside[0])
        return target, f"joint {j + 1}'s target {target[j]:.4f} rad is outside its limits"
    return target, ""


def positions_metrics(ph: VisualPhaseSpec | None, positions: list[np.ndarray]) -> dict[str, Any]:
    """The ground-truth figures of a phase's camera path (its ``metrics`` table), or ``{}``."""
    m = None if ph is None else ph.spec.metrics
    if m is None or len(positions) < 2:
        return {}
    try:
        if m.type == "wall":
            return wall_metrics(positions, m.point, m.normal, m.direction)
        return corner_metrics(positions, m.point, m.direction)
    except MetricsError as exc:
        return {"metrics_error": str(exc)}
