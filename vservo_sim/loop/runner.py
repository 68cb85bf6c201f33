"""The control loop of §4, one control period at a time, over any :class:`~vservo_sim.sim.plant.Plant`.

Each period: observe ``s``; ``e_s = s - s_d`` (angles wrapped); stop if converged, diverged or lost;
``T_S = -lambda e - de/dt`` from the task function (Eqs. 42-47); apply ``T_S`` to the plant.

A run always ends with a :class:`RunResult` whose trace holds whole periods only: a lost feature, a plant that
stops (joint limit, singularity), an error of the control law and an interruption (:class:`RunInterrupted`,
raised by the ``run`` command's signal handlers) are statuses, not exceptions. An unexpected exception (a bug)
still propagates, carrying the result up to it as ``exc.partial_result``, so the caller can write it before
the traceback shows.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..control.task import TaskError, TaskFunction
from ..features import wrap_angle
from ..scenario.plants import make_plant
from ..scenario.scenario import Scenario
from ..scenario.task import make_task
from ..sim.plant import Plant
from .interrupt import RunInterrupted
from .phases import run_phases
from .run_result import (
    PLANT_STOPS,
    RUN_ERRORS,
    STATUSES,
    RunResult,
    plant_summary,
    pose_dict,
    step_scalars,
    summary_head,
    true_pose,
)

__all__ = ["RunResult", "run", "STATUSES", "PLANT_STOPS"]

log = logging.getLogger(__name__)

class _Trace:
    """The preallocated trace of a run: row i is observation i and the twist sent from it."""

    def __init__(self, n_max: int, k: int) -> None:
        self.E = np.empty((n_max + 1, k))
        self.EN = np.empty(n_max + 1)
        self.TS = np.zeros((n_max + 1, 6))
        self.CM = np.empty((n_max + 1, 4, 4))
        self.LIM = np.zeros(n_max + 1, dtype=bool)


def run(
    sc: Scenario,
    *,
    plant: Plant | None = None,
    task: TaskFunction | None = None,
    max_iterations: int | None = None,
    recorder=None,
    progress: Callable[[int, float], None] | None = None,
) -> RunResult:
    """Run a scenario to its stop condition.

    Args:
        sc: the scenario.
        plant: the plant; default ``vservo_sim.scenario.plants.make_plant(sc)``.
        task: the task function; default ``vservo_sim.scenario.task.make_task(sc)``.
        max_iterations: overrides ``task.stop.max_iterations``.
        recorder: an object with ``log_step(...)``, ``log_robot(links)`` and ``hand_over()``
            (``vservo_sim.record.Recorder``): each period is logged ``deferred``, and the batch handed over
            right after the next frame is rendered (``Plant.observe(on_frame=...)``), when the extraction
            leaves a core to the recording process.
        progress: called as ``progress(iteration, error_norm)`` every 25 iterations.
    """
    plant = make_plant(sc) if plant is None else plant
    task = make_task(sc) if task is None and sc.phases is None else task
    if sc.phases is not None:
        return run_phases(sc, plant=plant, max_iterations=max_iterations, recorder=recorder, progress=progress)
    stop = sc.stop
    n_max = stop.max_iterations if max_iterations is None else int(max_iterations)
    feats = sc.features
    s_d = feats.s_d
    mask = feats.angle_mask
    has_angles = bool(mask.any())
    needs_L = task.mode != "desired"
    thr, div = stop.error_sq_below, stop.diverge_above
    tr = _Trace(n_max, feats.size)
    plant_limited = 0
    status, message = "max_iterations", ""
    converged_at: int | None = None
    n = 0  # rows of the trace that are whole
    sent = 0  # twists applied
    end_cMo: np.ndarray | None = None  # where the run ended, when it is not the last row's pose
    terms_source = "none"
    wall0 = time.perf_counter()
    bug: BaseException | None = None
    on_frame = None if recorder is None else recorder.hand_over
    try:
        plant.reset()
        task.reset()
        for it in range(n_max + 1):
            obs = plant.observe(on_frame=on_frame)
            if obs.status != "ok":
                status, message, end_cMo = "lost", obs.message, obs.cMo_true
                break
            terms_source = obs.terms_source
            e_s = obs.s - s_d
            if has_angles:
                e_s[mask] = wrap_angle(e_s[mask])
            en = math.sqrt(float(e_s @ e_s))
            tr.E[n], tr.EN[n], tr.CM[n] = e_s, en, obs.cMo_true
            if not en < div:
                status, message = "diverged", f"||s - s_d|| = {en:.3g} >= {div:g} at iteration {it}"
                n += 1
                break
            if en * en < thr:
                if converged_at is None:
                    converged_at = it
                if stop.at_convergence:
                    status = "converged"
                    n += 1
                    break
            if it == n_max:  # last observation: recorded, no twist sent
                n += 1
                break
            L_c = None
            if needs_L:
                if obs.terms is None:
                    raise TaskError(f"interaction {task.mode!r} needs 3D terms, and the plant supplies none")
                L_c = feats.interaction_from(obs.s, obs.terms)
            T = task.step(e_s, L_c)
            if recorder is not None:  # the state the image was taken in, before the twist moves it
                wMc_obs, links = plant.wMc, plant.link_poses()
            tr.TS[n], tr.LIM[n] = T, task.limited
            info = plant.apply(T)
            n += 1
            sent += 1
            plant_limited += bool(info.limited)
            task.commit(info.T_S_applied)
            if recorder is not None:
                recorder.log_step(
                    iteration=it, t=it * plant.dt, s=obs.s, s_d=s_d, error=e_s, error_norm=en, T_S=T,
                    wMc=wMc_obs, image=obs.image, s_true=None if obs.s_true is obs.s else obs.s_true,
                    scalars=step_scalars(info), copy_image=False, deferred=True,  # a new array each period
                )
                if links:
                    recorder.log_robot(links)
            if info.status != "ok":
                status = info.status if info.status in PLANT_STOPS else "error"
                message, end_cMo = f"plant: {info.status}: {info.message}", plant.cMo_true
                break
            if progress is not None and it % 25 == 0:
                progress(it, en)
    except RUN_ERRORS as exc:
        status, message = "error", f"{type(exc).__name__}: {exc}"
        log.error("run %s stopped: %s", sc.name, message)
    except RunInterrupted as exc:
        status, message = "interrupted", f"{exc.signal_name} after {sent} periods"
        n, end_cMo = sent, true_pose(plant)
    except Exception as exc:  # a bug: the result so far travels with the traceback
        status, message, bug = "error", f"internal error: {type(exc).__name__}: {exc}", exc
        n, end_cMo = sent, true_pose(plant)
    wall = time.perf_counter() - wall0
    if status == "max_iterations" and n and tr.EN[n - 1] ** 2 < thr:
        status = "converged"
    final_cMo = end_cMo if end_cMo is not None else tr.CM[n - 1] if n else sc.start_cMo
    missing: dict[str, str] = {}
    if not n:
        missing["final_error_norm"] = f"no observation was made ({status}: {message})"
    summary: dict[str, Any] = summary_head(sc, plant, status, message, sent) | {
        "converged_at": converged_at,
        "final_error_norm": float(tr.EN[n - 1]) if n else None,
        "final_cMo": pose_dict(final_cMo),
        "wall_time": wall,
        "seconds_per_iteration": wall / max(n, 1),
        "interaction": task.mode,
        "lambda": task.lam,
        "dt": task.dt,
        "seed": sc.seed,
        "features": feats.labels,
        "limits": None
        if task.limits is None
        else {"mode": task.limits.mode, "max": task.limits.vmax.tolist(), "hits": int(task.limits.hits)},
        "plant": {"limited_steps": int(plant_limited), "terms_source": terms_source},
        "feedforward": None if sc.feedforward is None else sc.feedforward.filter,
    }
    if missing:
        summary["missing"] = missing
    plant_summary(plant, summary["plant"])
    if summary["plant"].get("extraction_error") is not None:
        # measured (image) vs exact features of the same frames: median and max per feature type
        summary["extraction_error"] = summary["plant"]["extraction_error"]
    result = RunResult(
        summary, feats.labels, np.arange(n), np.arange(n) * sc.dt, tr.E[:n], tr.EN[:n], tr.TS[:n], tr.CM[:n],
        tr.LIM[:n],
    )
    if bug is not None:
        bug.partial_result = result  # type: ignore[attr-defined]
        raise bug
    return result
