"""Wall time of the rendered closed loop on the UR5, split render / extract / control / physics / record,
beside rendering alone of the same scene and camera, and the peak RSS.

Rendering alone is measured two ways. Paired (the target's): a random third of the frames the loop renders
(seeded) are rendered once more at once, timed apart (:class:`_PairedRender`). Those renders sample the
loop's own states at the loop's own moments, so that a neighbour's load on a shared machine, which moves a
render by 20 % within seconds, hits the loop and its baseline alike. The loop is timed over the other
periods only, which are the loop as a run makes it: a second render between the loop's render and its
extraction evicts the frame from the caches and slows the extraction, so the paired periods are printed
apart (pairs taken out) and left out of the target. After the run: the loop's states rendered back to back
(what earlier versions of this script compared with). The loop's figures are per period from the second
frame on; the start-up (the first frame: the GL context, the tracker's whole-image initialisation), the
run's summary and the recorder's close are printed apart, in milliseconds.

Each round runs the loop recorded and unrecorded, on fresh plants, alternately; medians over ``--rounds``
are shown, with recorded / unrecorded per round and each over its rendering alone, all from one invocation.

Run: ``.venv/bin/python benchmarks/bench_loop.py [--scenario cylinder] [--iterations 150] [--rounds 3]``
``[--view-every K] [--paired-fraction F] [--no-record] [--workers process thread inline] [--json]``

Targets (2-core machine, 640x480): total per period <= 1.25 x rendering alone, recorded and
unrecorded; >= 2x real time with a 30 Hz camera (<= 16.7 ms per period); peak RSS <= 600 MB.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vservo_sim.app.process import configure  # noqa: E402 - after sys.path names the repository

configure()  # as the vservo-sim command does: MUJOCO_GL=egl, OpenCV on one thread

from vservo_sim.loop import runner  # noqa: E402 - after configure(): MUJOCO_GL first
from vservo_sim.scenario.scenario import load_scenario  # noqa: E402 - after configure(): MUJOCO_GL first
from vservo_sim.sim.arm_plant import arm_plant  # noqa: E402 - after configure(): MUJOCO_GL first

CAMERA_HZ = 30.0


class _TimedRecorder:
    """Wraps a recorder (or nothing) and times what the runner calls on it: ``logs[k]`` the step ``k``'s
    ``log_step`` and ``log_robot``, ``hand_overs[i]`` the hand-over inside observation ``i`` (between the
    render and the extraction: its time is out of both)."""

    def __init__(self, inner) -> None:
        self.inner, self.logs, self.hand_overs = inner, [], []

    def log_step(self, **kw) -> None:
        t0 = time.perf_counter()
        if self.inner is not None:
            self.inner.log_step(**kw)
        self.logs.append(time.perf_counter() - t0)

    def log_robot(self, link_poses) -> None:
        t0 = time.perf_counter()
        if self.inner is not None:
            self.inner.log_robot(link_poses)
        self.logs[-1] += time.perf_counter() - t0

    def hand_over(self) -> None:
        t0 = time.perf_counter()
        if self.inner is not None:
            self.inner.hand_over()
        self.hand_overs.append(time.perf_counter() - t0)


def _make_recorder(sc, plant, rrd: Path, view_every: int | None = None, worker: str | None = None):
    """The runner's Rerun recorder (as ``vservo-sim run --rrd`` builds it), with ``view_every`` and
    ``worker`` if given."""
    from vservo_sim.record import Recorder

    kw = {} if view_every is None else {"view_every": view_every}
    kw |= {} if worker is None else {"worker": worker}
    return Recorder(
        rrd, scenario_name=sc.name, features=sc.features, targets=sc.targets, intrinsics=plant.intrinsics,
        believed_intrinsics=plant.believed_intrinsics, wMo=plant.wMo, **kw,
    )  # fmt: skip


class _PairedRender:
    """Wraps the world's ``render``: the first frame and a random ``fraction`` of the others (seeded) are
    rendered once more, at once and timed apart. Those second renders are rendering alone, of the loop's
    own states, sampled at the loop's own moments: a neighbour's load on a shared machine, which moves either
    figure by 20 % within seconds, then hits both alike. A paired frame's period is not the loop's: its
    extraction works on caches that the second render has just used. ``alone`` maps those frames to their
    second render's seconds; ``ends[i]`` is when observation ``i`` returned."""

    def __init__(self, plant, fraction: float, seed: int = 0) -> None:
        self.alone: dict[int, float] = {}
        self.ends: list[float] = []
        self.states: list[np.ndarray] = []
        self._rng = np.random.default_rng(seed)
        self._fraction = fraction
        self._frames = 0
        self._world = plant.world
        self._render = plant.world.render
        plant.world.render = self
        observe = plant.observe

        def observe_and_note(on_frame=None):
            obs = observe() if on_frame is None else observe(on_frame=on_frame)  # (an older plant takes none)
            self.ends.append(time.perf_counter())
            return obs

        plant.observe = observe_and_note

    def __call__(self):
        image = self._render()
        frame, self._frames = self._frames, self._frames + 1
        if frame == 0 or self._rng.random() < self._fraction:
            self.states.append(self._world.data.qpos.copy())
            t0 = time.perf_counter()
            self._render()
            self.alone[frame] = time.perf_counter() - t0
        return image


