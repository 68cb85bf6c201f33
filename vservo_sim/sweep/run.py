"""A convergence-domain sweep (batched ideal runs), see :mod:`vservo_sim.sweep`; its command line is
:mod:`vservo_sim.app.commands.sweep`.

Everything is checked before anything is written: the sweep's parameters, its size, and the scenario with each
override, ``--max-iter`` and each distinct value of a swept scenario key, through the scenario's own loader (so
the sweep refuses what ``run`` refuses). ``--out`` is then locked as ``run --out`` is. The runs are cut into
chunks of ``--chunk`` runs; each chunk is one batched loop, run on the backend; each finished chunk is written
at once to ``DIR/parts``. Ctrl-C or SIGTERM keeps the parts written (and ends the workers); ``--resume`` runs
the chunks still missing: the sweep's settings must be the same (they are kept in ``DIR/sweep.json``) and each
kept part must be this sweep's, of its chunk, whole and unaltered. The table has each run exactly once.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["sweep", "validate_runs"]

_MAX_SETTINGS_BYTES = 1 << 20  # a sweep.json is a few hundred bytes


def _validate(scenario: str, overrides: dict[str, Any], checks: dict[str, list], max_iterations: int | None):
    """The scenario with ``overrides``, loaded (and so validated); then with ``--max-iter`` and with each value
    in ``checks`` of a parameter that sets a scenario key, each through the scenario's own loader."""
    from ..scenario.scenario import load_scenario

    return validate_runs(lambda change: load_scenario(scenario, {**overrides, **change}), checks, max_iterations)


def validate_runs(load: Callable[[dict[str, Any]], Any], checks: dict[str, list], max_iterations: int | None,
                  max_iter_name: str = "--max-iter"):
    """``load({})`` (the scenario, validated), then ``load(change)`` with ``task.stop.max_iterations`` and with
    each value in ``checks`` of a parameter that sets a scenario key; returns ``load({})``.

    Raises:
        SweepError: a value the scenario refuses (the message names the parameter, the value and the key).
    """
    from ..errors import InputError
    from .spec import PARAMS, SweepError

    sc = load({})  # names the scenario's (or an override's) problem
    trials: list[tuple[str, dict[str, Any]]] = []
    if max_iterations is not None:
        trials.append((f"{max_iter_name} {max_iterations}", {"task.stop.max_iterations": max_iterations}))
    for name, values in checks.items():
        key = PARAMS[name].key
        if key is not None:
            trials += [(f"{name}={v}", {key: v}) for v in values]
    for what, change in trials:
        try:
            load(change)
        except InputError as exc:
            raise SweepError(f"{what}: {exc}") from None
    return sc


