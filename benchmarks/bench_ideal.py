"""Microseconds per iteration of the ideal control loop, ``desired`` and ``current`` L, per scenario.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_ideal.py [--json] [--repeat N] [--toolbox PYTHON]``.
Each scenario is run to a fixed number of iterations (stop at convergence disabled) on the free-flying camera
with exact features, once with ``task.interaction = "desired"`` and once with ``"current"``; the best of
``--repeat`` runs is reported, with the CPU name. Figures are printed, never asserted.

``--toolbox PYTHON``: also time Corke's machinevision-toolbox-python IBVS step (``benchmarks/toolbox_ibvs.py``
run by that interpreter, which must have the toolbox) in the same rounds as the four-point loop, interleaved so
that both see the same load, and print the ratio. Target: four points, ``current``, 6x faster.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import time
from pathlib import Path

from vservo_sim.loop.runner import run
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.scenario.task import make_task

SCENARIOS = {"four_points": "rigid", "cylinder": "cylinder", "sphere": "sphere"}
MODES = ("desired", "current")
ITERATIONS = 4000
TOOLBOX_SCRIPT = Path(__file__).with_name("toolbox_ibvs.py")


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def loop_timer(name: str, mode: str, iterations: int = ITERATIONS):
    """A callable that runs the scenario once and returns its microseconds per iteration."""
    sc = load_scenario(
        name, {"task.stop.at_convergence": False, "task.stop.max_iterations": iterations, "task.interaction": mode}
    )
    plant, task = make_plant(sc, ideal=True), make_task(sc)

    def once() -> float:
        t0 = time.perf_counter()
        r = run(sc, plant=plant, task=task)
        return 1e6 * (time.perf_counter() - t0) / max(r.summary["iterations"], 1)

    return once


def toolbox_us(python: str, iterations: int) -> float:
    """One timing of the toolbox's IBVS step (best of 1 run of ``iterations`` steps) in a subprocess."""
    cmd = [python, str(TOOLBOX_SCRIPT), "--iterations", str(iterations), "--repeat", "1"]
    return float(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.split()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help='print {"scenario": {"desired": us, "current": us}, ...}')
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--toolbox", metavar="PYTHON", help="an interpreter with machinevision-toolbox-python")
    args = ap.parse_args()
    timers = {(label, mode): loop_timer(name, mode) for label, name in SCENARIOS.items() for mode in MODES}
    best = {key: float("inf") for key in timers}
    tb = float("inf")
    for _ in range(args.repeat):  # rounds: every loop once, then the toolbox, so that all see the same load
        for key, once in timers.items():
            best[key] = min(best[key], once())
        if args.toolbox:
            tb = min(tb, toolbox_us(args.toolbox, 1000))
    res = {label: {mode: best[(label, mode)] for mode in MODES} for label in SCENARIOS}
    if args.toolbox:
        res["toolbox_ibvs_four_points"] = tb
    if args.json:
        print(json.dumps(res))
        return
    print(f"ideal loop, {ITERATIONS} iterations, best of {args.repeat}; CPU: {cpu_name()}")
    print(f"  {'scenario':<12} {'desired':>9} {'current':>9}  us/iteration")
    for label in SCENARIOS:
        print(f"  {label:<12} {res[label]['desired']:9.1f} {res[label]['current']:9.1f}")
    if args.toolbox:
        cur = res["four_points"]["current"]
        print(f"  machinevision-toolbox IBVS step (four points, true depth, pinv each step): {tb:.1f} us")
        des = res["four_points"]["desired"]
        print(f"  ratio toolbox / vservo-sim current: {tb / cur:.2f}x;  / desired: {tb / des:.2f}x")


if __name__ == "__main__":
    main()
