"""Microseconds per step of Corke's machinevision-toolbox-python IBVS, four points, true depth (run by bench_ideal).

Run with a Python that has the toolbox (it is not a dependency of vservo-sim), e.g. a scratch venv:
``python -m venv /tmp/mvtb && /tmp/mvtb/bin/pip install machinevision-toolbox-python`` then
``/tmp/mvtb/bin/python benchmarks/toolbox_ibvs.py --iterations 2000``. It prints one number: the best over
``--repeat`` runs of the mean time of ``IBVS.step`` (graphics off). Each step projects the points, builds the
interaction matrix at the true depths, takes its pseudo-inverse and moves the camera: the work of a
vservo-sim step with ``interaction = "current"``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from machinevisiontoolbox import IBVS, CentralCamera
from spatialmath import SE3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    cam = CentralCamera.Default(name="")
    P = np.array([[-0.1, 0.1, 0.1, -0.1], [-0.1, -0.1, 0.1, 0.1], [0.0, 0.0, 0.0, 0.0]])
    p_d = 200 * np.array([[-1, -1, 1, 1], [-1, 1, 1, -1]]) + np.c_[cam.pp]
    ibvs = IBVS(cam, P=P, p_d=p_d, pose_0=SE3(0.05, -0.04, -1.3) * SE3.Rz(0.4), graphics=False, lmbda=0.04)
    best = float("inf")
    for _ in range(args.repeat):
        ibvs.init()
        t0 = time.perf_counter()
        for k in range(args.iterations):
            ibvs.step(k)
        best = min(best, (time.perf_counter() - t0) / args.iterations)
    print(f"{1e6 * best:.3f}")


if __name__ == "__main__":
    main()
