"""Microseconds per iteration of the ideal control loop (no recording, no progress display).

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_ideal.py [--json] [--repeat N]``.
Each scenario is run to a fixed number of iterations (stop at convergence disabled) on the free-flying camera
with exact features; the best of ``--repeat`` runs is reported, with the CPU name. Figures are printed, never
asserted. Target: <= 50 us per iteration for four points and the cylinder.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from vservo_sim.plants import make_plant
from vservo_sim.runner import run
from vservo_sim.scenario import load_scenario
from vservo_sim.scenario_task import make_task

SCENARIOS = {"cylinder": "cylinder", "sphere": "sphere", "four_points": "rigid"}
ITERATIONS = 4000


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def us_per_iteration(name: str, repeat: int) -> float:
    sc = load_scenario(name, {"task.stop.at_convergence": False, "task.stop.max_iterations": ITERATIONS})
    plant, task = make_plant(sc, ideal=True), make_task(sc)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = run(sc, plant=plant, task=task)
        wall = time.perf_counter() - t0
        best = min(best, wall / max(r.summary["iterations"], 1))
    return 1e6 * best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help='print {"scenario": us_per_iteration, ...}')
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    res = {label: us_per_iteration(name, args.repeat) for label, name in SCENARIOS.items()}
    if args.json:
        print(json.dumps(res))
        return
    print(f"ideal loop, {ITERATIONS} iterations, best of {args.repeat}; CPU: {cpu_name()}")
    for label, us in res.items():
        print(f"  {label:<12} {us:7.1f} us/iteration")


if __name__ == "__main__":
    main()
