"""A scenario's ``[[phases]]``, run in sequence on one plant: visual tasks and joint-space moves (paper §5.3).

"The robot task is defined by two successive visual servoing sub-tasks": each visual phase has its own features,
desired value, secondary task and stop rule (a duration, a number of periods, or convergence), and starts from
wherever the previous phase left the robot; a joint-space phase moves the arm to given joint values (absolute, or
relative to where the phase starts) at a bounded speed, all joints arriving together.

A visual phase with ``desired = "start"`` takes ``s_d`` from its first image and ``L`` at ``s_d`` (with its kernel,
for a ``kernel`` secondary task) from the simulator's pose at the phase's start: ground truth, as the paper's
simulator does ("knowing the height of this segment, the simulator can compute the interaction matrix"), and
labelled ``L_d_from = "ground_truth"`` in the phase's summary. The control itself sees only the measured features.

The trace has one row per period (``phase`` gives the phase's index; the error columns of the features a phase
does not use are NaN, written empty); the summary has one entry per phase, with its ground-truth ``metrics``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..control.task import ScrewMotion, TaskError, TaskFunction, VelocityLimits
from ..features import DegenerateGeometryError, FeatureSet, wrap_angle
from ..geometry import inverse
from ..scenario.scenario import JointsPhaseSpec, Scenario, ScenarioError, VisualPhaseSpec
from ..scenario.task import phase_secondary
from ..sim.cart_metrics import MetricsError, corner_metrics, wall_metrics
from ..sim.plant import JointPlant, Plant
from . import run_result as results
from .interrupt import RunInterrupted

__all__ = ["check_phases", "run_phases"]

log = logging.getLogger(__name__)


def _periods(ph, dt: float) -> int:
    if ph.kind == "joints":
        return max(1, round(ph.spec.max_duration / dt))
    stop = ph.spec.stop
    n = [round(stop.duration / dt)] if stop.duration is not None else []
    if stop.max_iterations is not None:
        n.append(stop.max_iterations)
    return max(1, min(n))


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


class _Rows:
    """The growing trace of a phased run: one row per period."""

    def __init__(self, n_max: int, k: int) -> None:
        self.E = np.full((n_max, k), np.nan)
        self.EN = np.full(n_max, np.nan)
        self.TS = np.zeros((n_max, 6))
        self.CM = np.empty((n_max, 4, 4))
        self.LIM = np.zeros(n_max, dtype=bool)
        self.PH = np.zeros(n_max, dtype=int)
        self.n = 0
        self.cap = n_max

    @property
    def full(self) -> bool:
        return self.n >= self.cap

    def add(self, phase: int, cMo: np.ndarray, T: np.ndarray, limited: bool, sl=None, e=None, en=None) -> None:
        i = self.n
        self.CM[i], self.TS[i], self.LIM[i], self.PH[i] = cMo, T, limited, phase
        if sl is not None:
            self.E[i, sl], self.EN[i] = e, en
        self.n += 1


def _positions_metrics(ph: VisualPhaseSpec, positions: list[np.ndarray]) -> dict[str, Any]:
    m = ph.spec.metrics
    if m is None or len(positions) < 2:
        return {}
    try:
        if m.type == "wall":
            return wall_metrics(positions, m.point, m.normal, m.direction)
        return corner_metrics(positions, m.point, m.direction)
    except MetricsError as exc:
        return {"metrics_error": str(exc)}


def run_phases(
    sc: Scenario,
    *,
    plant: Plant,
    max_iterations: int | None = None,
    recorder=None,
    progress: Callable[[int, float], None] | None = None,
) -> results.RunResult:
    """Run every phase of ``sc`` in order on ``plant``; a phase that ends badly ends the run there.

    ``max_iterations`` caps the periods of the whole sequence (status ``max_iterations`` when it cuts it)."""
    dt = sc.dt
    union: FeatureSet = sc.features
    slices, offset = [], 0
    for ph in sc.phases:
        k = ph.features.size if ph.kind == "visual" else 0
        slices.append(slice(offset, offset + k))
        offset += k
    n_all = sum(_periods(ph, dt) for ph in sc.phases)
    rows = _Rows(n_all if max_iterations is None else min(n_all, int(max_iterations)), union.size)
    entries: list[dict[str, Any]] = []
    status, message = "completed", ""
    wall0 = time.perf_counter()
    plant_limited = 0
    bug: BaseException | None = None
    current: dict[str, Any] | None = None
    try:
        plant.reset()
        for index, ph in enumerate(sc.phases):
            current = {"name": ph.name, "type": ph.kind, "start_iteration": rows.n, "status": "running"}
            entries.append(current)
            if ph.kind == "visual":
                limited = _visual(sc, plant, ph, index, slices[index], rows, current, recorder, progress)
            else:
                limited = _joints(plant, ph, index, rows, current, recorder)
            plant_limited += limited
            if current["status"] == "max_iterations":
                status, message = "max_iterations", f"phase {ph.name}: the run's max_iterations ({rows.cap}) reached"
                break
            if current["status"] not in ("completed", "converged"):
                status, message = current["status"], f"phase {ph.name}: {current['message']}"
                break
    except RunInterrupted as exc:
        status, message = "interrupted", f"{exc.signal_name} after {rows.n} periods"
        if current is not None:
            current.update(status="interrupted", message=message)
    except results.RUN_ERRORS as exc:
        status, message = "error", f"{type(exc).__name__}: {exc}"
        if current is not None:
            current.update(status="error", message=message)
        log.error("run %s stopped: %s", sc.name, message)
    except Exception as exc:  # a bug: the result so far travels with the traceback
        status, message, bug = "error", f"internal error: {type(exc).__name__}: {exc}", exc
        if current is not None:
            current.update(status="error", message=message)
    wall = time.perf_counter() - wall0
    n = rows.n
    for e in entries:
        e.setdefault("periods", 0)
    visual_rows = np.flatnonzero(np.isfinite(rows.EN[:n]))
    final_en = float(rows.EN[visual_rows[-1]]) if visual_rows.size else None
    end = results.true_pose(plant)
    summary: dict[str, Any] = results.summary_head(sc, plant, status, message, n) | {
        "converged_at": None,
        "final_error_norm": final_en,
        "final_cMo": results.pose_dict(end if end is not None else rows.CM[n - 1] if n else sc.start_cMo),
        "wall_time": wall,
        "seconds_per_iteration": wall / max(n, 1),
        "interaction": None,
        "lambda": sc.lam,
        "dt": dt,
        "seed": sc.seed,
        "features": union.labels,
        "limits": None,
        "plant": {"limited_steps": int(plant_limited)},
        "feedforward": None,
        "phases": entries,
    }
    if final_en is None:
        summary["missing"] = {"final_error_norm": f"no visual period was run ({status}: {message})"}
    results.plant_summary(plant, summary["plant"])
    result = results.RunResult(
        summary, union.labels, np.arange(n), np.arange(n) * dt, rows.E[:n], rows.EN[:n], rows.TS[:n], rows.CM[:n],
        rows.LIM[:n], phase=rows.PH[:n], phase_names=[ph.name for ph in sc.phases],
    )
    if bug is not None:
        bug.partial_result = result  # type: ignore[attr-defined]
        raise bug
    return result


def _visual(sc, plant, ph: VisualPhaseSpec, index: int, sl: slice, rows: _Rows, entry: dict, recorder, progress) -> int:
    """One visual phase; fills ``entry`` (status, message, periods, metrics); returns its limited periods."""
    feats = ph.features
    plant.set_features(feats, supply_terms=ph.interaction != "desired")
    cdMo = plant.cMo_true  # ground truth: L at the phase's start (see the module's docstring)
    if ph.from_start:
        try:
            feats.set_desired_pose(cdMo)
            L_d = feats.interaction(cdMo)
        except DegenerateGeometryError as exc:  # not in front of the camera: nothing to see, as a lost feature
            entry.update(status="lost", message=f"its features have no image at the phase's start: {exc}", periods=0)
            return 0
        entry["L_d_from"] = "ground_truth"
    else:
        L_d = ph.L_d
    try:
        secondary = phase_secondary(ph, L_d, cdMo)
        task = TaskFunction(
            L_d, ph.lam, sc.dt, mode=ph.interaction, secondary=secondary,
            limits=None if ph.spec.limits is None else VelocityLimits(ph.spec.limits.max, ph.spec.limits.mode),
            allowed=ph.allowed, angle_mask=feats.angle_mask,
        )
    except (TaskError, ScenarioError) as exc:
        entry.update(status="error", message=str(exc))
        return 0
    task.reset()
    stop = ph.spec.stop
    n_max = _periods(ph, sc.dt)
    mask = feats.angle_mask
    positions = [inverse(cdMo)[:3, 3]]
    limited = 0
    entry.update(status="completed", message="", periods=0)
    error_norms: list[float] = []
    for k in range(n_max):
        if rows.full:
            entry.update(status="max_iterations")
            break
        obs = plant.observe(on_frame=None if recorder is None else recorder.hand_over)
        if obs.status != "ok":
            entry.update(status="lost", message=obs.message)
            break
        if k == 0 and ph.from_start:
            feats.set_desired(obs.s)  # the phase's first image: a constant extraction bias cancels out
        e_s = obs.s - feats.s_d
        if mask.any():
            e_s[mask] = wrap_angle(e_s[mask])
        en = math.sqrt(float(e_s @ e_s))
        error_norms.append(en)
        if not en < stop.diverge_above:
            entry.update(status="diverged", message=f"||s - s_d|| = {en:.3g} >= {stop.diverge_above:g}")
            break
        if stop.error_sq_below is not None and en * en < stop.error_sq_below:
            entry.update(status="converged", message=f"||s - s_d||^2 < {stop.error_sq_below:g}")
            break
        L_c = None if task.mode == "desired" else feats.interaction_from(obs.s, obs.terms)
        T = task.step(e_s, L_c)
        wMc_obs = plant.wMc
        links = plant.link_poses() if recorder is not None else None
        info = plant.apply(T)
        task.commit(info.T_S_applied)
        limited += bool(info.limited)
        rows.add(index, obs.cMo_true, T, task.limited, sl, e_s, en)
        entry["periods"] += 1
        positions.append(inverse(plant.cMo_true)[:3, 3])
        if recorder is not None:
            _log(recorder, rows.n - 1, sc.dt, sc.features.size, sl, obs.s, feats.s_d, e_s, en, T, wMc_obs, info,
                 image=obs.image, s_true=None if obs.s_true is obs.s else obs.s_true)
            if entry["periods"] == 1:  # the phase's first period: its marker in the recording
                recorder.log_phase(ph.name)
        if _stopped(recorder, links, info, entry):
            break
        if progress is not None and rows.n % 25 == 0:
            progress(rows.n, en)
    entry["final_error_norm"] = error_norms[-1] if error_norms else None
    entry["error_norm_max"] = max(error_norms) if error_norms else None
    entry["s_d"] = feats.s_d.tolist()
    if isinstance(secondary, ScrewMotion):
        entry["screw"] = secondary.screw.tolist()
    entry["metrics"] = _positions_metrics(ph, positions)
    return limited


def _stopped(recorder, links, info, entry: dict) -> bool:
    """After a period: the robot's links to the recording; whether the plant stopped (``entry`` says why)."""
    if recorder is not None and links:
        recorder.log_robot(links)
    if info.status == "ok":
        return False
    status = info.status if info.status in results.PLANT_STOPS else "error"
    entry.update(status=status, message=f"plant: {info.status}: {info.message}")
    return True


