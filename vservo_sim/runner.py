"""A scenario, run: plant + task function in the loop, a trace, a summary (``vservo-sim run`` / ``list``).

The loop, each control period: observe ``s``; ``e_s = s - s_d`` (angles wrapped); stop if converged,
diverged or lost; ``T_S`` from the task function (Eqs. 42-47); apply it to the plant.

Plants come from a registry keyed by ``scenario.robot``: ``PLANTS[name](scenario) -> Plant``. The ideal
camera is built in; a robot package registers its own with :func:`register_plant` (modules listed in
``PLANT_MODULES`` are imported on demand for that). ``--ideal`` forces the ideal camera on any scenario.

Exit status of ``run``: 0 when the run ends ``converged`` or ``max_iterations``, 1 when it ends ``lost``,
``diverged`` or ``error``, 2 for a bad scenario or bad arguments.
"""

from __future__ import annotations

import csv
import importlib
import json
import logging
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .cli import UserError
from .features import DegenerateGeometryError
from .filters import FilterError, make_filter
from .intrinsics import Intrinsics
from .scenario import DOF_NAMES, Scenario, ScenarioError, list_scenarios, load_scenario
from .sim.ideal import IdealPlant, target_motion_law
from .sim.plant import Plant
from .task import ScrewMotion, TaskError, TaskFunction, TrajectoryTracking, VelocityLimits, kernel_basis

__all__ = [
    "PLANTS",
    "PLANT_MODULES",
    "register_plant",
    "make_plant",
    "ideal_plant",
    "make_task",
    "RunResult",
    "run",
    "write_outputs",
    "cmd_run",
    "cmd_list",
    "EXIT_CODES",
]

log = logging.getLogger(__name__)

PlantFactory = Callable[[Scenario], Plant]
#: robot name -> factory building its plant from a scenario.
PLANTS: dict[str, PlantFactory] = {}
#: robot name -> module imported on demand, expected to call :func:`register_plant` for that robot.
PLANT_MODULES: dict[str, str] = {"ur5": "vservo_sim.sim.arm_plant", "cart": "vservo_sim.sim.cart"}
#: run status -> exit status of ``vservo-sim run``.
EXIT_CODES = {"converged": 0, "max_iterations": 0, "lost": 1, "diverged": 1, "error": 1}


def register_plant(name: str, factory: PlantFactory) -> None:
    """Make ``robot = name`` scenarios run on ``factory(scenario)``."""
    PLANTS[name] = factory


def ideal_plant(sc: Scenario) -> IdealPlant:
    """The free-flying camera for a scenario, with its target motion and perturbations."""
    cam = sc.camera or {}
    K = None
    if {"width", "height", "fovy_deg"} <= set(cam):
        K = Intrinsics.from_fovy(float(cam["fovy_deg"]), int(cam["width"]), int(cam["height"]))
    pt = sc.perturbations
    return IdealPlant(
        sc.features,
        sc.start_cMo,
        sc.dt,
        wMo_law=target_motion_law(sc.target_motion),
        intrinsics=K,
        noise_px=pt["noise_px"],
        focal_scale=pt["focal_scale"],
        latency_frames=pt["latency_frames"],
        seed=sc.seed,
        supply_terms=sc.interaction != "desired",
        check_fov=bool(cam.get("check_fov", True)),
    )


register_plant("ideal", ideal_plant)


def make_plant(sc: Scenario, *, ideal: bool = False) -> Plant:
    """The plant for ``sc.robot`` (or the ideal camera when ``ideal``).

    Raises:
        ScenarioError: no plant is registered for that robot.
    """
    name = "ideal" if ideal else sc.robot
    why = ""
    if name not in PLANTS and name in PLANT_MODULES:
        try:
            importlib.import_module(PLANT_MODULES[name])
        except ImportError as exc:  # named in the error below: a missing simulator is not "no such robot"
            why = f"; its module {PLANT_MODULES[name]} failed to import: {exc}"
    if name not in PLANTS:
        raise ScenarioError(
            f"{sc.path}: robot: no plant registered for {name!r} (registered: {', '.join(sorted(PLANTS))}){why};"
            " run it with --ideal"
        )
    return PLANTS[name](sc)


