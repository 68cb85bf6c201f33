"""Cost of recording a run to Rerun.

Default: one ideal cylinder run (``vservo-sim run cylinder --ideal --rrd``: the free camera, exact features,
no image) of ``--iterations`` (30,000) iterations with the recorder, and the same run without it. Printed:
the cost per step over iterations 1..W and over N-W+1..N (W = ``--window``, 1,000), as wall time and as the
process's CPU time (a worker thread's and Rerun's threads included; the recording process's CPU, the default
worker's, is printed apart), and their ratio
(last / first: 1.0 means the recorder's cost per step does not grow with the run; target <= 1.2), beside the
ideal step's cost without recording over the same windows. Then the close time and the file size. Each
run is repeated ``--repeat`` times (3), alternating with and without recording; the run with the median
ratio is shown, with all ratios (a neighbour's load on a shared machine moves one window by 20 %).

Before the camera path was bounded in time (the writer turned the whole path, a growing list, into an array
every step), the same runs took 1.6 s / 4.5 s / 14.2 s for 1,000 / 5,000 / 10,000 iterations here, and the
issue measured about 600 s for 30,000.

``--synthetic`` adds the older microbenchmark, with and without a 640x480 image: what the control loop pays
per step (caller side: ``log_step`` + ``log_robot``), the drain at ``close``, the total and the file size
per 100 frames, in three cases per image setting:

- ``inline``: ``Recorder(..., worker="inline")``: drawing, JPEG and writing inside ``log_step``;
- ``thread``: ``worker="thread"``: ``log_step`` copies into a batch, a worker thread does the rest;
- ``process``: the default (``worker="process"``): the batch goes to the recording's own process;
- ``loop``: each of them inside a loop whose other work is a MuJoCo render, timed against the same loop
  without recording.

The synthetic image changes every frame (a moving disc and line on a shaded background, plus mild sensor
noise), so neither JPEG nor the file's LZ4 compression sees repeated frames. Each step also logs the
runner's robot content: six joint velocities, cond(J) and seven link poses.

Run: ``.venv/bin/python benchmarks/bench_record.py [--iterations N] [--window W] [--repeat R]``
``[--synthetic [--steps N]]``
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
from vservo_sim.loop import runner
from vservo_sim.pinhole.intrinsics import Intrinsics
from vservo_sim.record import Recorder
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.scenario.task import make_task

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
    """Log ``steps`` steps (``mode``: none, or the recorder's worker: inline, thread, process), each after
    ``image_at(i)`` (a render or a prepared frame, or None). Times in ms per step, but ``close`` in ms."""
    pts = [Point(p) for p in ([-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0])]
    fs = FeatureSet(pts)
    fs.set_desired_pose(pose([0, 0, 0.5]))
    path = out / f"bench_{mode}.rrd"
    rec = None
    if mode != "none":
        rec = Recorder(
            path, scenario_name="bench", features=fs, targets=pts, intrinsics=K, wMo=np.eye(4),
            worker=mode,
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


def long_run(iterations: int, window: int, rrd: Path | None) -> dict:
    """One ideal cylinder run of ``iterations`` iterations, recorded to ``rrd`` (or not, when None): wall and
    CPU seconds per step over the first and the last ``window`` iterations, the close time and the file size."""
    sc = load_scenario("cylinder", {"task.stop.at_convergence": False})
    plant, task = make_plant(sc, ideal=True), make_task(sc)
    rec = None
    child0 = _children_cpu()
    if rrd is not None:
        rec = Recorder(
            rrd, scenario_name=sc.name, features=sc.features, targets=sc.targets,
            intrinsics=getattr(plant, "intrinsics", None), wMo=plant.wMo,
        )  # fmt: skip
    marks = {0, window, iterations - window, iterations}
    stamps: dict[int, tuple[float, float]] = {}

    def progress(it: int, _en: float) -> None:  # called every 25 iterations, after iteration it
        if it in marks:
            stamps[it] = (time.perf_counter(), time.process_time())

    # iteration `iterations` must run (not be the last observation) for its progress call to come
    runner.run(sc, plant=plant, task=task, max_iterations=iterations + 1, recorder=rec, progress=progress)
    c0 = time.perf_counter()
    if rec is not None:
        rec.close()
    close = time.perf_counter() - c0
    child = (_children_cpu() - child0) / (iterations + 1)  # the recording process, reaped by close
    child = (_children_cpu() - child0) / (iterations + 1)  # the recording process, reaped by close

    def per_step(a: int, b: int) -> tuple[float, float]:
        (w0, c0), (w1, c1) = stamps[a], stamps[b]
        return (w1 - w0) / (b - a), (c1 - c0) / (b - a)

    return {
        "first": per_step(0, window),
        "last": per_step(iterations - window, iterations),
        "close": close,
        "MB": rrd.stat().st_size / 1e6 if rrd is not None else float("nan"),
        "child_cpu": child,
    }


def _children_cpu() -> float:
    """CPU seconds of this process's reaped children (a recording process once closed)."""
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _median_ratio(runs: list[dict]) -> dict:
    """The run whose wall-time ratio (last / first window) is the median of ``runs``."""
    return sorted(runs, key=lambda r: r["last"][0] / r["first"][0])[len(runs) // 2]


def print_long_run(iterations: int, window: int, repeat: int, d: Path) -> None:
    if window % 25 or iterations % 25 or not 0 < window <= iterations // 2:
        raise SystemExit("--window and --iterations: multiples of 25, with window <= iterations / 2")
    plains, recordeds = [], []
    for _ in range(repeat):  # alternated, so that a neighbour's load hits both alike
        plains.append(long_run(iterations, window, None))
        recordeds.append(long_run(iterations, window, d / "cylinder.rrd"))
    plain, recorded = _median_ratio(plains), _median_ratio(recordeds)
    a, b = f"1-{window:,}", f"{iterations - window + 1:,}-{iterations:,}"
    print(f"ideal cylinder run, {iterations:,} iterations: us per step over iterations {a} and {b}")
    all_ratios = ", ".join(f"{r['last'][0] / r['first'][0]:.2f}" for r in recordeds)
    print(f"(median of {repeat} runs by wall-time ratio; the recorded runs' ratios: {all_ratios})")
    cols = (f"wall {a}", f"wall {b}", "ratio", f"CPU {a}", f"CPU {b}", "ratio")
    print(f"{'':20s}" + "".join(f"{c:>19s}" if c != "ratio" else f"{c:>7s}" for c in cols))
    for label, r in (("without recording", plain), ("with --rrd", recorded)):
        (w0, c0), (w1, c1) = r["first"], r["last"]
        figures = (w0 * 1e6, w1 * 1e6, w1 / w0, c0 * 1e6, c1 * 1e6, c1 / c0)
        print(f"{label:20s}" + "".join(f"{x:7.2f}" if k in (2, 5) else f"{x:19.1f}" for k, x in enumerate(figures)))
    (w0, c0), (w1, c1) = recorded["first"], recorded["last"]
    (p0, q0), (p1, q1) = plain["first"], plain["last"]
    print(
        f"recording's own cost per step (with - without): wall {(w0 - p0) * 1e6:.1f} -> {(w1 - p1) * 1e6:.1f} us, "
        f"CPU {(c0 - q0) * 1e6:.1f} -> {(c1 - q1) * 1e6:.1f} us; close {recorded['close'] * 1e3:.0f} ms; "
        f"file {recorded['MB']:.1f} MB"
    )
    print(f"the recording process's own CPU (outside the run's process): {recorded['child_cpu'] * 1e6:.1f} us per step")


def _median(results: list[dict]) -> dict:
    return sorted(results, key=lambda r: r["total"])[len(results) // 2]


def _row(label: str, r: dict, extra: str = "") -> str:
    return (
        f"{label:40s} {r['caller']:7.3f} {r['p95']:7.3f} {r['close']:7.1f} {r['total']:7.3f} {r['MB/100']:7.3f}{extra}"
    )


def print_synthetic(steps: int, rounds: int, d: Path) -> None:
    rng = np.random.default_rng(0)
    frames = [synthetic_image(i, rng, K) for i in range(steps)]
    print(f"{steps} steps, 4 points, 6 qdot + cond(J) + {len(LINKS)} link poses per step, 640x480")
    print(f"{'case':40s} {'caller':>7s} {'p95':>7s} {'close':>7s} {'total':>7s} {'MB/100':>7s}")
    for label, at in (("no image", lambda i: None), ("JPEG q85", lambda i: frames[i])):
        for mode in ("inline", "thread", "process"):
            print(_row(f"recording only, {label}, {mode}", run(steps, d, mode, at)))
    render = Render()
    try:
        for label, keep in (("no image", False), ("JPEG q85", True)):
            results: dict[str, list[dict]] = {m: [] for m in ("none", "inline", "thread", "process")}
            for _ in range(rounds):  # alternated: a neighbour's load hits every mode alike
                for mode, rs in results.items():
                    rs.append(run(steps, d, mode, render.source(keep)))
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=30_000, help="length of the ideal cylinder run")
    ap.add_argument("--window", type=int, default=1_000, help="iterations averaged at the start and at the end")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each kind (the median ratio is shown)")
    ap.add_argument("--synthetic", action="store_true", help="also run the synthetic per-step microbenchmark")
    ap.add_argument("--steps", type=int, default=300, help="steps of the synthetic cases")
    ap.add_argument("--rounds", type=int, default=3, help="alternated rounds of the rendered loop (median kept)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        print_long_run(args.iterations, args.window, args.repeat, Path(d))
        if args.synthetic:
            print()
            print_synthetic(args.steps, args.rounds, Path(d))


if __name__ == "__main__":
    main()
