"""Cost of one run-iteration of the batched ideal loop at N = 1, 100, 1,000, 10,000, beside the single-run loop.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_batch.py [--json] [--iterations K] [--sizes ...]``.
For the four-point (``rigid``) and cylinder scenarios as shipped (``desired`` L; the cylinder with its secondary
task), N runs start from poses drawn around the scenario's start and run K iterations each (stop at convergence
disabled, so every run costs K + 1 observations); the figure is wall time / run-iterations. The single-run loop
(``runner.run`` on the ideal camera) is timed in the same process over SINGLE_ITERATIONS iterations, so that its
per-run setup is amortised (its best case). Figures are printed, never asserted.
Target: at N >= 1,000 a run-iteration costs at most 1/50 of a single-run iteration.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from vservo_sim.geometry import pose, thetau
from vservo_sim.loop.runner import run
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.scenario.task import make_task
from vservo_sim.sim.batch import run_batch

SCENARIOS = {"four_points": "rigid", "cylinder": "cylinder"}
SINGLE_ITERATIONS = 2000


def starts_around(sc, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t0, tu0 = sc.start_cMo[:3, 3], thetau(sc.start_cMo)
    return np.stack([pose(t0 + rng.uniform(-0.03, 0.03, 3), tu0 + rng.uniform(-0.05, 0.05, 3)) for _ in range(n)])


def single_us(sc, repeat: int) -> float:
    plant, task = make_plant(sc, ideal=True), make_task(sc)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = run(sc, plant=plant, task=task)
        best = min(best, (time.perf_counter() - t0) / (r.summary["iterations"] + 1))
    return 1e6 * best


def batch_us(sc, n: int, repeat: int) -> float:
    S, task = starts_around(sc, n), make_task(sc)
    best = float("inf")
    for _ in range(repeat):
        b = run_batch(sc, start_cMo=S, task=task)
        best = min(best, b.wall_time / b.run_iterations)
    return 1e6 * best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--iterations", type=int, default=100, help="iterations per run (default 100)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 100, 1000, 10000])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    res: dict[str, dict[str, float]] = {}
    for label, name in SCENARIOS.items():
        sc = load_scenario(name, {"task.stop.at_convergence": False, "task.stop.max_iterations": args.iterations})
        long = load_scenario(name, {"task.stop.at_convergence": False, "task.stop.max_iterations": SINGLE_ITERATIONS})
        row = {"single": single_us(long, args.repeat)}
        for n in args.sizes:
            row[f"N={n}"] = batch_us(sc, n, 1 if n >= 10000 else args.repeat)
        res[label] = row
    if args.json:
        print(json.dumps(res))
        return
    print(f"us per run-iteration, {args.iterations} iterations per run; single: runner.run on the ideal camera,"
          f" {SINGLE_ITERATIONS} iterations")
    for label, row in res.items():
        single = row["single"]
        cells = "  ".join(f"{k} {v:7.3f} (1/{single / v:5.1f})" for k, v in row.items() if k != "single")
        print(f"  {label:<12} single {single:6.1f}  {cells}")


if __name__ == "__main__":
    main()
