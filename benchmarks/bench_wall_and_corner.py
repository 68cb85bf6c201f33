"""Paper §5.3 in one run on the cart, both bases: wall following, the arm's half-turn, the turn about the corner.

Run: ``nice -n 10 .venv/bin/python benchmarks/bench_wall_and_corner.py [--size 640x480] [--exact] [--json]``.
Runs ``scenarios/wall_and_corner.toml`` through the runner's phases on ``base = "wheels"`` and
``base = "kinematic"`` in the same run, and prints each phase's ground-truth figures (wall distance / height
ranges and travel; corner distance range and bearing sweep), the wheel slip, the twist residual and the seconds
taken. Figures are printed, never asserted (tests/test_phases.py asserts the targets).
"""

from __future__ import annotations

import argparse
import json
import time

from vservo_sim.app.process import configure

configure()

from vservo_sim.loop.runner import run  # noqa: E402 - after configure(): MUJOCO_GL first
from vservo_sim.scenario.plants import make_plant  # noqa: E402 - after configure(): MUJOCO_GL first
from vservo_sim.scenario.scenario import load_scenario  # noqa: E402 - after configure(): MUJOCO_GL first

KEYS = {
    "wall": ("wall_distance_range_m", "height_range_m", "travel_m"),
    "half_turn": ("joint_error_rad",),
    "corner": ("corner_distance_range_m", "corner_bearing_sweep_deg", "corner_distance_m"),
}


def one(base: str, width: int, height: int, rendered: bool) -> dict:
    sc = load_scenario("wall_and_corner", {"cart.base": base, "camera.width": width, "camera.height": height,
                                           "cart.features": "rendered" if rendered else "exact"})
    plant = make_plant(sc)
    try:
        t0 = time.perf_counter()
        r = run(sc, plant=plant)
        seconds = time.perf_counter() - t0
    finally:
        plant.close()
    p = r.summary["plant"]
    return {
        "base": base, "image": f"{width}x{height}", "features": "rendered" if rendered else "exact",
        "status": r.status, "seconds": seconds, "phases": r.summary["phases"],
        "plant": {k: p.get(k) for k in ("wheel_slip_m_s", "base_twist_error_max", "lateral_speed_max_m_s",
                                        "twist_residual_max", "collision", "extraction_error")},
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
    out = [one(b, w, h, not args.exact) for b in bases]
    if args.json:
        print(json.dumps(out, indent=2, default=str))
        return
    for r in out:
        print(f"== base {r['base']}, {r['image']} {r['features']}: {r['status']} in {r['seconds']:.1f} s")
        for ph in r["phases"]:
            figs = dict(ph.get("metrics") or {}, **{k: ph[k] for k in ("joint_error_rad",) if k in ph})
            shown = ", ".join(f"{k} {figs[k]:.4g}" if isinstance(figs.get(k), float) else f"{k} {figs.get(k)}"
                              for k in KEYS[ph["name"]])
            print(f"  {ph['name']:9s} {ph['status']:9s} {ph['periods']:4d} periods  {shown}  {ph['message'][:120]}")
        print(f"  plant: {r['plant']}")


if __name__ == "__main__":
    main()
