"""``vservo-sim sweep SCENARIO --grid/--samples ... [--backend local|ray] [--address ADDR] [--workers K]
[--out DIR] [--resume]``: a convergence-domain sweep (batched ideal runs), see :mod:`vservo_sim.sweep`.

The runs are cut into chunks of ``--chunk`` runs; each chunk is one batched loop, run on the backend; each
finished chunk is written at once to ``DIR/parts``. Ctrl-C keeps the parts written; ``--resume`` runs the
chunks still missing (the sweep's settings must be the same: they are kept in ``DIR/sweep.json``).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["add_arguments", "cmd_sweep", "sweep"]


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
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="processes (local) or CPUs (local Ray)")
    p.add_argument("--chunk", type=int, default=500, help="runs per batched chunk (default 500)")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default out/sweep-SCENARIO)")
    p.add_argument("--resume", action="store_true", help="finish an interrupted sweep in --out")
    p.add_argument("--rendered", action="store_true", help="each run alone on the scenario's robot (rendered)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def sweep(
    scenario: str,
    *,
    grid: list[str] = (),
    samples: list[str] = (),
    count: int = 1000,
    sample_seed: int = 0,
    overrides: dict[str, Any] | None = None,
    max_iterations: int | None = None,
    out: str | Path,
    backend: str = "local",
    workers: int = 1,
    address: str | None = None,
    chunk: int = 500,
    resume: bool = False,
    rendered: bool = False,
    progress: Callable[[int, int, int], None] | None = None,
) -> dict[str, Any]:
    """Run a sweep into ``out``; returns its summary. ``progress(runs_done, failures, runs_total)`` per chunk.

    ``rendered``: each run alone on the scenario's own plant (one run per chunk and task) instead of batched
    ideal runs; the summary's ``runs_per_s`` is then the rendered throughput.

    Raises:
        SweepError: a bad sweep (or a ``--resume`` whose settings differ from the folder's).
    """
    from ..app.outputs import check_out_dir
    from ..scenario.scenario import load_scenario
    from . import output
    from .backends import run_local, run_ray
    from .chunk import run_chunk, run_rendered
    from .spec import SweepError, parse_spec

    overrides = dict(overrides or {})
    sc = load_scenario(scenario, overrides)  # fails early, naming the scenario's problem
    spec = parse_spec(list(grid), list(samples), count, sample_seed)
    if chunk < 1:
        raise SweepError(f"--chunk: expected a positive number of runs, got {chunk}")
    if rendered:
        chunk = 1
    out = Path(out)
    settings = {"scenario": str(scenario), "overrides": overrides, "grid": list(grid), "samples": list(samples),
                "count": count, "sample_seed": sample_seed, "max_iterations": max_iterations, "chunk": chunk,
                "runs": spec.size, "rendered": rendered}
    meta = out / "sweep.json"
    if resume:
        if not meta.is_file():
            raise SweepError(f"--resume: {out} holds no sweep (no sweep.json)")
        old = json.loads(meta.read_text())
        if old != settings:
            diff = sorted(k for k in settings if old.get(k) != settings[k])
            raise SweepError(f"--resume: the sweep in {out} was made with other settings ({', '.join(diff)})")
        done = output.done_chunks(out)
    else:
        if (out / "parts").exists() and any((out / "parts").iterdir()):
            raise SweepError(f"{out} already holds a sweep: use --resume to finish it, or another --out")
        check_out_dir(out, "--out")
        meta.write_text(json.dumps(settings, indent=2) + "\n")
        done = set()
    names = list(spec.params)
    chunks = []
    for cid, lo in enumerate(range(0, spec.size, chunk)):
        if cid in done:
            continue
        ids = list(range(lo, min(lo + chunk, spec.size)))
        params = {k: spec.params[k][lo : ids[-1] + 1] for k in names}
        chunks.append((cid, (str(scenario), overrides, ids, params, max_iterations)))
    n_done = spec.size - sum(len(c[1][2]) for c in chunks)
    failures = 0
    if done:
        failures = sum(s != "converged" for s in output.read_table(out).column("status").to_pylist())
    if progress is not None:
        progress(n_done, failures, spec.size)
    t0 = time.perf_counter()
    ran = 0
    fn = run_rendered if rendered else run_chunk
    stream = run_local(chunks, workers, fn) if backend == "local" else run_ray(chunks, workers, address, fn)
    for cid, cols in stream:
        output.write_part(out, cid, cols)
        n_done += len(cols["run"])
        ran += len(cols["run"])
        failures += sum(s != "converged" for s in cols["status"])
        if progress is not None:
            progress(n_done, failures, spec.size)
    wall = time.perf_counter() - t0
    table = output.read_table(out)
    output.write_table(out, table)
    info = {"scenario": sc.name, "backend": backend, "workers": workers, "rendered": rendered,
            "grid": list(grid), "samples": list(samples),
            "wall_time_s": wall, "runs_per_s": ran / wall if wall > 0 else None}
    summary = output.write_summary(out, table, info)
    output.plot_domain(out, table, names, f"{sc.name}: convergence domain ({spec.size} runs)")
    return summary


def _overrides(items: list[str]) -> dict[str, Any]:
    from ..errors import InputError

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
    """The CLI handler: a rich progress display (runs done, failures, rate), then the summary line."""
    out = args.out or f"out/sweep-{Path(args.scenario).stem}"
    kwargs = dict(grid=args.grid, samples=args.samples, count=args.count, sample_seed=args.sample_seed,
                  overrides=_overrides(args.set), max_iterations=args.max_iter, out=out, backend=args.backend,
                  workers=args.workers, address=args.address, chunk=args.chunk, resume=args.resume,
                  rendered=args.rendered)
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
    except KeyboardInterrupt:
        print(f"vservo-sim sweep: interrupted; the finished chunks are kept in {out}: --resume finishes the sweep")
        return 130
    if not args.quiet:
        counts = ", ".join(f"{k} {v}" for k, v in summary["status_counts"].items())
        print(f"{summary['runs']} runs ({counts}) in {summary['wall_time_s']:.1f} s -> {out}")
    return 0