def make_task(sc: Scenario) -> TaskFunction:
    """The task function of a scenario (Eqs. 42-47), with its secondary task, limits and estimator."""
    L_d = sc.L_desired()
    S = sc.allowed
    secondary = None
    spec = sc.secondary
    if spec is not None:
        if spec["type"] == "trajectory":
            beta = None if isinstance(spec["beta"], str) else spec["beta"]
            secondary = TrajectoryTracking(spec["velocity"], beta)
        elif spec["type"] == "screw":
            secondary = ScrewMotion(spec["screw"], spec["at"], spec["speed"])
        else:
            Kb = kernel_basis(L_d) if S is None else S @ kernel_basis(L_d @ S)
            if not 0 <= spec["index"] < Kb.shape[1]:
                raise ScenarioError(
                    f"{sc.path}: task.secondary.index: the kernel of L at s_d has {Kb.shape[1]} screw(s),"
                    f" got index {spec['index']}"
                )
            secondary = ScrewMotion(Kb[:, spec["index"]], None, spec["speed"])
    limits = None if sc.limits is None else VelocityLimits(sc.limits["max"], sc.limits["mode"])
    estimator = None
    if sc.feedforward is not None:
        ff = dict(sc.feedforward)
        estimator = make_filter(ff.pop("filter"), sc.features.size, sc.dt, **ff)
    return TaskFunction(
        L_d,
        sc.lam,
        sc.dt,
        mode=sc.interaction,
        secondary=secondary,
        limits=limits,
        estimator=estimator,
        allowed=S,
        angle_mask=sc.features.angle_mask,
    )


@dataclass
class RunResult:
    """What a run produced: the per-iteration trace (arrays) and the summary (JSON-ready)."""

    summary: dict[str, Any]
    labels: list[str]
    iters: np.ndarray
    t: np.ndarray
    error: np.ndarray  #: (n, k) s - s_d, angles wrapped
    error_norm: np.ndarray
    T_S: np.ndarray  #: (n, 6) the twist sent
    cMo: np.ndarray  #: (n, 4, 4) before the twist
    limited: np.ndarray  #: (n,) bool, a velocity limit scaled this twist
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> str:
        return self.summary["status"]

    def cMo_tu(self) -> np.ndarray:
        """(n, 6): translation and theta-u (radians) of each recorded cMo."""
        out = np.empty((len(self.iters), 6))
        out[:, :3] = self.cMo[:, :3, 3]
        for i, M in enumerate(self.cMo):
            out[i, 3:] = pin.log3(M[:3, :3])
        return out


