"""Wall time of the rendered closed loop on the UR5, split render / extract / control / physics / record,
beside the render-only time of the same scene and camera (the loop's own states, rendered back to back),
and the peak RSS.

Each round runs the loop recorded and unrecorded, on fresh plants, alternately (a neighbour's load on a shared
machine hits both alike); medians over ``--rounds`` are shown, with recorded / unrecorded and each over
render-only, all from the same invocation.

Run: ``.venv/bin/python benchmarks/bench_loop.py [--scenario cylinder] [--iterations 150] [--rounds 3]``
``[--view-every K] [--no-record] [--json]``

Targets (issue 4, 2-core machine, 640x480): total per iteration <= 1.25 x render-only; >= 2x real time
with a 30 Hz camera (<= 16.7 ms per iteration); peak RSS <= 600 MB.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vservo_sim.process import configure  # noqa: E402

configure()  # as the vservo-sim command does: MUJOCO_GL=egl, OpenCV on one thread

import numpy as np  # noqa: E402

from vservo_sim import runner  # noqa: E402
from vservo_sim.scenario import load_scenario  # noqa: E402
from vservo_sim.sim.arm_plant import arm_plant  # noqa: E402

CAMERA_HZ = 30.0


class _TimedRecorder:
    """Wraps a recorder (or nothing) and times what the runner calls on it each step."""

    def __init__(self, inner) -> None:
        self.inner, self.times = inner, []

    def log_step(self, **kw) -> None:
        t0 = time.perf_counter()
        if self.inner is not None:
            self.inner.log_step(**kw)
        self.times.append(time.perf_counter() - t0)

    def log_robot(self, link_poses) -> None:
        t0 = time.perf_counter()
        if self.inner is not None:
            self.inner.log_robot(link_poses)
        self.times[-1] += time.perf_counter() - t0


def _make_recorder(sc, plant, rrd: Path, view_every: int | None = None, worker: str | None = None):
    """The runner's Rerun recorder (as ``vservo-sim run --rrd`` builds it), with ``view_every`` and
    ``worker`` if given."""
    from vservo_sim.record import Recorder

    kw = {} if view_every is None else {"view_every": view_every}
    kw |= {} if worker is None else {"worker": worker}
    return Recorder(
        rrd, scenario_name=sc.name, features=sc.features, targets=sc.targets, intrinsics=plant.intrinsics,
        believed_intrinsics=plant.believed_intrinsics, wMo=plant.wMo, **kw,
    )  # fmt: skip


def _record_states(plant) -> list[np.ndarray]:
    """Keep the simulator state (qpos) of every frame the plant renders, for :func:`_render_only`."""
    states: list[np.ndarray] = []
    observe = plant.observe

    def observe_and_keep():
        states.append(plant.world.data.qpos.copy())
        return observe()

    plant.observe = observe_and_keep
    return states


def _render_only(plant, states: list[np.ndarray]) -> float:
    """Mean seconds of rendering the same scene and camera at the same states as the loop (the views differ
    along a run, and so does the render cost), with nothing else running."""
    import mujoco

    world = plant.world
    total = 0.0
    for q in states:
        world.data.qpos[:] = q
        mujoco.mj_forward(world.model, world.data)
        t0 = time.perf_counter()
        world.render()
        total += time.perf_counter() - t0
    return total / max(len(states), 1)


def measure(sc, iterations: int, record: bool, view_every: int | None, worker: str | None = None) -> dict:
    """One rendered run on a fresh plant (recorded or not), then the render-only time of its own states. The
    recorder is built before the clock starts (a recording process starts then)."""
    plant = arm_plant(sc)
    states = _record_states(plant)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            rrd = Path(tmp) / "bench.rrd"
            inner = _make_recorder(sc, plant, rrd, view_every, worker) if record else None
            rec = _TimedRecorder(inner)
            t0 = time.perf_counter()
            res = runner.run(sc, plant=plant, max_iterations=iterations, recorder=rec)
            if inner is not None:  # the worker's backlog counts: drain it inside the timing
                inner.close()
            wall = time.perf_counter() - t0
        n = max(res.summary["iterations"], 1)
        parts = {k: float(np.mean(v)) * 1e3 for k, v in plant.timings.items()}
        parts["record"] = float(np.mean(rec.times)) * 1e3 if rec.times else 0.0
        total = wall / (n + 1) * 1e3
        parts["other"] = total - sum(parts.values())
        render_only = _render_only(plant, states) * 1e3
        return {"status": res.status, "n": n, "total": total, "parts": parts, "render_only": render_only,
                "extraction_error": res.summary["plant"].get("extraction_error", {})}  # fmt: skip
    finally:
        plant.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="cylinder")
    ap.add_argument("--iterations", type=int, default=150)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--rounds", type=int, default=3, help="alternated rounds of each mode (medians shown)")
    ap.add_argument("--view-every", type=int, default=None, help="the recorder's view_every (its default if unset)")
    ap.add_argument("--no-record", action="store_true", help="only the unrecorded loop")
    ap.add_argument(
        "--workers", nargs="+", default=["process"], choices=["process", "thread", "inline"],
        help="the recorder's worker(s) to time, each as a recorded mode (default: process, the runner's)",
    )  # fmt: skip
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)

    sc = load_scenario(
        args.scenario, overrides={"robot": "ur5", "camera.width": args.width, "camera.height": args.height}
    )
    recorded = {"recorded" if w == "process" else f"recorded-{w}": w for w in args.workers}
    modes = ("unrecorded",) if args.no_record else (*recorded, "unrecorded")
    runs: dict[str, list[dict]] = {m: [] for m in modes}
    for _ in range(args.rounds):  # alternated: a neighbour's load on a shared machine hits both modes alike
        for m in modes:
            runs[m].append(measure(sc, args.iterations, m in recorded, args.view_every, recorded.get(m)))
    med = {m: {k: float(np.median([r[k] for r in rs])) for k in ("total", "render_only")} for m, rs in runs.items()}
    for m, rs in runs.items():
        med[m]["parts"] = {k: float(np.median([r["parts"][k] for r in rs])) for k in rs[0]["parts"]}
    render_only = float(np.median([r["render_only"] for rs in runs.values() for r in rs]))
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    period_ms = 1e3 / CAMERA_HZ
    first = runs[modes[0]][0]
    out = {
        "scenario": args.scenario,
        "status": first["status"],
        "iterations": first["n"],
        "image": [args.width, args.height],
        "rounds": args.rounds,
        "view_every": args.view_every,
        "ms_per_iteration": {m: {"total": v["total"], **v["parts"]} for m, v in med.items()},
        "render_only_ms": render_only,
        "total_over_render_only": {m: v["total"] / render_only for m, v in med.items()},
        # per round (the two runs of a round are neighbours in time), then the median over rounds
        "recorded_over_unrecorded": {
            m: float(np.median([r["total"] / u["total"] for r, u in zip(runs[m], runs["unrecorded"])]))
            for m in recorded
            if "unrecorded" in runs
        },
        "recorded_over_its_render_only": {
            m: float(np.median([r["total"] / r["render_only"] for r in runs[m]])) for m in recorded if m in runs
        },
        "real_time_factor_30hz": {m: period_ms / v["total"] for m, v in med.items()},
        "peak_rss_mb": rss_mb,
        "extraction_error": first["extraction_error"],
        "targets": {"total_over_render_only": 1.25, "real_time_factor_30hz": 2.0, "peak_rss_mb": 600},
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"rendered closed loop, {args.scenario}, {args.width}x{args.height}, {first['n']} iterations "
        f"({first['status']}), median of {args.rounds} alternated rounds"
    )
    names = list(next(iter(med.values()))["parts"])
    print(f"  {'ms per iteration':<18s}" + "".join(f"{m:>12s}" for m in med))
    for k in ["total", *names]:
        print(f"  {k:<18s}" + "".join(f"{(v['total'] if k == 'total' else v['parts'][k]):12.2f}" for v in med.values()))
    print(f"  render-only (same scene and camera): {render_only:.2f} ms")
    for m, v in out["total_over_render_only"].items():
        print(f"  {m} total / render-only: {v:.2f} (target <= 1.25)")
    for m, v in out["recorded_over_unrecorded"].items():
        print(f"  {m} / unrecorded total, per round: {v:.2f} (median of rounds)")
    for m, v in out["recorded_over_its_render_only"].items():
        print(f"  {m} total / its own render-only, per run: {v:.2f}")
    for m, v in out["real_time_factor_30hz"].items():
        print(f"  {m} real-time factor at {CAMERA_HZ:g} Hz: {v:.2f} (target >= 2)")
    print(f"  peak RSS: {rss_mb:.0f} MB (target <= 600)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
