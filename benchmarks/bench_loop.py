"""Wall time of the rendered closed loop on the UR5, split render / extract / control / physics / record,
beside the render-only time of the same scene and camera (the loop's own states, rendered back to back),
and the peak RSS.

Run: ``.venv/bin/python benchmarks/bench_loop.py [--scenario cylinder] [--iterations 150] [--json]``

Targets (issue 4, 2-core machine, 640x480): total per iteration <= 1.25 x render-only; >= 2x real time
with a 30 Hz camera (<= 16.7 ms per iteration); peak RSS <= 600 MB.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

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


def _make_recorder(sc, plant, rrd: Path):
    """The runner's Rerun recorder (as ``vservo-sim run --rrd`` builds it)."""
    from vservo_sim.record import Recorder

    return Recorder(
        rrd, scenario_name=sc.name, features=sc.features, targets=sc.targets, intrinsics=plant.intrinsics, wMo=plant.wMo
    )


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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="cylinder")
    ap.add_argument("--iterations", type=int, default=150)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--no-record", action="store_true", help="do not log to Rerun")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)

    sc = load_scenario(
        args.scenario, overrides={"robot": "ur5", "camera.width": args.width, "camera.height": args.height}
    )
    plant = arm_plant(sc)
    states = _record_states(plant)
    with tempfile.TemporaryDirectory() as tmp:
        inner = None if args.no_record else _make_recorder(sc, plant, Path(tmp) / "bench.rrd")
        rec = _TimedRecorder(inner)
        t0 = time.perf_counter()
        res = runner.run(sc, plant=plant, max_iterations=args.iterations, recorder=rec)
        if inner is not None:  # the background writer's backlog counts: drain it inside the timing
            inner.close()
        wall = time.perf_counter() - t0
    n = max(res.summary["iterations"], 1)
    parts = {k: float(np.mean(v)) * 1e3 for k, v in plant.timings.items()}
    parts["record"] = float(np.mean(rec.times)) * 1e3 if rec.times else 0.0
    total = wall / (n + 1) * 1e3
    parts["other"] = total - sum(parts.values())
    render_only = _render_only(plant, states) * 1e3
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    period_ms = 1e3 / CAMERA_HZ
    out = {
        "scenario": args.scenario,
        "status": res.status,
        "iterations": n,
        "image": [args.width, args.height],
        "recording": inner is not None,
        "ms_per_iteration": {"total": total, **parts},
        "render_only_ms": render_only,
        "total_over_render_only": total / render_only,
        # the loop's own work besides rendering, against the render-only time: what the loop adds to a render
        "besides_render_over_render_only": (total - parts["render"]) / render_only,
        "in_loop_render_over_render_only": parts["render"] / render_only,
        "real_time_factor_30hz": period_ms / total,
        "peak_rss_mb": rss_mb,
        "extraction_error": res.summary["plant"].get("extraction_error", {}),
        "targets": {"total_over_render_only": 1.25, "real_time_factor_30hz": 2.0, "peak_rss_mb": 600},
    }
    plant.close()
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"rendered closed loop, {args.scenario}, {args.width}x{args.height}, {n} iterations ({res.status})")
    for k, v in out["ms_per_iteration"].items():
        print(f"  {k:<8s} {v:7.2f} ms")
    print(f"  render-only (same scene and camera): {render_only:.2f} ms")
    print(f"  total / render-only: {out['total_over_render_only']:.2f} (target <= 1.25)")
    print(
        f"  of which: in-loop render / render-only {out['in_loop_render_over_render_only']:.2f},"
        f" work besides rendering / render-only {out['besides_render_over_render_only']:.2f}"
    )
    print(f"  real-time factor at {CAMERA_HZ:g} Hz: {out['real_time_factor_30hz']:.2f} (target >= 2)")
    print(f"  peak RSS: {rss_mb:.0f} MB (target <= 600)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
