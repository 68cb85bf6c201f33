"""One chunk of a sweep: its runs through one batched ideal loop, returned as table columns.

A chunk is picklable plain data (the scenario's name or path, its overrides, the runs' parameters), so that a
process pool or a Ray cluster runs the same function and gets the same rows.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..loop.runner import run
from ..scenario.scenario import load_scenario
from ..scenario.task import make_task
from ..sim.batch import run_batch
from .spec import PARAMS, POSE_PARAMS, SweepError, start_pose

__all__ = ["run_chunk", "chunk_columns", "batch_columns", "run_rendered", "COLUMNS", "VERDICT_COLUMNS",
           "verdict_columns"]

#: The pose verdict's columns (ground truth; vservo_sim/linkage/pose_error.py).
VERDICT_COLUMNS = ("reached_desired_pose", "outside_kernel_m", "outside_kernel_deg", "along_kernel_m",
                   "along_kernel_deg")

#: Result columns, after the parameter columns.
COLUMNS = (
    "status", "iterations", "converged_at", "final_error_norm", "cond_min", "cond_max", "max_distance", "limit_hits",
    "failure", *VERDICT_COLUMNS,
)


def verdict_columns(verdicts: list[dict]) -> dict[str, list]:
    """The sweep table's pose-verdict columns (:data:`VERDICT_COLUMNS`) from the runs' summary verdicts:
    ``reached_desired_pose`` (null without a desired pose), the pose error outside and along ker L(s_d)
    (nan without one)."""
    nan = float("nan")
    cols: dict[str, list] = {c: [] for c in VERDICT_COLUMNS}
    for v in verdicts:
        err = v["pose_error"]
        cols["reached_desired_pose"].append(v["reached_desired_pose"])
        for side in ("outside", "along"):
            part = None if err is None else err[f"{side}_kernel"]
            cols[f"{side}_kernel_m"].append(nan if part is None else part["translation_m"])
            cols[f"{side}_kernel_deg"].append(nan if part is None else part["rotation_deg"])
    return cols


def _start(sc, params: dict[str, list], i: int) -> np.ndarray:
    """Run ``i``'s start pose from its start-pose parameters (the others keep :func:`start_pose`'s defaults)."""
    if sc.desired_cMo is None:
        raise SweepError(f"{sc.name}: start-pose parameters need a desired pose (task.desired.cMo)")
    return start_pose(sc.desired_cMo, **{p: params[p][i] for p in POSE_PARAMS if p in params})


def run_chunk(
    scenario: str, overrides: dict[str, Any], run_ids: list[int], params: dict[str, list], max_iterations: int | None
) -> dict[str, list]:
    """Run the runs ``run_ids`` with their ``params`` (one list per swept parameter) as one batch.

    Returns the columns ``run``, each parameter, then :data:`COLUMNS` (``failure`` is the message of a run that
    did not converge, empty otherwise).
    """
    return chunk_columns(load_scenario(scenario, overrides), run_ids, params, max_iterations)


def chunk_columns(sc, run_ids: list[int], params: dict[str, list], max_iterations: int | None) -> dict[str, list]:
    """:func:`run_chunk` on a scenario already built (a :class:`~vservo_sim.scenario.scenario.Scenario`)."""
    n = len(run_ids)
    starts = None if not any(p in params for p in POSE_PARAMS) else np.stack([_start(sc, params, i) for i in range(n)])
    per_run = {PARAMS[k].batch: v for k, v in params.items() if PARAMS[k].batch is not None}
    b = run_batch(sc, start_cMo=starts, task=make_task(sc), max_iterations=max_iterations, **per_run)
    out: dict[str, list] = {"run": list(run_ids)}
    out.update({k: list(v) for k, v in params.items()})
    out.update(batch_columns(b))
    return out


def batch_columns(b) -> dict[str, list]:
    """:data:`COLUMNS` of a :class:`~vservo_sim.sim.batch.BatchResult`, one entry per run."""
    return {
        "status": list(b.status),
        "iterations": b.iterations.tolist(),
        "converged_at": b.converged_at.tolist(),
        "final_error_norm": b.final_error_norm.tolist(),
        "cond_min": b.cond_min.tolist(),
        "cond_max": b.cond_max.tolist(),
        "max_distance": b.max_distance.tolist(),
        "limit_hits": b.limit_hits.tolist(),
        "failure": [m if st != "converged" else "" for st, m in zip(b.status, b.message)],
        **verdict_columns(b.pose_verdict),
    }


def run_rendered(
    scenario: str, overrides: dict[str, Any], run_ids: list[int], params: dict[str, list], max_iterations: int | None
) -> dict[str, list]:
    """The same rows as :func:`run_chunk`, each run alone on the scenario's own plant (a rendered robot: the UR5,
    the cart) through ``runner.run``. ``cond_min`` / ``cond_max`` are not measured there (nan)."""
    cols: dict[str, list] = {"run": list(run_ids), **{k: list(v) for k, v in params.items()}}
    cols.update({c: [] for c in COLUMNS})
    for i in range(len(run_ids)):
        o = dict(overrides)
        o.update({PARAMS[k].key: v[i] for k, v in params.items() if PARAMS[k].key is not None})
        sc = load_scenario(scenario, o)
        if any(p in params for p in POSE_PARAMS):
            sc = sc.replace(start_cMo=_start(sc, params, i))
        try:
            r = run(sc, max_iterations=max_iterations)
        except ValueError as exc:  # the plant cannot start there (an IK or model error): that run's row says why
            for c, v in zip(COLUMNS, ("error", 0, -1, float("nan"), float("nan"), float("nan"), float("nan"), 0)):
                cols[c].append(v)
            cols["failure"].append(f"{type(exc).__name__}: {exc}")
            # not run: it did not reach the desired pose (null where there is none, as every row of this table)
            none = sc.desired_cMo is None or sc.phases is not None
            missing = {"pose_error": None, "reached_desired_pose": None if none else False}
            for c, v in verdict_columns([missing]).items():
                cols[c] += v
            continue
        s = r.summary
        cols["status"].append(s["status"])
        cols["iterations"].append(s["iterations"])
        cols["converged_at"].append(-1 if s["converged_at"] is None else s["converged_at"])
        cols["final_error_norm"].append(s["final_error_norm"])
        cols["cond_min"].append(float("nan"))
        cols["cond_max"].append(float("nan"))
        cols["max_distance"].append(float(np.sqrt((r.cMo[:, :3, 3] ** 2).sum(axis=1)).max(initial=0.0)))
        cols["limit_hits"].append(0 if s["limits"] is None else s["limits"]["hits"])
        cols["failure"].append(s["message"] if s["status"] != "converged" else "")
        for c, v in verdict_columns([s]).items():
            cols[c] += v
    return cols