def _log(recorder, iteration, dt, size, sl, s, s_d, e_s, en, T, wMc, info, image=None, s_true=None) -> None:
    """A period of a phase, recorded: vectors over every phase's features, NaN outside this phase's (``sl``)."""

    def pad(v) -> np.ndarray:
        out = np.full(size, np.nan)
        out[sl] = v
        return out

    recorder.log_step(
        iteration=iteration, t=iteration * dt, s=pad(s), s_d=pad(s_d), error=pad(e_s), error_norm=en, T_S=T,
        wMc=wMc, image=image, s_true=None if s_true is None else pad(s_true), scalars=results.step_scalars(info),
        copy_image=False, deferred=True,  # the plant's frame: a new array each period; handed over after a render
    )


def _joints(plant, ph: JointsPhaseSpec, index: int, rows: _Rows, entry: dict, recorder) -> int:
    """One joint-space phase; fills ``entry``; returns its limited periods."""
    spec = ph.spec
    q_start = np.asarray(plant.q, dtype=float)
    target = np.asarray(spec.target, dtype=float) + np.where(
        np.asarray(spec.relative or [False] * len(spec.target), dtype=bool), q_start, 0.0
    )
    lower, upper = plant.joint_limits
    entry.update(status="timeout", message="", periods=0, target=target.tolist(), q_start=q_start.tolist())
    outside = np.flatnonzero((target < lower) | (target > upper))
    if outside.size:
        j = int(outside[0])
        entry.update(status="joint_limit", message=f"joint {j + 1}'s target {target[j]:.4f} rad is outside its limits")
        return 0
    dt = plant.dt
    limited = 0
    for _ in range(_periods(ph, dt)):
        if rows.full:
            entry.update(status="max_iterations")
            break
        rem = target - plant.q
        if np.max(np.abs(rem)) < spec.tolerance:
            entry.update(status="completed")
            break
        rate = rem / max(dt, float(np.max(np.abs(rem))) / spec.max_speed)
        cMo = plant.cMo_true
        links = plant.link_poses() if recorder is not None else None
        wMc = plant.wMc
        info = plant.apply_joint_velocity(rate)
        limited += bool(info.limited)
        rows.add(index, cMo, info.T_S_applied, bool(info.limited))
        entry["periods"] += 1
        if recorder is not None:  # no features are measured during a joint move: every feature series is empty
            _log(recorder, rows.n - 1, dt, recorder.features.size, slice(0, 0), (), (), (), math.nan,
                 info.T_S_applied, wMc, info)
            if entry["periods"] == 1:
                recorder.log_phase(ph.name)
        if _stopped(recorder, links, info, entry):
            break
    else:
        if np.max(np.abs(target - plant.q)) < spec.tolerance:
            entry.update(status="completed")
    if entry["status"] == "timeout":
        left = float(np.max(np.abs(target - plant.q)))
        entry["message"] = f"the arm is {left:.4f} rad from its target after {spec.max_duration:g} s"
    entry["joint_error_rad"] = float(np.max(np.abs(target - plant.q)))
    entry["q_end"] = np.asarray(plant.q, dtype=float).tolist()
    return limited