def _read_settings(meta: Path, out: Path) -> dict[str, Any]:
    from . import output
    from .spec import SweepError

    output.refuse_link(meta)
    if not meta.is_file():
        raise SweepError(f"--resume: {out} holds no sweep (no sweep.json)")
    try:
        with open(meta, "rb") as fh:
            data = fh.read(_MAX_SETTINGS_BYTES + 1)
        if len(data) > _MAX_SETTINGS_BYTES:
            raise ValueError("too large")
        old = json.loads(data.decode("utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        raise SweepError(f"--resume: {meta} is damaged ({type(exc).__name__}): not a sweep's settings") from None
    if not isinstance(old, dict):
        raise SweepError(f"--resume: {meta} is damaged (not a JSON object): not a sweep's settings")
    return old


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
    connect_timeout: float = 10.0,
    chunk: int = 500,
    resume: bool = False,
    rendered: bool = False,
    progress: Callable[[int, int, int], None] | None = None,
    note: Callable[[str], None] | None = None,
    figure_format: str = "png",
) -> dict[str, Any]:
    """Run a sweep into ``out``; returns its summary. ``progress(runs_done, failures, runs_total)`` per chunk;
    ``note(line)`` for what the sweep changed of what was asked (``workers`` capped at the CPUs there are).

    ``rendered``: each run alone on the scenario's own plant (one run per chunk and task) instead of batched
    ideal runs; the summary's ``runs_per_s`` is then the rendered throughput. ``figure_format``: the domain
    figure's (``png``, ``pdf``, ``svg``).

    Raises:
        SweepError: a bad sweep, or a ``--resume`` whose settings differ from the folder's or whose parts do not
            belong to it (the message names the file).
        OutputPathError: ``out`` cannot be written or is in use by another run.
    """
    from ..files import LOCK_FILE, OutputLock, check_out_dir
    from . import output
    from .backends import available_cpus, run_local, run_ray
    from .chunk import run_chunk, run_rendered
    from .spec import SweepError, parse_spec

    overrides = dict(overrides or {})
    spec = parse_spec(list(grid), list(samples), count, sample_seed)  # sizes refused before anything is drawn
    if chunk < 1:
        raise SweepError(f"--chunk: expected a positive number of runs, got {chunk}")
    if workers < 1:
        raise SweepError(f"--workers: expected a positive number of processes, got {workers}")
    if not connect_timeout > 0:
        raise SweepError(f"--connect-timeout: expected a positive number of seconds, got {connect_timeout}")
    sc = _validate(str(scenario), overrides, spec.checks, max_iterations)
    if rendered:
        chunk = 1
    else:  # what the batch cannot run is refused now, before the folder is made (nothing is left behind)
        from ..sim.batch import check_batchable

        check_batchable(sc)
    out = Path(out)
    settings = {"scenario": str(scenario), "overrides": overrides, "grid": list(grid), "samples": list(samples),
                "count": count, "sample_seed": sample_seed, "max_iterations": max_iterations, "chunk": chunk,
                "runs": spec.size, "rendered": rendered}
    try:
        sweep_id = output.settings_hash(settings)
    except ValueError:  # a non-finite number among the overrides that the schema let through
        raise SweepError("--set: the overrides hold a number that is not finite (NaN or inf)") from None
    ranges = [range(lo, min(lo + chunk, spec.size)) for lo in range(0, spec.size, chunk)]
    meta = out / "sweep.json"
    check_out_dir(out, "--out")
    for name in (LOCK_FILE, *output.FILES):
        output.refuse_link(out / name)
    with OutputLock(out, "--out"):
        tables: dict[int, Any] = {}
        if resume:
            old = _read_settings(meta, out)
            if old != settings:
                diff = sorted(k for k in settings if old.get(k) != settings[k])
                raise SweepError(f"--resume: the sweep in {out} was made with other settings ({', '.join(diff)})")
            for cid, path in output.done_chunks(out).items():
                if cid >= len(ranges):
                    raise SweepError(f"{path}: chunk {cid}, but this sweep has {len(ranges)} chunks: refused")
                tables[cid] = output.read_part(path, sweep_id, cid, ranges[cid])
        else:
            parts = out / "parts"
            if os.path.lexists(parts) and (parts.is_symlink() or not parts.is_dir() or any(parts.iterdir())):
                raise SweepError(f"{out} already holds a sweep: use --resume to finish it, or another --out")
            output.write_file(meta, lambda fh: fh.write((json.dumps(settings, indent=2) + "\n").encode()))
        names = list(spec.params)
        chunks = [(cid, (str(scenario), overrides, list(r), {k: spec.params[k][r.start : r.stop] for k in names},
                         max_iterations))
                  for cid, r in enumerate(ranges) if cid not in tables]
        cpus = available_cpus()
        if workers > cpus and not (backend == "ray" and address):
            if note is not None:
                note(f"--workers {workers}: capped at {cpus}, the CPUs this process may use")
            workers = cpus
        n_done = sum(t.num_rows for t in tables.values())
        failures = sum(sum(s != "converged" for s in t.column("status").to_pylist()) for t in tables.values())
        if progress is not None:
            progress(n_done, failures, spec.size)
        t0 = time.perf_counter()
        ran = 0
        fn = run_rendered if rendered else run_chunk
        used = max(1, min(workers, len(chunks)))
        stream = (run_local(chunks, used, fn) if backend == "local"
                  else run_ray(chunks, workers, address, fn, connect_timeout, note))
        with contextlib.closing(stream):
            for cid, cols in stream:
                tables[cid] = output.write_part(out, cid, cols, sweep_id)
                n_done += len(cols["run"])
                ran += len(cols["run"])
                failures += sum(s != "converged" for s in cols["status"])
                if progress is not None:
                    progress(n_done, failures, spec.size)
        wall = time.perf_counter() - t0
        table = output.read_table([tables[c] for c in sorted(tables)])
        if table.column("run").to_pylist() != list(range(spec.size)):
            raise SweepError(f"{out}: the parts do not hold each of the {spec.size} runs exactly once: refused")
        output.write_table(out, table)
        info = {"scenario": sc.name, "backend": backend, "workers": used if backend == "local" else workers,
                "rendered": rendered,
                "grid": list(grid), "samples": list(samples),
                "wall_time_s": wall, "runs_per_s": ran / wall if wall > 0 else None}
        summary = output.write_summary(out, table, info)
        output.plot_domain(out, table, names, f"{sc.name}: convergence domain ({spec.size} runs)", figure_format)
    return summary
