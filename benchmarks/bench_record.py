"""Cost of recording a run to Rerun: ms per step and bytes per 100 frames, with and without a 640x480 image.

The image is a synthetic scene that changes every frame (a moving disc and line on a shaded background,
plus mild sensor noise), so neither JPEG nor the file's LZ4 compression sees repeated frames.

Run: ``.venv/bin/python benchmarks/bench_record.py [--steps N]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from vservo_sim.features import FeatureSet, Point
from vservo_sim.geometry import inverse, pose
from vservo_sim.intrinsics import Intrinsics
from vservo_sim.record import Recorder


def synthetic_image(i: int, rng: np.random.Generator, K: Intrinsics) -> np.ndarray:
    """A rendered-looking RGB frame that differs from the previous one."""
    yy, xx = np.mgrid[0 : K.height, 0 : K.width]
    img = np.stack([60 + xx * 0.2, 80 + yy * 0.2, np.full_like(xx, 120.0)], axis=-1)
    img = np.ascontiguousarray(img.astype(np.uint8))
    cv2.circle(img, (200 + i % 200, 240 - i % 100), 70, (240, 240, 240), -1, cv2.LINE_AA)
    cv2.line(img, (0, 100 + i % 200), (K.width, 300 - i % 200), (20, 20, 20), 9, cv2.LINE_AA)
    noise = rng.normal(0.0, 2.0, img.shape)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


def run(steps: int, with_image: bool, out: Path) -> tuple[float, float, float]:
    """(ms per logged step, MB of file per 100 frames, steps); images are made before the clock starts."""
    K = Intrinsics.from_fovy(60.0, 640, 480)
    pts = [Point(p) for p in ([-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0])]
    fs = FeatureSet(pts)
    fs.set_desired_pose(pose([0, 0, 0.5]))
    rng = np.random.default_rng(0)
    images = [synthetic_image(i, rng, K) for i in range(steps)] if with_image else [None] * steps
    path = out / f"bench_{'image' if with_image else 'ideal'}.rrd"
    t0 = time.perf_counter()
    with Recorder(path, scenario_name="bench", features=fs, targets=pts, intrinsics=K, wMo=np.eye(4)) as rec:
        for i in range(steps):
            cMo = pose([0.05, 0.02, 1.0 - 0.5 * i / steps], [0.1, 0.0, 0.2])
            s = fs.project(cMo)
            e = fs.error(s)
            rec.log_step(
                iteration=i,
                t=0.04 * i,
                s=s,
                s_d=fs.s_d,
                error=e,
                error_norm=float(np.linalg.norm(e)),
                T_S=np.full(6, 0.01),
                wMc=inverse(cMo),
                image=images[i],
                scalars={"cond_J": 3.0},
            )
    dt = time.perf_counter() - t0
    return 1e3 * dt / steps, path.stat().st_size / 1e6 * 100 / steps, steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        for with_image in (False, True):
            ms, mb, n = run(args.steps, with_image, Path(d))
            label = "640x480 JPEG q85" if with_image else "no image (ideal)"
            print(f"{label:18s}  {ms:6.2f} ms/step  {mb:6.3f} MB per 100 frames  ({n} steps, 4 points)")


if __name__ == "__main__":
    main()
