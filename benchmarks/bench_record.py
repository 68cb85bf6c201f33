"""Cost of recording a run to Rerun, with and without a 640x480 image: what the control loop pays per step
(caller side: ``log_step`` + ``log_robot``), the drain at ``close``, the total, and the file size per 100 frames.

Three cases per image setting:

- ``inline``: ``Recorder(..., background=False)``: drawing, JPEG and writing inside ``log_step``;
- ``background``: the default: ``log_step`` copies into a queue and a worker thread does the rest;
- ``loop``: ``background`` inside a loop whose other work is a stand-in for the render (a GIL-releasing
  OpenCV filter on both cores, about ``--render-ms`` long), timed against the same loop without recording:
  the worker then competes with the "render" for the two cores, as it does in the real loop.

The image is a synthetic scene that changes every frame (a moving disc and line on a shaded background,
plus mild sensor noise), so neither JPEG nor the file's LZ4 compression sees repeated frames. Each step also
logs the runner's robot content: six joint velocities, cond(J) and seven link poses.

Before this version (commit 5efa26e, everything inline with one ``rr.log`` per scalar), on the 2-core
development machine: 1.93 ms/step without an image, 2.83 ms/step with one (300 steps, 4 points, no robot).

Run: ``.venv/bin/python benchmarks/bench_record.py [--steps N] [--render-ms MS]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from vservo_sim.features import FeatureSet, Point
from vservo_sim.geometry import inverse, pose
from vservo_sim.intrinsics import Intrinsics
from vservo_sim.record import Recorder

K = Intrinsics.from_fovy(60.0, 640, 480)
LINKS = ("base", "shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "camera")


def synthetic_image(i: int, rng: np.random.Generator, K: Intrinsics) -> np.ndarray:
    """A rendered-looking RGB frame that differs from the previous one."""
    yy, xx = np.mgrid[0 : K.height, 0 : K.width]
    img = np.stack([60 + xx * 0.2, 80 + yy * 0.2, np.full_like(xx, 120.0)], axis=-1)
    img = np.ascontiguousarray(img.astype(np.uint8))
    cv2.circle(img, (200 + i % 200, 240 - i % 100), 70, (240, 240, 240), -1, cv2.LINE_AA)
    cv2.line(img, (0, 100 + i % 200), (K.width, 300 - i % 200), (20, 20, 20), 9, cv2.LINE_AA)
    noise = rng.normal(0.0, 2.0, img.shape)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


SCENE = """<mujoco><visual><global offwidth="640" offheight="480"/><quality shadowsize="0"/></visual>
<worldbody><light pos="0 0 3" dir="0 0 -1"/><geom type="plane" size="2 2 0.1" rgba=".8 .8 .8 1"/>
<geom type="cylinder" size="0.05 0.4" pos="0 0 0.5" euler="90 0 0" rgba="0.2 0.2 0.9 1"/>
<geom type="sphere" size="0.1" pos="0.3 0.2 0.3" rgba="0.9 0.2 0.2 1"/>
<camera name="cam" pos="0 -1.2 0.8" xyaxes="1 0 0 0 0.5 1"/></worldbody></mujoco>"""


class Render:
    """MuJoCo's offscreen render of a small scene at 640x480 (EGL, on the CPU): the loop's dominant cost."""

    def __init__(self) -> None:
        os.environ.setdefault("MUJOCO_GL", "egl")
        import mujoco

        self.mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_string(SCENE)
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, K.height, K.width)

    def __call__(self, i: int) -> np.ndarray:
        self.data.qpos[:] = 0.0
        self.model.cam_pos[0, 0] = 0.002 * (i % 100)  # the camera moves: every frame differs
        self.mujoco.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, camera="cam")
        return self.renderer.render()

    def source(self, keep: bool) -> Callable[[int], np.ndarray | None]:
        """Render frame i each step, and hand it to the recorder when ``keep``."""
        return self if keep else lambda i: (self(i), None)[1]

    def close(self) -> None:
        self.renderer.close()


def run(steps: int, out: Path, mode: str, image_at: Callable[[int], np.ndarray | None]) -> dict:
    """Log ``steps`` steps (``mode``: none, inline or background), each after ``image_at(i)`` (a render or a
    prepared frame, or None). Times in ms per step, but ``close`` in ms."""
    pts = [Point(p) for p in ([-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0])]
    fs = FeatureSet(pts)
    fs.set_desired_pose(pose([0, 0, 0.5]))
    path = out / f"bench_{mode}.rrd"
    rec = None
    if mode != "none":
        rec = Recorder(
            path, scenario_name="bench", features=fs, targets=pts, intrinsics=K, wMo=np.eye(4),
            background=mode == "background",
        )  # fmt: skip
    caller = np.zeros(steps)
    t0 = time.perf_counter()
    for i in range(steps):
        image = image_at(i)
        cMo = pose([0.05, 0.02, 1.0 - 0.5 * i / steps], [0.1, 0.0, 0.2])
        s = fs.project(cMo)
        e = fs.error(s)
        links = {name: pose([0.1 * k, 0.0, 0.05 * k + 0.001 * i]) for k, name in enumerate(LINKS)}
        scalars = {f"qdot/{j}": 0.01 * j * i for j in range(6)} | {"cond_J": 3.0 + 0.01 * i}
        if rec is None:
            continue
        c0 = time.perf_counter()
        rec.log_step(
            iteration=i, t=0.04 * i, s=s, s_d=fs.s_d, error=e, error_norm=float(np.linalg.norm(e)),
            T_S=np.full(6, 0.01), wMc=inverse(cMo), image=image, scalars=scalars,
        )  # fmt: skip
        rec.log_robot(links)
        caller[i] = time.perf_counter() - c0
    loop = time.perf_counter() - t0
    c0 = time.perf_counter()
    if rec is not None:
        rec.close()
    close = time.perf_counter() - c0
    return {
        "caller": caller.mean() * 1e3,
        "p95": np.percentile(caller, 95) * 1e3,
        "close": close * 1e3,
        "total": (loop + close) * 1e3 / steps,
        "MB/100": path.stat().st_size / 1e6 * 100 / steps if rec is not None else float("nan"),
    }


def _median(results: list[dict]) -> dict:
    return sorted(results, key=lambda r: r["total"])[len(results) // 2]


def _row(label: str, r: dict, extra: str = "") -> str:
    return (
        f"{label:40s} {r['caller']:7.3f} {r['p95']:7.3f} {r['close']:7.1f} {r['total']:7.3f} {r['MB/100']:7.3f}{extra}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=3, help="alternated rounds of the rendered loop (median kept)")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    frames = [synthetic_image(i, rng, K) for i in range(args.steps)]
    print(f"{args.steps} steps, 4 points, 6 qdot + cond(J) + {len(LINKS)} link poses per step, 640x480")
    print(f"{'case':40s} {'caller':>7s} {'p95':>7s} {'close':>7s} {'total':>7s} {'MB/100':>7s}")
    with tempfile.TemporaryDirectory() as d:
        for label, at in (("no image", lambda i: None), ("JPEG q85", lambda i: frames[i])):
            for mode in ("inline", "background"):
                print(_row(f"recording only, {label}, {mode}", run(args.steps, Path(d), mode, at)))
        render = Render()
        try:
            for label, keep in (("no image", False), ("JPEG q85", True)):
                results: dict[str, list[dict]] = {m: [] for m in ("none", "inline", "background")}
                for _ in range(args.rounds):  # alternated: a neighbour's load hits every mode alike
                    for mode, rs in results.items():
                        rs.append(run(args.steps, Path(d), mode, render.source(keep)))
                base = _median(results["none"])["total"]
                for mode, rs in results.items():
                    r = _median(rs)
                    print(_row(f"render loop, {label}, {mode}", r, f"  x{r['total'] / base:.3f} of the loop alone"))
        finally:
            render.close()
    print(
        "ms per step: caller = log_step + log_robot (mean, 95th percentile); close = the drain at close (ms);"
        " total = (loop + close) / steps; MB/100 = file size per 100 frames"
    )


if __name__ == "__main__":
    main()
