"""Study: the convergence domains of the cylinder and sphere tasks over initial poses (batched ideal runs).

Run: ``make studies`` or ``.venv/bin/python studies/domains.py [--out docs/studies]``.

- Cylinder (paper §5.1, ``cylinder`` without its secondary task, lambda = 0.5, stop at convergence): the start
  turned by ``elevation_deg`` about the desired camera's x axis around the target (which tilts the cylinder's
  axis towards the optical axis) and shifted by ``tx`` across the axis. The
  rotation about the cylinder's own axis (``azimuth_deg``, about the camera's y axis) is in the kernel of L and
  left out: every such start already has ``s = s_d``.
- Sphere (paper §5.2, ``sphere``, reduced features): the start shifted by ``tx`` across the optical axis, at a
  ``distance`` from the centre. Any turn about the centre is in the kernel of L (the ball-and-socket linkage).

Each grid is one sweep; the figures are the sweeps' ``domain.png`` with each run's status.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from vservo_sim.sweep.run import sweep

STUDIES = {
    "cylinder_domain": dict(
        scenario="cylinder", grid=["elevation_deg=-80:80:41", "tx=-0.6:0.6:41"],
        overrides={"task.secondary": None, "task.stop.at_convergence": True, "task.lambda": 0.5},
    ),
    "sphere_domain": dict(
        scenario="sphere", grid=["tx=-0.8:0.8:41", "distance=0.3:3.0:41"], overrides={},
    ),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/studies")
    ap.add_argument("--work", default="out/studies")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    numbers = {}
    for name, st in STUDIES.items():
        work = Path(args.work) / name
        if work.exists():
            shutil.rmtree(work)
        s = sweep(st["scenario"], grid=st["grid"], overrides=st["overrides"], out=work, workers=2, chunk=250)
        shutil.copy(work / "domain.png", out / f"{name}.png")
        numbers[name] = {k: s[k] for k in ("runs", "status_counts", "converged_fraction", "iterations_of_converged")}
        numbers[name]["grid"] = st["grid"]
    (out / "domains.json").write_text(json.dumps(numbers, indent=2) + "\n")
    print(json.dumps(numbers, indent=2))


if __name__ == "__main__":
    main()
