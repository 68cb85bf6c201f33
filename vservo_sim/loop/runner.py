"""The control loop of §4, one control period at a time, over any :class:`~vservo_sim.sim.plant.Plant`.

One loop runs every scenario: a scenario without ``[[phases]]`` is one visual phase (:mod:`.phases`). Each period
(:mod:`.period`) observes ``s``, takes ``e_s = s - s_d`` (angles wrapped), checks the stop rules (:mod:`.stop`) and
sends ``T_S = -lambda e - de/dt`` (Eqs. 42-47) to the plant. The trace (:mod:`.trace`) has one row per twist and a
final row with the state the run ended in (its last observation when it ended on one); the recording's last step
is the same observation.

A run always ends with a :class:`RunResult`, in one place (:meth:`_Loop.result`): a lost feature, a plant that
stops (joint limit, singularity), a joint move that times out, an error of the control law and an interruption
(:class:`RunInterrupted`, raised by the ``run`` command's signal handlers) are statuses, not exceptions. An
unexpected exception (a bug) still propagates, carrying the result up to it as ``exc.partial_result``, so the
caller can write it before the traceback shows.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..control.task import ScrewMotion, TaskFunction
from ..geometry import inverse
from ..scenario.plants import make_plant
from ..scenario.scenario import Scenario
from ..scenario.verdict import scenario_pose_verdicts
from ..sim.plant import Plant
from .interrupt import RunInterrupted
from .period import VisualTask, joint_period, visual_period
from .phases import Step, check_phases, joint_target, plan, positions_metrics, start_visual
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
from .stop import nonfinite_message
from .trace import Trace

__all__ = ["RunResult", "run", "STATUSES", "PLANT_STOPS"]

log = logging.getLogger(__name__)

#: How a phase may end and let the next one start (any other end ends the run).
_PHASE_DONE = ("converged", "completed", "max_iterations")


def run(
    sc: Scenario,
    *,
    plant: Plant | None = None,
    task: TaskFunction | None = None,
    max_iterations: int | None = None,
    recorder=None,
    progress: Callable[[int, float], None] | None = None,
    on_phase: Callable[[int, str, int, int], None] | None = None,
) -> RunResult:
    """Run a scenario to its stop condition.

    Args:
        sc: the scenario (not written to).
        plant: the plant; default ``vservo_sim.scenario.plants.make_plant(sc)``.
        task: the task function of a scenario without phases; default ``vservo_sim.scenario.task.make_task(sc)``
            (each phase of a scenario with ``[[phases]]`` builds its own: giving one is refused).
        max_iterations: overrides ``task.stop.max_iterations``; with ``[[phases]]``, caps the twists of the whole
            run (status ``max_iterations`` when it cuts it).
        recorder: an object with ``log_step(...)``, ``log_robot(links)``, ``log_phase(name)`` and ``hand_over()``
            (``vservo_sim.record.Recorder``): each period is logged ``deferred``, and the batch handed over
            right after the next frame is rendered (``Plant.observe(on_frame=...)``), when the extraction
            leaves a core to the recording process.
        progress: called as ``progress(iteration, error_norm)`` every 25 iterations (``error_norm`` NaN in a
            joint move).
        on_phase: called as ``on_phase(index, name, iteration, budget)`` when a phase starts (a scenario without
            phases is one phase, named after it): its first trace row and the periods its stop rule allows.

    Raises:
        ValueError: ``task`` given for a scenario with ``[[phases]]``.
        ScenarioError: a phase this plant cannot run (:func:`~vservo_sim.loop.phases.check_phases`).
    """
    if task is not None and sc.phases is not None:
        raise ValueError(
            f"run: {sc.path} has [[phases]]: each visual phase builds its own task function (do not pass task=)"
        )
    plant = make_plant(sc) if plant is None else plant
    check_phases(sc, plant)
    return _Loop(sc, plant, task, max_iterations, recorder, progress, on_phase).run()


class _Loop:
    """The state of one run: its phases, trace, counters, and how it ended."""

    def __init__(self, sc, plant, task, max_iterations, recorder, progress, on_phase=None) -> None:
        self.sc, self.plant, self.task0, self.recorder, self.progress = sc, plant, task, recorder, progress
        self.on_phase = on_phase
        self.phased = sc.phases is not None
        self.steps = plan(sc, max_iterations)
        self.cap = int(max_iterations) if self.phased and max_iterations is not None else None
        rows = sum(s.budget for s in self.steps) + 1
        self.trace = Trace(rows if self.cap is None else min(rows, self.cap + 1), sc.features.size)
        self.sent = 0  # twists applied
        self.plant_limited = 0
        self.converged_at: int | None = None  # in the last visual phase run
        self.terms_source = "none"
        self.vt: VisualTask | None = None  # the last visual task run
        self.end_cMo: np.ndarray | None = None  # where the run ended, when no observation says it
        self.final = None  # the open row's period, logged to the recording if the run ends on it
        self.entries: list[dict[str, Any]] = []
        self.on_frame = None if recorder is None else recorder.hand_over

    # -- the loop ---------------------------------------------------------------------------------------------

    def run(self) -> RunResult:
        status, message, bug = "max_iterations", "", None
        entry: dict[str, Any] | None = None
        wall0 = time.perf_counter()
        try:
            self.plant.reset()
            for step in self.steps:
                entry = {"name": step.name, "type": step.kind, "start_iteration": self.trace.n, "status": "running"}
                self.entries.append(entry)
                if self.on_phase is not None:
                    self.on_phase(step.index, step.name, self.trace.n, step.budget)
                if step.kind == "visual":
                    self._visual(step, entry)
                else:
                    self._joints(step, entry)
                status = entry["status"]
                capped = self.cap is not None and self.sent >= self.cap and status == "max_iterations"
                if capped:
                    message = f"phase {step.name}: the run's max_iterations ({self.cap}) reached"
                    break
                if status not in _PHASE_DONE:
                    message = f"phase {step.name}: {entry['message']}" if self.phased else entry["message"]
                    break
                if step is not self.steps[-1]:
                    self.trace.drop_open()
                    self.final = None
        except RUN_ERRORS as exc:
            status, message = "error", f"{type(exc).__name__}: {exc}"
            log.error("run %s stopped: %s", self.sc.name, message)
        except RunInterrupted as exc:
            status, message = "interrupted", f"{exc.signal_name} after {self.sent} periods"
        except Exception as exc:  # a bug: the result so far travels with the traceback
            status, message, bug = "error", f"internal error: {type(exc).__name__}: {exc}", exc
        if entry is not None and status in ("error", "interrupted") and entry["status"] in ("running", *_PHASE_DONE):
            entry.update(status=status, message=message)
        return self.result(status, message, time.perf_counter() - wall0, bug)

    def _send(self, k: int, step: Step) -> bool:
        return k < step.budget and (self.cap is None or self.sent < self.cap)

    def _visual(self, step: Step, entry: dict[str, Any]) -> None:
        """One visual phase; fills ``entry`` (status, message, periods, metrics)."""
        plant, trace, rec = self.plant, self.trace, self.recorder
        entry.update(status="running", message="", periods=0)
        vt = start_visual(self.sc, step, plant, self.task0, entry)
        if isinstance(vt, tuple):
            entry.update(status=vt[0], message=vt[1])
            return
        self.vt, self.converged_at = vt, None
        vt.task.reset()
        last = step is self.steps[-1]
        positions = [inverse(plant.cMo_true)[:3, 3]] if self.phased else None
        norms: list[float] = []
        record, on_frame, sl, progress = rec is not None, self.on_frame, step.sl, self.progress
        budget, cap = step.budget, self.cap
        k = 0
        while True:
            send = k < budget and (cap is None or self.sent < cap)
            if not send and not last and k >= step.budget:  # the phase ran its course: the next one observes
                entry["status"] = step.budget_status
                break
            row = trace.n
            p = visual_period(plant, vt, row, send=send, record=record, on_frame=on_frame)
            if p.obs is None:
                entry.update(status="lost", message=p.message)
                self.end_cMo = p.cMo
                break
            self.terms_source = p.obs.terms_source
            norms.append(p.en)
            trace.observed(step.index, p.cMo, sl, p.e, p.en, p.obs.s, vt.s_d, p.obs.s_true)
            if p.terms is not None:
                self._terms(row, vt, p)
            if p.converged and self.converged_at is None:
                self.converged_at = row
            if p.T is None:  # an end on this observation
                entry.update(status=p.end or ("max_iterations" if k < step.budget else step.budget_status),
                             message=p.message)
                self.final = p
                break
            trace.sent(p.T, p.limited, p.info)
            self.sent += 1
            k += 1
            self.plant_limited += bool(p.info.limited)
            entry["periods"] = k
            if positions is not None:
                positions.append(inverse(plant.cMo_true)[:3, 3])
            if record:
                self._log(row, step, p, p.T)
            if p.end is not None:
                entry.update(status=p.end, message=p.message)
                self.end_cMo = plant.cMo_true
                break
            if progress is not None and row % 25 == 0:
                progress(row, p.en)
        if entry["status"] == "converged" and not entry["message"]:
            entry["message"] = f"||s - s_d||^2 < {vt.error_sq_below:g}"
        if self.phased:
            entry["final_error_norm"] = norms[-1] if norms else None
            entry["error_norm_max"] = max(norms) if norms else None
            entry["s_d"] = None if vt.s_d is None else vt.s_d.tolist()
            if isinstance(vt.task.secondary, ScrewMotion):
                entry["screw"] = vt.task.secondary.screw.tolist()
            entry["metrics"] = positions_metrics(step.spec, positions)

    def _terms(self, row: int, vt: VisualTask, p) -> None:
        """The estimated 3D terms of an observation, with their ground truth, into the trace."""
        est = vt.terms.values_of(p.terms)
        true = None if p.obs.terms is None else vt.terms.values_of(p.obs.terms)
        if self.trace.terms_labels is None:
            self.trace.with_terms(vt.terms.labels)
        self.trace.terms(row, est, true)

    def terms_summary(self) -> dict[str, Any] | None:
        """The summary's ``terms`` when they were estimated (None otherwise): the guess, the number of updates,
        the last estimate with its ground truth, its relative error per feature, and the first row from which
        every estimate stays within 1 % of the truth."""
        vt, trace = self.vt, self.trace
        if vt is None or vt.terms is None or trace.terms_labels is None:
            return None
        n = trace.n
        seen = np.flatnonzero(np.isfinite(trace.TE[:n, 0]))
        out: dict[str, Any] = {"source": "estimated", "guess": vt.terms.guess, "labels": trace.terms_labels}
        out |= vt.terms.counts()
        if seen.size:
            est, true = trace.TE[seen[-1]], trace.TT[seen[-1]]
            out["estimated"], out["true"] = est.tolist(), true.tolist()
            if np.isfinite(true).all():
                errs = vt.terms.errors(est, true)
                out["relative_error"] = {k: float(v) for k, v in errs.items()}
                out["max_relative_error"] = float(max(errs.values()))
                within = [max(vt.terms.errors(trace.TE[i], trace.TT[i]).values()) < 0.01 for i in seen]
                last_out = [k for k, w in enumerate(within) if not w]
                k0 = 0 if not last_out else last_out[-1] + 1
                out["within_1pct_at"] = int(seen[k0]) if k0 < len(seen) else None
        return out

    def _joints(self, step: Step, entry: dict[str, Any]) -> None:
        """One joint-space phase; fills ``entry``."""
        plant, trace, spec = self.plant, self.trace, step.spec.spec
        q_start = np.asarray(plant.q, dtype=float)
        target, why = joint_target(plant, spec)
        entry.update(status="running", message="", periods=0, target=target.tolist(), q_start=q_start.tolist())
        if why:
            entry.update(status="joint_limit", message=why)
            return
        k = 0
        while True:
            send = self._send(k, step)
            p = joint_period(plant, target, spec.max_speed, spec.tolerance, send=send, record=self.recorder is not None)
            if p.end == "completed":
                entry["status"] = "completed"
                break
            if p.T is None:  # no twist left: the run's cap, or the phase's time
                if k < step.budget:
                    entry["status"] = "max_iterations"
                else:
                    left = float(np.max(np.abs(target - plant.q)))
                    entry.update(status="timeout",
                                 message=f"the arm is {left:.4f} rad from its target after {spec.max_duration:g} s")
                break
            row = trace.observed(step.index, p.cMo)
            trace.sent(p.T, p.limited, p.info)
            self.sent += 1
            k += 1
            self.plant_limited += p.limited
            entry["periods"] = k
            if self.recorder is not None:
                self._log(row, step, p, p.T)
            if p.end is not None:
                entry.update(status=p.end, message=p.message)
                self.end_cMo = plant.cMo_true
                break
            if self.progress is not None and row % 25 == 0:
                self.progress(row, math.nan)
        entry["joint_error_rad"] = float(np.max(np.abs(target - plant.q)))
        entry["q_end"] = np.asarray(plant.q, dtype=float).tolist()

    def _log(self, row: int, step: Step, p, T: np.ndarray) -> None:
        """A period to the recording, over every feature of the run (NaN outside this phase's); its phase's
        marker at the phase's first period."""
        n = self.sc.features.size
        sl = step.sl
        obs = p.obs

        def pad(v) -> np.ndarray:
            if sl.stop - sl.start == n:
                return v
            out = np.full(n, np.nan)
            out[sl] = v
            return out

        if obs is None:  # a joint move: no features are measured, every feature series is empty
            s = s_d = e = s_true = pad(())
            en, image = math.nan, None
        else:
            s, s_d, e, en, image = pad(obs.s), pad(self.vt.s_d), pad(p.e), p.en, obs.image
            s_true = None if obs.s_true is obs.s else pad(obs.s_true)
        scalars = None if p.info is None else step_scalars(p.info)
        if p.terms is not None and self.trace.terms_labels is not None:
            from ..record.entities import terms_scalar  # the recording's names (rerun is loaded when recording)

            scalars = dict(scalars or {})
            for lab, est, true in zip(self.trace.terms_labels, self.trace.TE[row], self.trace.TT[row]):
                scalars[terms_scalar(lab, "estimated")] = float(est)
                scalars[terms_scalar(lab, "true")] = float(true)
        self.recorder.log_step(
            iteration=row, t=row * self.plant.dt, s=s, s_d=s_d, error=e, error_norm=en, T_S=T, wMc=p.wMc,
            image=image, s_true=s_true, scalars=scalars,
            copy_image=False, deferred=True,  # the plant's frame: a new array each period; handed over after a render
        )  # fmt: skip
        if p.links:
            self.recorder.log_robot(p.links)
        if self.phased and row == self.entries[-1]["start_iteration"]:
            self.recorder.log_phase(step.name)

    # -- the run's end -------------------------------------------------------------------------------------------

    def result(self, status: str, message: str, wall: float, bug: BaseException | None) -> RunResult:
        """The one place where a run ends: its final row, its status and its summary."""
        sc, plant, trace = self.sc, self.plant, self.trace
        last_step = self.steps[max(len(self.entries), 1) - 1]  # the phase the run ended in
        if trace.open and self.final is not None and self.recorder is not None and bug is None:
            try:  # the run's last observation, as the recording's last step
                self._log(trace.n - 1, last_step, self.final, np.zeros(6))
            except RUN_ERRORS as exc:
                status, message = "error", f"{type(exc).__name__}: {exc}"
        if not trace.open:  # the run ended after a twist, or without an observation: the state it is in
            end = self.end_cMo if self.end_cMo is not None else true_pose(plant)
            if end is None:
                end = trace.CM[trace.n - 1] if trace.n else sc.start_cMo
            if trace.n < len(trace.EN):
                trace.observed(last_step.index, end)
                trace.open = False
        n = trace.n
        final_cMo = trace.CM[n - 1] if n else sc.start_cMo
        final_en = trace.last_norm()
        if status in ("lost", "error") and not np.isfinite(final_cMo).all():
            status, message = "diverged", nonfinite_message("the camera pose", max(n - 1, 0))
        vt = self.vt
        if (
            status == "max_iterations" and vt is not None and last_step.kind == "visual" and final_en is not None
            and vt.error_sq_below is not None and final_en**2 < vt.error_sq_below
        ):  # fmt: skip
            status = "converged"
        task = None if vt is None else vt.task
        summary: dict[str, Any] = summary_head(sc, plant, status, message, self.sent) | {
            "converged_at": self.converged_at,
            "final_error_norm": final_en,
            "final_cMo": pose_dict(final_cMo),
            # ground truth, for measuring only: the final pose against the desired one, split along ker L(s_d)
            **scenario_pose_verdicts(sc, final_cMo, last_step.spec)[0],
            "wall_time": wall,
            "seconds_per_iteration": wall / max(n, 1),
            "interaction": None if task is None else task.mode,
            "lambda": sc.lam if task is None else task.lam,
            "dt": sc.dt if task is None else task.dt,
            "seed": sc.seed,
            "features": sc.features.labels,
            "limits": None
            if task is None or task.limits is None
            else {"mode": task.limits.mode, "max": task.limits.vmax.tolist(), "hits": int(task.limits.hits)},
            "plant": {"limited_steps": int(self.plant_limited), "terms_source": self.terms_source},
            "feedforward": None if sc.feedforward is None else sc.feedforward.filter,
        }
        terms = self.terms_summary()
        if terms is not None:
            summary["terms"] = terms
        if self.phased:
            for e in self.entries:
                e.setdefault("periods", 0)
            summary["phases"] = self.entries
        if final_en is None:
            summary["missing"] = {"final_error_norm": f"no observation was made ({status}: {message})"}
        plant_summary(plant, summary["plant"])
        if summary["plant"].get("extraction_error") is not None:
            # measured (image) vs exact features of the same frames: median and max per feature type
            summary["extraction_error"] = summary["plant"]["extraction_error"]
        result = RunResult(
            summary, sc.features.labels, np.arange(n), np.arange(n) * sc.dt, trace.E[:n], trace.EN[:n],
            trace.TS[:n], trace.CM[:n], trace.LIM[:n],
            phase=trace.PH[:n] if self.phased else None,
            phase_names=[s.name for s in self.steps] if self.phased else None,
            s=trace.S[:n], s_d=trace.SD[:n], s_true=trace.ST[:n],
            estimated=np.array([f.estimated for f in sc.features.features for _ in range(f.size)], dtype=bool),
            q=None if trace.Q is None else trace.Q[:n], qdot=None if trace.QD is None else trace.QD[:n],
            terms_labels=trace.terms_labels,
            terms_estimated=None if trace.terms_labels is None else trace.TE[:n],
            terms_true=None if trace.terms_labels is None else trace.TT[:n],
        )  # fmt: skip
        if bug is not None:
            bug.partial_result = result  # type: ignore[attr-defined]
            raise bug
        return result
