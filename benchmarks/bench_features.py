"""Microseconds per ``project`` and per ``interaction`` call, for each primitive and a four-point set.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_features.py [--json] [--repeat N]``.
Figures are printed, never asserted: these machines are noisy. A trivial numpy baseline (a 2x6 array
build) is measured in the same run so figures can be compared across machines.
"""

from __future__ import annotations

import argparse
import json
import platform
import timeit

import numpy as np

from vservo_sim.features import FeatureSet, Point
from vservo_sim.geometry import pose


def _primitives() -> dict[str, object]:
    from vservo_sim.features.circle import Circle
    from vservo_sim.features.cylinder import Cylinder
    from vservo_sim.features.line import Line
    from vservo_sim.features.segment import Segment
    from vservo_sim.features.sphere import Sphere

    square = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]
    return {
        "point": Point([0.05, -0.02, 0.1]),
        "segment": Segment([-0.1, 0.0, 0.0], [0.1, 0.05, 0.1]),
        "line": Line([0.1, 0.0, 0.0], [0.0, 1.0, 0.2]),
        "circle": Circle([0.0, 0.0, 0.0], [0.1, 0.0, 1.0], 0.1),
        "sphere": Sphere([0.0, 0.0, 0.0], 0.1),
        "sphere_reduced": Sphere([0.0, 0.0, 0.0], 0.1, reduced=True),
        "cylinder": Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.1),
        "four_points": FeatureSet([Point(p) for p in square]),
    }


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--number", type=int, default=2000)
    args = ap.parse_args()
    cMo = pose([0.05, -0.03, 1.2], [0.1, -0.2, 0.15])

    def best_us(fn) -> float:
        return min(timeit.repeat(fn, number=args.number, repeat=args.repeat)) / args.number * 1e6

    baseline = best_us(lambda: np.array([[1.0, 0.0, 0.5, 0.1, -1.0, 0.2], [0.0, 1.0, 0.5, 1.0, -0.1, -0.2]]))
    results = {}
    for name, f in _primitives().items():
        results[name] = {
            "project_us": best_us(lambda f=f: f.project(cMo)),
            "interaction_us": best_us(lambda f=f: f.interaction(cMo)),
        }
    if args.json:
        print(json.dumps({"cpu": _cpu_name(), "baseline_numpy_2x6_us": baseline, "features": results}, indent=2))
        return
    print(f"CPU: {_cpu_name()}")
    print(f"baseline: np.array of a 2x6 list: {baseline:.2f} us")
    print(f"{'feature':<16}{'project (us)':>14}{'interaction (us)':>18}")
    for name, r in results.items():
        print(f"{name:<16}{r['project_us']:>14.2f}{r['interaction_us']:>18.2f}")


if __name__ == "__main__":
    main()
