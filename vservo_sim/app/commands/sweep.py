"""``vservo-sim sweep SCENARIO --grid/--samples ... [--backend local|ray] [--address ADDR] [--workers K]
[--out DIR] [--resume]``: the command line of a convergence-domain sweep (:func:`vservo_sim.sweep.run.sweep`
does the sweep), with a progress display.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["add_arguments", "cmd_sweep"]


def add_arguments(p) -> None:
    """The sweep subcommand's arguments (called by vservo_sim.app.cli)."""
    p.add_argument("scenario", help="a shipped scenario's name (vservo-sim list) or the path of a scenario file")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=SPEC",
                   help="NAME=a:b:n (n values from a to b) or NAME=v1,v2,...; repeated, the runs are the product")
    p.add_argument("--samples", action="append", default=[], metavar="NAME=SPEC",
                   help="NAME=a:b (uniform in [a, b]) or NAME=v1,v2,... (uniform among them), drawn --count "
                   "times, crossed with the grid")
    p.add_argument("--count", type=int, default=1000, metavar="N",
                   help="the number of draws of --samples (default %(default)s)")
    p.add_argument("--sample-seed", type=int, default=0, metavar="S",
                   help="the seed of the --samples draws (default %(default)s)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=JSON",
                   help="set a scenario key for every run (dotted: task.interaction=current; repeatable)")
    p.add_argument("--max-iter", type=int, metavar="N",
                   help="override task.stop.max_iterations (default: the scenario's)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="where the chunks run: local, a process pool, or ray, Ray tasks (pip install "
                   "'vservo-sim[ray]') (default %(default)s)")
    p.add_argument("--address", metavar="ADDR",
                   help="the Ray cluster's address (default: a local Ray instance of --workers CPUs)")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the Ray cluster at --address (default %(default)s)")
    p.add_argument("--workers", type=int, default=None, metavar="K",
                   help="processes (local) or CPUs (local Ray) (default, and at most: the CPUs this process may use)")
    p.add_argument("--chunk", type=int, default=500, metavar="RUNS",
                   help="runs per batched chunk (default %(default)s)")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default: out/sweep-SCENARIO)")
    p.add_argument("--resume", action="store_true", help="finish an interrupted sweep in --out (its missing chunks)")
    p.add_argument("--rendered", action="store_true",
                   help="each run alone on the scenario's robot, rendered (default: batched on the ideal camera)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def cmd_sweep(args) -> int:
    """The CLI handler: a rich progress display (runs done of the total, failures, rate, elapsed, ETA; started
    once the sweep's arguments are accepted), then the summary line.

    SIGINT and SIGTERM end the sweep alike (the workers with it), keeping the finished chunks: exit 130 / 143."""
    import sys

    from ...loop.interrupt import RunInterrupted, interruptible
    from ...scenario.scenario import parse_overrides
    from ...sweep.backends import available_cpus
    from ...sweep.run import sweep

    out = args.out or f"out/sweep-{Path(args.scenario).stem}"

    def note(line: str) -> None:
        print(f"vservo-sim sweep: {line}", file=sys.stderr)

    kwargs = dict(grid=args.grid, samples=args.samples, count=args.count, sample_seed=args.sample_seed,
                  overrides=parse_overrides(args.set), max_iterations=args.max_iter, out=out, backend=args.backend,
                  workers=available_cpus() if args.workers is None else args.workers, address=args.address,
                  connect_timeout=args.connect_timeout,
                  chunk=args.chunk, resume=args.resume, rendered=args.rendered, note=note,
                  figure_format=getattr(args, "format", "png"))
    with interruptible() as state:
        try:
            if args.quiet:
                summary = sweep(args.scenario, **kwargs)
            else:
                from ..progress import LazyProgress

                with LazyProgress("{task.fields[fail]} not converged") as prog:
                    bar = None

                    def show(done: int, fail: int, total: int) -> None:
                        nonlocal bar
                        if bar is None:  # the first chunk's count: the sweep's arguments were all accepted
                            bar = prog.add(f"sweep {Path(args.scenario).stem}", total, completed=done, fail=fail,
                                           unit="runs")  # a resumed sweep's kept runs are not this rate's
                        prog.update(bar, completed=done, total=total, fail=fail)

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
