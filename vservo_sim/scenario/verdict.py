"""A scenario's pose verdict: where its runs ended against its desired pose, split along ``ker L(s_d)``
(:mod:`vservo_sim.linkage.pose_error`), for one run (``runner``) and for N (``sim.batch``) alike."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..linkage.pose_error import NO_DESIRED_POSE, PoseTolerance, pose_verdicts
from .scenario import JointsPhaseSpec, Scenario, VisualPhaseSpec

__all__ = ["scenario_pose_verdicts", "tolerance_of"]


def tolerance_of(sc: Scenario) -> PoseTolerance:
    """``task.pose_tolerance`` of the scenario (its defaults when the file has none)."""
    t = sc.spec.task.pose_tolerance
    return PoseTolerance(float(t.translation_m), float(t.rotation_deg))


def scenario_pose_verdicts(
    sc: Scenario, final_cMo: np.ndarray, phase: VisualPhaseSpec | JointsPhaseSpec | None = None
) -> list[dict[str, Any]]:
    """One verdict per final pose (N x 4 x 4 or 4 x 4): ground truth against the desired pose, for measuring
    only (the controller never sees it). With ``[[phases]]``, against the desired pose of ``phase``, the phase
    the run ended in (default: the last one)."""
    if sc.phases is None:
        desired, L_d, why = sc.desired_cMo, sc.L_d, NO_DESIRED_POSE
    else:
        phase = sc.phases[-1] if phase is None else phase
        desired = L_d = None
        if isinstance(phase, JointsPhaseSpec):
            why = f"no desired pose to compare with: the run ended in the joint move {phase.name!r}"
        else:
            desired, L_d = phase.desired_cMo, phase.L_d
            why = (f"no desired pose to compare with: phase {phase.name!r} takes its first image as s_d"
                   if phase.from_start else NO_DESIRED_POSE)
    if desired is None or L_d is None:
        return pose_verdicts(final_cMo, None, None, why_none=why)
    return pose_verdicts(final_cMo, desired, L_d, tolerance_of(sc))
