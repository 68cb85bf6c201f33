"""Paper §5.3 in one run on the cart, both bases: wall following, the arm's half-turn, the turn about the corner.

Run: ``nice -n 10 .venv/bin/python benchmarks/bench_wall_and_corner.py [--size 640x480] [--exact] [--json]``.
Drives the phases by hand (:func:`vservo_sim.sim.wall_and_corner.run_wall_and_corner`) on the rendered cart,
``base = "wheels"`` and ``base = "kinematic"`` in the same run, and prints each phase's ground-truth figures
(wall distance / height ranges and travel; corner distance range and bearing sweep), the wheel slip, the twist
residual and the seconds taken. Figures are printed, never asserted (the tests assert the targets on short runs).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from vservo_sim.sim.cart import CartPlant, cart_world
from vservo_sim.sim.wall_and_corner import WallAndCornerPlan, run_wall_and_corner, wall_features


def run(base: str, width: int, height: int, rendered: bool) -> dict:
    plan = WallAndCornerPlan()
    world = cart_world(base, width=width, height=height, fovy_deg=60.0)
    plant = CartPlant(world, wall_features(), plan.dt, np.array(plan.q0), rendered=rendered)
    try:
        t0 = time.perf_counter()
        records = run_wall_and_corner(plant, plan)
        wall_s = time.perf_counter() - t0
        summary = plant.summary()
    finally:
        plant.close()
    return {
        "base": base,
        "image": f"{width}x{height}",
        "features": "rendered" if rendered else "exact",
        "seconds": wall_s,
        "phases": [r.summary() for r in records],
        "path_xy": np.array(plant.history["q"])[:, :2][::25].round(3).tolist(),
        "plant": {k: summary[k] for k in ("wheel_slip_m_s", "base_twist_error_max", "lateral_speed_max_m_s",
                                           "twist_residual_max", "collision", "extraction_error")},
    }


KEYS = {
    "wall": ("wall_distance_range_m", "height_range_m", "travel_m", "error_norm_max", "twist_residual_max",
             "wheel_slip_max_m_s", "lateral_speed_max_m_s", "limited_periods"),
    "half_turn": ("joint_error_rad", "wheel_slip_max_m_s"),
    "corner": ("corner_distance_range_m", "corner_bearing_sweep_deg", "corner_distance_m", "error_norm_max",
               "twist_residual_max", "wheel_slip_max_m_s", "lateral_speed_max_m_s", "limited_periods"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--exact", action="store_true", help="exact (ground-truth) features instead of rendered")
    ap.add_argument("--base", choices=("wheels", "kinematic", "both"), default="both")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    bases = ("wheels", "kinematic") if args.base == "both" else (args.base,)
    out = [run(b, w, h, not args.exact) for b in bases]
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for r in out:
        print(f"== base {r['base']}, {r['image']} {r['features']}: {r['seconds']:.1f} s")
        for ph in r["phases"]:
            figs = ", ".join(f"{k} {ph.get(k)!r}" if not isinstance(ph.get(k), float) else f"{k} {ph[k]:.4g}"
                             for k in KEYS[ph["name"]])
            print(f"  {ph['name']:9s} {ph['status']:8s} {ph['periods']:4d} periods  {figs}  {ph['message'][:160]}")
        print(f"  plant: {r['plant']}")


if __name__ == "__main__":
    main()