def _pose_dict(cMo: np.ndarray) -> dict[str, list[float]]:
    return {
        "t": [float(x) for x in cMo[:3, 3]],
        "thetau_deg": [float(x) for x in np.rad2deg(pin.log3(cMo[:3, :3]))],
    }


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
        plant: defaults to :func:`make_plant` for ``sc.robot``.
        task: defaults to :func:`make_task`.
        max_iterations: overrides ``task.stop.max_iterations``.
        recorder: an object with ``log_step(...)`` (see ``vservo_sim.record.Recorder``), or None.
        progress: called as ``progress(iteration, error_norm)`` every 25 iterations.
    """
    plant = make_plant(sc) if plant is None else plant
    task = make_task(sc) if task is None else task
    stop = sc.stop
    n_max = stop.max_iterations if max_iterations is None else int(max_iterations)
    feats = sc.features
    s_d = feats.s_d
    k = feats.size
    mask = feats.angle_mask
    has_angles = bool(mask.any())
    needs_L = task.mode != "desired"
    thr, div = stop.error_sq_below, stop.diverge_above
    E = np.empty((n_max + 1, k))
    EN = np.empty(n_max + 1)
    TS = np.zeros((n_max + 1, 6))
    CM = np.empty((n_max + 1, 4, 4))
    LIM = np.zeros(n_max + 1, dtype=bool)
    plant_limited = 0
    plant.reset()
    task.reset()
    status, message = "max_iterations", ""
    converged_at: int | None = None
    n = 0
    sent = 0  # twists applied: n - 1 when the run ends on a recorded observation, n when lost or stopped by the plant
    lost_cMo = None
    last_obs = None
    wall0 = time.perf_counter()
    try:
        for it in range(n_max + 1):
            obs = plant.observe()
            if obs.status != "ok":
                status, message, lost_cMo = "lost", obs.message, obs.cMo_true
                break
            last_obs = obs
            e_s = obs.s - s_d
            if has_angles:
                e_s[mask] = np.pi - np.mod(np.pi - e_s[mask], 2.0 * np.pi)
            en = math.sqrt(float(e_s @ e_s))
            E[n], EN[n], CM[n] = e_s, en, obs.cMo_true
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
            TS[n], LIM[n] = T, task.limited
            n += 1
            if recorder is not None:  # the state the image was taken in, before the twist moves it
                wMc_obs = plant.wMc
                links = plant.link_poses() if hasattr(plant, "link_poses") else None
            info = plant.apply(T)
            sent += 1
            if recorder is not None:
                recorder.log_step(
                    iteration=it, t=it * plant.dt, s=obs.s, s_d=s_d, error=e_s, error_norm=en, T_S=T,
                    wMc=wMc_obs, image=obs.image, s_true=None if obs.s_true is obs.s else obs.s_true,
                    scalars=_step_scalars(info),
                )
                if links:
                    recorder.log_robot(links)
            plant_limited += bool(info.limited)
            task.commit(info.T_S_applied)
            if info.status != "ok":
                status, message = "error", f"plant: {info.status}: {info.message}"
                break
            if progress is not None and it % 25 == 0:
                progress(it, en)
    except (TaskError, DegenerateGeometryError, FilterError, np.linalg.LinAlgError, FloatingPointError) as exc:
        status, message = "error", f"{type(exc).__name__}: {exc}"
        log.error("run %s stopped: %s", sc.name, message)
    wall = time.perf_counter() - wall0
    if status == "max_iterations" and n and EN[n - 1] ** 2 < thr:
        status = "converged"
    final_cMo = lost_cMo if lost_cMo is not None else CM[n - 1] if n else sc.start_cMo
    summary: dict[str, Any] = {
        "scenario": sc.name,
        "path": str(sc.path),
        "robot": "ideal" if isinstance(plant, IdealPlant) else sc.robot,
        "status": status,
        "message": message,
        "iterations": sent,
        "sim_time": float(sent * sc.dt),
        "converged_at": converged_at,
        "final_error_norm": float(EN[n - 1]) if n else float("nan"),
        "final_cMo": _pose_dict(final_cMo),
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
        "plant": {"limited_steps": int(plant_limited), "terms_source": getattr(last_obs, "terms_source", "none")},
        "feedforward": None if sc.feedforward is None else sc.feedforward["filter"],
    }
    if hasattr(plant, "summary"):
        summary["plant"].update(plant.summary())
    if summary["plant"].get("extraction_error") is not None:
        # measured (image) vs exact features of the same frames: median and max per feature type
        summary["extraction_error"] = summary["plant"]["extraction_error"]
    return RunResult(summary, feats.labels, np.arange(n), np.arange(n) * sc.dt, E[:n], EN[:n], TS[:n], CM[:n], LIM[:n])


def _step_scalars(info) -> dict[str, float] | None:
    """What a robot plant reports per step, for the recording: joint velocities and cond(J)."""
    out: dict[str, float] = {}
    if info.qdot is not None:
        out.update({f"qdot/{j}": float(v) for j, v in enumerate(info.qdot)})
    if info.cond is not None:
        out["cond_J"] = float(info.cond)
    return out or None


def write_outputs(result: RunResult, out: str | Path) -> tuple[Path, Path]:
    """Write ``summary.json`` and ``trace.csv`` into ``out`` (created)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    js = out / "summary.json"
    js.write_text(json.dumps(result.summary, indent=2, allow_nan=True) + "\n")
    tr = out / "trace.csv"
    k = result.error.shape[1]
    header = ["iter", "t", *[f"e_{i}" for i in range(k)], "error_norm", *DOF_NAMES]
    header += ["tx", "ty", "tz", "tux", "tuy", "tuz", "limited"]
    pose = result.cMo_tu()
    with tr.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(len(result.iters)):
            row = [int(result.iters[i]), repr(float(result.t[i]))]
            row += [repr(float(x)) for x in result.error[i]]
            row.append(repr(float(result.error_norm[i])))
            row += [repr(float(x)) for x in result.T_S[i]]
            row += [repr(float(x)) for x in pose[i]]
            row.append(int(result.limited[i]))
            w.writerow(row)
    return js, tr


