"""A scenario's pose verdict: where its runs ended against its desired pose, split along ``ker L(s_d)``
(:mod:`vservo_sim.linkage.pose_error`), for one run (``runner``) and for N (``sim.batch``) alike."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..linkage.pose_error import NO_DESIRED_POSE, PoseTolerance, pose_verdicts
from .scenario import Scenario

__all__ = ["scenario_pose_verdicts", "tolerance_of"]

#: What a phased scenario's summary says (each visual phase has its own desired value).
PHASED = "no single desired pose: a scenario with [[phases]] has one desired value per visual phase"


def tolerance_of(sc: Scenario) -> PoseTolerance:
    """``task.pose_tolerance`` of the scenario (its defaults when the file has none)."""
    t = sc.spec.task.pose_tolerance
    return PoseTolerance(float(t.translation_m), float(t.rotation_deg))


def scenario_pose_verdicts(sc: Scenario, final_cMo: np.ndarray) -> list[dict[str, Any]]:
    """One verdict per final pose (N x 4 x 4 or 4 x 4): ground truth against ``sc.desired_cMo``, for measuring
    only (the controller never sees it)."""
    if sc.phases is not None:
        return pose_verdicts(final_cMo, None, None, why_none=PHASED)
    if sc.desired_cMo is None:
        return pose_verdicts(final_cMo, None, None, why_none=NO_DESIRED_POSE)
    return pose_verdicts(final_cMo, sc.desired_cMo, sc.L_desired(), tolerance_of(sc))
