"""Extraction time per frame (ms) of FeatureTracker.update at 640x480, per feature kind, on rendered frames,
with the extraction error against the exact projection and the render time beside it, under each OpenCV
thread count asked for.

Run: .venv/bin/python benchmarks/bench_vision.py [--frames 30] [--threads 1 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from vservo_sim.features import FeatureSet
from vservo_sim.geometry import inverse, pose
from vservo_sim.vision import FeatureTracker, extraction_error

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from vision_support import ACCURACY_CASES, ACCURACY_OBJECTS, look_at, place_camera, scene  # noqa: E402 - tests/ first

log = logging.getLogger("bench_vision")


def run_case(model, data, cam, name: str, frames: int, threads: int) -> dict:
    """Track one case over ``frames`` frames, each frame rendered just before its update as in the closed
    loop."""
    feats, target = ACCURACY_CASES[name]
    fs, K = FeatureSet(feats), cam.intrinsics
    off = [0.3, -0.4, 0.15] if name == "segment" else [0.1, -0.35, 0.45]
    wMc = look_at(np.asarray(target) + off, target)
    place_camera(model, data, wMc)
    cv2.setNumThreads(threads)
    tracker = FeatureTracker(fs, K)
    init_ms = tracker.init(cam.rgb(data), fs.project(inverse(wMc))).time_ms
    render, update, meas, exact = [], [], [], []
    for _ in range(frames):
        wMc = wMc @ pose([0.001, 0.0, 0.001], [0.0, 0.001, 0.002])
        place_camera(model, data, wMc)
        t0 = time.perf_counter()
        img = cam.rgb(data)
        render.append(1e3 * (time.perf_counter() - t0))
        res = tracker.update(img)
        if not res.ok:
            log.warning("%s: %s", name, res.message)
        update.append(res.time_ms)
        meas.append(res.s if res.ok else np.full(fs.size, np.nan))
        exact.append(fs.project(inverse(wMc)))
    err = extraction_error(fs, np.array(meas), np.array(exact), K)
    kind = next(k for k in err if k != "frames")
    return {
        "init_ms": init_ms,
        "update_ms": float(np.median(update)),
        "update_ms_min": float(np.min(update)),
        "render_ms": float(np.median(render)),
        "frames_ok": err["frames"],
        "error": err[kind],
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="FeatureTracker cv_threads to compare")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    model, data, cam = scene(ACCURACY_OBJECTS, 640, 480)
    report = {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(), "runs": {}}
    try:
        for n in args.threads:
            report["runs"][n] = {name: run_case(model, data, cam, name, args.frames, n) for name in ACCURACY_CASES}
    finally:
        cam.close()
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print(f"640x480, {args.frames} frames, {report['cores']} cores; times are medians (ms) of TrackResult.time_ms")
    for n, cases in report["runs"].items():
        print(f"\ncv2.setNumThreads({n})")
        for name, r in cases.items():
            figures = ", ".join(f"{p} {v['median']:.3g}/{v['max']:.3g} {v['unit']}" for p, v in r["error"].items())
            print(
                f"  {name:15s} update {r['update_ms']:6.2f} ms (min {r['update_ms_min']:5.2f}), "
                f"init {r['init_ms']:5.1f} ms, render {r['render_ms']:5.1f} ms; error median/max: {figures}"
            )


if __name__ == "__main__":
    main()
