"""Extraction time per frame (ms) of FeatureTracker.update at 640x480, per feature kind, and the
render time for comparison. Run: .venv/bin/python benchmarks/bench_vision.py"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_vision_accuracy import CASES, OBJECTS  # noqa: E402
from test_vision_support import inverse, look_at, place_camera, scene  # noqa: E402

from vservo_sim.features import FeatureSet  # noqa: E402
from vservo_sim.geometry import pose  # noqa: E402
from vservo_sim.vision import FeatureTracker, extraction_error  # noqa: E402

log = logging.getLogger("bench_vision")


def main(frames: int = 30) -> None:
    model, data, cam = scene(OBJECTS, 640, 480)
    K = cam.intrinsics
    for name, (feats, target) in CASES.items():
        fs = FeatureSet(feats)
        off = [0.3, -0.4, 0.15] if name == "segment" else [0.1, -0.35, 0.45]
        wMc = look_at(np.asarray(target) + off, target)
        place_camera(model, data, wMc)
        tracker = FeatureTracker(fs, K)
        res = tracker.init(cam.rgb(data), fs.project(inverse(wMc)))
        init_ms, t_upd, t_render, meas, exact = res.time_ms, [], [], [], []
        for _ in range(frames):
            wMc = wMc @ pose([0.001, 0.0, 0.001], [0.0, 0.001, 0.002])
            place_camera(model, data, wMc)
            t0 = time.perf_counter()
            img = cam.rgb(data)
            t_render.append(1e3 * (time.perf_counter() - t0))
            res = tracker.update(img)
            if not res.ok:
                print(f"{name}: {res.message}")
                break
            t_upd.append(res.time_ms)
            meas.append(res.s)
            exact.append(fs.project(inverse(wMc)))
        err = extraction_error(fs, np.array(meas), np.array(exact), K)
        kind = next(k for k in err if k != "frames")
        figures = ", ".join(f"{p} {v['median']:.3g}/{v['max']:.3g} {v['unit']}" for p, v in err[kind].items())
        print(
            f"{name:15s} init {init_ms:5.1f} ms, update median {np.median(t_upd):5.1f} ms "
            f"(render {np.median(t_render):4.1f} ms); error median/max: {figures}"
        )
    cam.close()


if __name__ == "__main__":
    main()