def _summary_table(result: RunResult):
    from rich.table import Table

    s = result.summary
    tab = Table(title=f"vservo-sim run {s['scenario']}", show_header=False)
    tab.add_column("key", style="bold")
    tab.add_column("value")
    rows = [
        ("status", s["status"] + (f" ({s['message']})" if s["message"] else "")),
        ("robot / interaction", f"{s['robot']} / {s['interaction']}"),
        ("iterations", str(s["iterations"])),
        ("sim time", f"{s['sim_time']:.3f} s"),
        ("final ||s - s_d||", f"{s['final_error_norm']:.3e}"),
        ("final cMo t", str([round(x, 4) for x in s["final_cMo"]["t"]])),
        ("final cMo theta-u (deg)", str([round(x, 3) for x in s["final_cMo"]["thetau_deg"]])),
        ("wall time", f"{s['wall_time']:.3f} s ({1e6 * s['seconds_per_iteration']:.1f} us/iteration)"),
    ]
    if s["limits"] is not None:
        rows.append(("velocity limit hits", str(s["limits"]["hits"])))
    for kind, params in (s.get("extraction_error") or {}).items():
        if isinstance(params, dict):
            text = ", ".join(f"{name} {v['median']:.3g}/{v['max']:.3g} {v['unit']}" for name, v in params.items())
            rows.append((f"extraction error {kind} (median/max)", text))
    for r in rows:
        tab.add_row(*r)
    return tab


def cmd_run(args) -> int:
    """``vservo-sim run SCENARIO [--ideal] [--out DIR] [--rrd FILE] [--max-iter N] [--quiet]``."""
    try:
        sc = load_scenario(args.scenario)
        plant = make_plant(sc, ideal=args.ideal)
        task = make_task(sc)
    except (ScenarioError, TaskError, FilterError) as exc:
        raise UserError(str(exc)) from exc
    if args.max_iter is not None and args.max_iter < 1:
        raise UserError(f"--max-iter: expected a positive integer, got {args.max_iter}")
    recorder = None
    if args.rrd:
        try:
            from .record import Recorder
        except ImportError as exc:
            raise UserError(f"--rrd: recording is not available in this build ({exc})") from exc
        recorder = Recorder(
            args.rrd,
            scenario_name=sc.name,
            features=sc.features,
            targets=sc.targets,
            intrinsics=getattr(plant, "intrinsics", None),
            wMo=plant.wMo,
        )
    n_max = sc.stop.max_iterations if args.max_iter is None else args.max_iter
    try:
        if args.quiet:
            result = run(sc, plant=plant, task=task, max_iterations=n_max, recorder=recorder)
        else:
            from rich.progress import BarColumn, Progress, TextColumn

            with Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                TextColumn("{task.completed}/{task.total}  ||s - s_d|| = {task.fields[err]}"),
                transient=True,
            ) as prog:
                bar = prog.add_task(sc.name, total=n_max, err="?")
                result = run(
                    sc, plant=plant, task=task, max_iterations=n_max, recorder=recorder,
                    progress=lambda i, en: prog.update(bar, completed=i, err=f"{en:.2e}"),
                )
    finally:
        if recorder is not None:
            recorder.close()
        if hasattr(plant, "close"):
            plant.close()
    if args.out:
        write_outputs(result, args.out)
    if not args.quiet:
        from rich.console import Console

        Console().print(_summary_table(result))
    return EXIT_CODES[result.status]


def cmd_list(args) -> int:
    """``vservo-sim list``: one line per shipped scenario, ``name  description``."""
    items = list_scenarios()
    width = max((len(n) for n, _ in items), default=0)
    for name, desc in items:
        sys.stdout.write(f"{name:<{width}}  {desc}\n")
    return 0
