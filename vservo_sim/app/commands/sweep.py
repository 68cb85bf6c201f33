"""``vservo-sim sweep SCENARIO --grid/--samples ... [--backend local|ray] [--address ADDR] [--workers K]
[--out DIR] [--resume]``: the command line of a convergence-domain sweep (:func:`vservo_sim.sweep.run.sweep`
does the sweep), with a progress display.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from ...errors import InputError

__all__ = ["add_arguments", "cmd_sweep"]


def add_arguments(p) -> None:
    """The sweep subcommand's arguments (called by vservo_sim.app.cli)."""
    p.add_argument("scenario")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=SPEC", help="a:b:n or v1,v2,... (product)")
    p.add_argument("--samples", action="append", default=[], metavar="NAME=SPEC", help="a:b or v1,v2,... (random)")
    p.add_argument("--count", type=int, default=1000, help="number of samples for --samples (default 1000)")
    p.add_argument("--sample-seed", type=int, default=0)
    p.add_argument("--set", action="append", default=[], metavar="KEY=JSON", help="scenario override (dotted key)")
    p.add_argument("--max-iter", type=int, metavar="N", help="override task.stop.max_iterations")
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--address", help="Ray cluster address (default: a local Ray instance)")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the Ray cluster at --address (default 10)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes (local) or CPUs (local Ray); default and at most: the CPUs this process may use")
    p.add_argument("--chunk", type=int, default=500, help="runs per batched chunk (default 500)")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default out/sweep-SCENARIO)")
    p.add_argument("--resume", action="store_true", help="finish an interrupted sweep in --out")
    p.add_argument("--rendered", action="store_true", help="each run alone on the scenario's robot (rendered)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _overrides(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, val = item.partition("=")
        if not sep:
            raise InputError(f"--set: expected KEY=JSON, got {item!r}")
        try:
            out[key.strip()] = json.loads(val)
        except json.JSONDecodeError:
            out[key.strip()] = val
    return out


def cmd_sweep(args) -> int:
    """The CLI handler: a rich progress display (runs done, failures, rate), then the summary line.

    SIGINT and SIGTERM end the sweep alike (the workers with it), keeping the finished chunks: exit 130 / 143."""
    import sys

    from ...loop.interrupt import RunInterrupted, interruptible
    from ...sweep.backends import available_cpus
    from ...sweep.run import sweep

    out = args.out or f"out/sweep-{Path(args.scenario).stem}"

    def note(line: str) -> None:
        print(f"vservo-sim sweep: {line}", file=sys.stderr)

    kwargs = dict(grid=args.grid, samples=args.samples, count=args.count, sample_seed=args.sample_seed,
                  overrides=_overrides(args.set), max_iterations=args.max_iter, out=out, backend=args.backend,
                  workers=available_cpus() if args.workers is None else args.workers, address=args.address,
                  connect_timeout=args.connect_timeout,
                  chunk=args.chunk, resume=args.resume, rendered=args.rendered, note=note)
    with interruptible() as state:
        try:
            if args.quiet:
                summary = sweep(args.scenario, **kwargs)
            else:
                from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

                t0 = time.perf_counter()
                with Progress(
                    TextColumn("[bold]sweep {task.description}"), BarColumn(),
                    TextColumn("{task.completed}/{task.total} runs, {task.fields[fail]} not converged,"
                               " {task.fields[rate]}"),
                    TimeElapsedColumn(),
                ) as prog:
                    bar = prog.add_task(Path(args.scenario).stem, total=None, fail=0, rate="")

                    def show(done: int, fail: int, total: int) -> None:
                        rate = done / max(time.perf_counter() - t0, 1e-9)
                        prog.update(bar, completed=done, total=total, fail=fail, rate=f"{rate:,.0f} runs/s")

                    summary = sweep(args.scenario, progress=show, **kwargs)
        except (KeyboardInterrupt, RunInterrupted) as exc:
            state.shield()
            name = getattr(exc, "signal_name", "SIGINT")
            print(f"vservo-sim sweep: {name}: interrupted; the finished chunks are kept in {out}: --resume finishes "
                  "the sweep", file=sys.stderr)
            return state.exit_status or 130
    if not args.quiet:
        counts = ", ".join(f"{k} {v}" for k, v in summary["status_counts"].items())
        print(f"{summary['runs']} runs ({counts}) in {summary['wall_time_s']:.1f} s -> {out}")
        if summary.get("reached_desired_pose_fraction") is not None:  # ground truth: the pose verdict
            print(f"reached the desired pose: {100 * summary['reached_desired_pose_fraction']:.1f} % of the runs; "
                  f"{summary['converged_elsewhere']} converged in the image at another pose")
    return 0
