"""A scenario's task function (§4): its secondary task, velocity limits and target-motion estimator, built
from the validated ``[task]`` section (``vservo_sim.scenario.schema.Task``)."""

from __future__ import annotations

import numpy as np

from ..control.filters import make_filter
from ..control.task import ScrewMotion, SecondaryTask, TaskFunction, TrajectoryTracking, VelocityLimits, kernel_basis
from .scenario import Scenario, ScenarioError, VisualPhaseSpec

__all__ = ["make_task", "make_secondary", "phase_secondary", "oriented"]


def _secondary(spec, L_d: np.ndarray, S: np.ndarray | None, cdMo: np.ndarray | None, where: str):
    """A secondary task from its validated table; ``cdMo`` orients a kernel screw given a ``sense``."""
    if spec is None:
        return None
    if spec.type == "trajectory":
        beta = None if isinstance(spec.beta, str) else spec.beta
        return TrajectoryTracking(spec.velocity, beta)
    if spec.type == "screw":
        return ScrewMotion(spec.screw, spec.at, spec.speed, spec.ramp)
    Kb = kernel_basis(L_d) if S is None else S @ kernel_basis(L_d @ S)
    if not 0 <= spec.index < Kb.shape[1]:
        raise ScenarioError(
            f"{where}.index: the kernel of L at s_d has {Kb.shape[1]} screw(s), got index {spec.index}"
        )
    k = Kb[:, spec.index]
    if spec.sense is not None:
        if cdMo is None:
            raise ScenarioError(f"{where}.sense: needs the pose at s_d (a desired cMo, or a phase's start)")
        k = oriented(k, cdMo, np.asarray(spec.sense, dtype=float))
    return ScrewMotion(k, None, spec.speed, spec.ramp)


def oriented(k: np.ndarray, cdMo: np.ndarray, sense: np.ndarray) -> np.ndarray:
    """The kernel screw ``k`` (camera frame at ``cdMo``) or ``-k``: the one whose rotation axis, or for a
    translation (``|omega| < 1e-3 |v|``) whose velocity, points along the object-frame direction ``sense``."""
    v, w = k[:3], k[3:]
    part = w if np.linalg.norm(w) > 1e-3 * np.linalg.norm(v) else v
    return k if part @ (cdMo[:3, :3] @ sense) >= 0 else -k


def make_secondary(sc: Scenario) -> SecondaryTask | None:
    """The secondary task of ``task.secondary`` (Eqs. 52-53, a screw, or a column of Ker L at s_d).

    Raises:
        ScenarioError: ``type = "kernel"`` with an index beyond the kernel's dimension.
    """
    if sc.secondary is None:
        return None
    return _secondary(sc.secondary, sc.L_desired(), sc.allowed, sc.desired_cMo, f"{sc.path}: task.secondary")


def phase_secondary(ph: VisualPhaseSpec, L_d: np.ndarray, cdMo: np.ndarray) -> SecondaryTask | None:
    """A visual phase's secondary task, with L at its s_d and the pose there (the phase's start)."""
    return _secondary(ph.spec.secondary, L_d, ph.allowed, cdMo, f"phase {ph.name}: secondary")


def make_task(sc: Scenario, secondary: SecondaryTask | None = None) -> TaskFunction:
    """The task function of a scenario (Eqs. 42-47), with its secondary task, limits and estimator.

    Args:
        secondary: a secondary task of one's own (e.g. a :class:`~vservo_sim.control.task.GeneralCost` of two
            Python functions) instead of the scenario's ``task.secondary``; it is bound to the projector at s_d.
    """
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
        secondary=make_secondary(sc) if secondary is None else secondary,
        limits=limits,
        estimator=estimator,
        allowed=sc.allowed,
        angle_mask=sc.features.angle_mask,
    )