def _render_only(plant, states: list[np.ndarray], render) -> float:
    """Mean seconds of rendering the same scene and camera at the same states as the loop (the views differ
    along a run, and so does the render cost), back to back after the run, with nothing else running."""
    import mujoco

    world = plant.world
    total = 0.0
    for q in states:
        world.data.qpos[:] = q
        mujoco.mj_forward(world.model, world.data)
        t0 = time.perf_counter()
        render()
        total += time.perf_counter() - t0
    return total / max(len(states), 1)


def measure(
    sc, iterations: int, record: bool, view_every: int | None, worker: str | None = None, fraction: float = 1 / 3
) -> dict:
    """One rendered run on a fresh plant (recorded or not), with rendering alone timed beside a random
    ``fraction`` of its frames (:class:`_PairedRender`), then the render-only time of those states after the run.
    The recorder is built before the clock starts (a recording process starts then).

    Period ``i`` runs from the end of observation ``i - 1`` to the end of observation ``i``: the previous
    twist's control, physics and recording, then an observation (render, hand-over, extraction). ``total`` is
    the mean over the periods 2..N whose frame was not paired; ``paired_total`` the same over the paired ones,
    their second render taken out. The parts are means over the same periods as ``total``. The one-off costs
    are apart: ``startup`` (the first observation), ``finish`` (the run's summary, after the last observation)
    and ``close`` (the recorder's drain and footer)."""
    plant = arm_plant(sc)
    paired = _PairedRender(plant, fraction)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            rrd = Path(tmp) / "bench.rrd"
            inner = _make_recorder(sc, plant, rrd, view_every, worker) if record else None
            rec = _TimedRecorder(inner)
            t0 = time.perf_counter()
            # unrecorded: no recorder at all (the runner then reads no link poses for it)
            res = runner.run(sc, plant=plant, max_iterations=iterations, recorder=rec if record else None)
            t_run = time.perf_counter()
            if inner is not None:
                inner.close()
            t_end = time.perf_counter()
        ends, alone, tm = np.array(paired.ends), paired.alone, plant.timings
        frames = len(ends)
        loop = [i for i in range(1, frames) if i not in alone]
        pairs = [i for i in range(1, frames) if i in alone]
        if not loop or not pairs:
            raise SystemExit(f"{frames} frames leave no unpaired or no paired period: raise --iterations")
        period = np.diff(ends)  # period[i - 1] is period i
        handed = rec.hand_overs if record else [0.0] * frames
        logged = rec.logs if record else [0.0] * frames
        parts = {
            "render": [tm["render"][i] for i in loop],
            "extract": [tm["extract"][i] for i in loop],
            "control": [tm["control"][i - 1] for i in loop],
            "physics": [tm["physics"][i - 1] for i in loop],
            "record": [logged[i - 1] + handed[i] for i in loop],
        }
        parts = {k: float(np.mean(v)) * 1e3 for k, v in parts.items()}
        total = float(np.mean(period[np.array(loop) - 1])) * 1e3
        parts["other"] = total - sum(parts.values())
        paired_total = float(np.mean([period[i - 1] - alone[i] for i in pairs])) * 1e3
        render_alone = float(np.mean([alone[i] for i in pairs])) * 1e3
        alone_all = sum(alone.values())
        return {
            "status": res.status, "n": frames, "total": total, "parts": parts, "paired_total": paired_total,
            "periods": len(loop), "pairs": len(pairs), "render_alone": render_alone,
            "render_only": _render_only(plant, paired.states[1:], paired._render) * 1e3,
            "startup": (ends[0] - t0 - alone[0]) * 1e3, "finish": (t_run - ends[-1]) * 1e3,
            "close": (t_end - t_run) * 1e3, "wall": (t_end - t0 - alone_all) * 1e3,
            "extraction_error": res.summary["plant"].get("extraction_error", {}),
        }  # fmt: skip
    finally:
        plant.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="cylinder")
    ap.add_argument("--iterations", type=int, default=150)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--rounds", type=int, default=3, help="alternated rounds of each mode (medians shown)")
    ap.add_argument("--view-every", type=int, default=None, help="the recorder's view_every (its default if unset)")
    ap.add_argument(
        "--paired-fraction", type=float, default=1 / 3,
        help="the fraction of frames rendered a second time, as rendering alone (their periods are left out)",
    )  # fmt: skip
    ap.add_argument("--no-record", action="store_true", help="only the unrecorded loop")
    ap.add_argument(
        "--workers", nargs="+", default=["process"], choices=["process", "thread", "inline"],
        help="the recorder's worker(s) to time, each as a recorded mode (default: process, the runner's)",
    )  # fmt: skip
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    if not 0.0 < args.paired_fraction < 1.0:
        ap.error(f"--paired-fraction must be between 0 and 1, got {args.paired_fraction}")

    sc = load_scenario(
        args.scenario, overrides={"robot": "ur5", "camera.width": args.width, "camera.height": args.height}
    )
    recorded = {"recorded" if w == "process" else f"recorded-{w}": w for w in args.workers}
    modes = ("unrecorded",) if args.no_record else (*recorded, "unrecorded")
    runs: dict[str, list[dict]] = {m: [] for m in modes}
    for _ in range(args.rounds):  # alternated: a neighbour's load on a shared machine hits both modes alike
        for m in modes:
            runs[m].append(
                measure(sc, args.iterations, m in recorded, args.view_every, recorded.get(m), args.paired_fraction)
            )
    keys = ("total", "paired_total", "render_alone", "render_only", "startup", "finish", "close", "wall")
    med = {m: {k: float(np.median([r[k] for r in rs])) for k in keys} for m, rs in runs.items()}
    for m, rs in runs.items():
        med[m]["parts"] = {k: float(np.median([r["parts"][k] for r in rs])) for k in rs[0]["parts"]}

    def per_run(m: str, key: str, total: str = "total") -> float:
        """The median over rounds of each run's ``total`` (or ``paired_total``) over its own rendering
        (``render_alone``: the paired frames' second renders; ``render_only``: after the run)."""
        return float(np.median([r[total] / r[key] for r in runs[m]]))

    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    period_ms = 1e3 / CAMERA_HZ
    first = runs[modes[0]][0]
    out = {
        "scenario": args.scenario,
        "status": first["status"],
        "iterations": first["n"],
        "image": [args.width, args.height],
        "rounds": args.rounds,
        "view_every": args.view_every,
        "ms_per_iteration": {m: {"total": v["total"], **v["parts"]} for m, v in med.items()},
        "render_alone_ms": {m: v["render_alone"] for m, v in med.items()},
        "render_only_after_ms": {m: v["render_only"] for m, v in med.items()},
        "once_ms": {m: {k: v[k] for k in ("startup", "finish", "close", "wall")} for m, v in med.items()},
        "total_over_render_alone": {m: per_run(m, "render_alone") for m in runs},
        "total_over_render_only_after": {m: per_run(m, "render_only") for m in runs},
        # the paired periods, their second render taken out: the extraction on a frame evicted from the caches
        "paired_periods_over_render_alone": {m: per_run(m, "render_alone", "paired_total") for m in runs},
        "periods": {m: [int(np.median([r[k] for r in rs])) for k in ("periods", "pairs")] for m, rs in runs.items()},
        # per round (the two runs of a round are neighbours in time), then the median over rounds
        "recorded_over_unrecorded": {
            m: float(np.median([r["total"] / u["total"] for r, u in zip(runs[m], runs["unrecorded"])]))
            for m in recorded
            if m in runs and "unrecorded" in runs
        },
        "real_time_factor_30hz": {m: period_ms / v["total"] for m, v in med.items()},
        "peak_rss_mb": rss_mb,
        "extraction_error": first["extraction_error"],
        "targets": {"total_over_render_alone": 1.25, "real_time_factor_30hz": 2.0, "peak_rss_mb": 600},
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"rendered closed loop, {args.scenario}, {args.width}x{args.height}, {first['n']} frames "
        f"({first['status']}), median of {args.rounds} alternated rounds; per period from the second frame on, "
        f"{first['periods']} periods timed, {first['pairs']} paired (rendering alone; left out)"
    )
    names = list(next(iter(med.values()))["parts"])
    print(f"  {'ms per period':<26s}" + "".join(f"{m:>12s}" for m in med))
    rows = [("total", "total"), *((k, k) for k in names), ("render alone (paired)", "render_alone"),
            ("render-only (after)", "render_only"), ("paired periods, less pair", "paired_total")]  # fmt: skip
    for label, k in rows:
        vals = [v["parts"][k] if k in v["parts"] else v[k] for v in med.values()]
        print(f"  {label:<26s}" + "".join(f"{x:12.2f}" for x in vals))
    print(f"  {'ms once':<26s}" + "".join(f"{m:>12s}" for m in med))
    for label, k in [("start-up (first frame)", "startup"), ("finish (summary)", "finish"),
                     ("close (recorder)", "close"), ("whole run, less paired", "wall")]:  # fmt: skip
        print(f"  {label:<26s}" + "".join(f"{v[k]:12.1f}" for v in med.values()))
    for m in runs:
        print(
            f"  {m} total / render alone: {out['total_over_render_alone'][m]:.3f} (target <= 1.25); "
            f"/ render-only after the run: {out['total_over_render_only_after'][m]:.3f}; "
            f"paired periods / render alone: {out['paired_periods_over_render_alone'][m]:.3f}"
        )
    for m, v in out["recorded_over_unrecorded"].items():
        print(f"  {m} / unrecorded total, per round: {v:.3f} (median of rounds)")
    for m, v in out["real_time_factor_30hz"].items():
        print(f"  {m} real-time factor at {CAMERA_HZ:g} Hz: {v:.2f} (target >= 2)")
    print(f"  peak RSS: {rss_mb:.0f} MB (target <= 600)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
