"""What the private gufunc behind ``svd_reduced`` saves over the public ``np.linalg.svd(full_matrices=False)``.

Run: ``.venv/bin/python benchmarks/bench_svd.py [--json] [--rounds R]``. For one 8 x 6 L (four points, a
``current`` step's SVD) and a stack of 1,000 (a batch's), both calls are timed in alternated rounds (so that
both see the same load); the best of each is printed, in microseconds per call. Figures are printed, never
asserted.
"""

from __future__ import annotations

import argparse
import json
import timeit

import numpy as np

from vservo_sim.control import task


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    cases = {"8x6": (rng.normal(size=(8, 6)), 20000), "1000x8x6": (rng.normal(size=(1000, 8, 6)), 50)}
    res = {}
    for label, (L, n) in cases.items():
        calls = {"svd_reduced": lambda L=L: task.svd_reduced(L),
                 "np.linalg.svd": lambda L=L: np.linalg.svd(L, full_matrices=False)}
        best = dict.fromkeys(calls, np.inf)
        for _ in range(args.rounds):
            for name, call in calls.items():
                best[name] = min(best[name], timeit.timeit(call, number=n) / n)
        res[label] = {k: 1e6 * v for k, v in best.items()}
    if args.json:
        print(json.dumps(res))
        return
    found = task._SVD_REDUCED is not None
    print(f"us per call, best of {args.rounds} alternated rounds; private gufunc found: {found}")
    for label, row in res.items():
        a, b = row["svd_reduced"], row["np.linalg.svd"]
        print(f"  {label:<9} svd_reduced {a:9.2f}  np.linalg.svd {b:9.2f}  saved {b - a:8.2f}"
              f" ({100 * (b - a) / b:.0f}%)")


if __name__ == "__main__":
    main()
