"""A scenario's task function (§4): its secondary task, velocity limits and target-motion estimator, built
from the validated ``[task]`` section (``vservo_sim.schema.Task``)."""

from __future__ import annotations

from .filters import make_filter
from .scenario import Scenario, ScenarioError
from .task import ScrewMotion, SecondaryTask, TaskFunction, TrajectoryTracking, VelocityLimits, kernel_basis

__all__ = ["make_task", "make_secondary"]


def make_secondary(sc: Scenario) -> SecondaryTask | None:
    """The secondary task of ``task.secondary`` (Eqs. 52-53, a screw, or a column of Ker L at s_d).

    Raises:
        ScenarioError: ``type = "kernel"`` with an index beyond the kernel's dimension.
    """
    spec = sc.secondary
    if spec is None:
        return None
    if spec.type == "trajectory":
        beta = None if isinstance(spec.beta, str) else spec.beta
        return TrajectoryTracking(spec.velocity, beta)
    if spec.type == "screw":
        return ScrewMotion(spec.screw, spec.at, spec.speed)
    L_d, S = sc.L_desired(), sc.allowed
    Kb = kernel_basis(L_d) if S is None else S @ kernel_basis(L_d @ S)
    if not 0 <= spec.index < Kb.shape[1]:
        raise ScenarioError(
            f"{sc.path}: task.secondary.index: the kernel of L at s_d has {Kb.shape[1]} screw(s),"
            f" got index {spec.index}"
        )
    return ScrewMotion(Kb[:, spec.index], None, spec.speed)


def make_task(sc: Scenario) -> TaskFunction:
    """The task function of a scenario (Eqs. 42-47), with its secondary task, limits and estimator."""
    limits = None if sc.limits is None else VelocityLimits(sc.limits.max, sc.limits.mode)
    estimator = None
    if sc.feedforward is not None:
        ff = sc.feedforward.model_dump()
        estimator = make_filter(ff.pop("filter"), sc.features.size, sc.dt, **ff)
    return TaskFunction(
        sc.L_desired(),
        sc.lam,
        sc.dt,
        mode=sc.interaction,
        secondary=make_secondary(sc),
        limits=limits,
        estimator=estimator,
        allowed=sc.allowed,
        angle_mask=sc.features.angle_mask,
    )
