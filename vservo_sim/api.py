"""The Python API: load or build a scenario, change it, run it, batch it, sweep it (docs/python.md).

Every function here is a thin layer over the modules that the ``vservo-sim`` command uses, so that a notebook
and the command give the same results for the same scenario and seed:

- :func:`load` reads a shipped scenario by name or a TOML file, :func:`from_dict` builds one from a dict;
  :meth:`Scenario.replace <vservo_sim.scenario.scenario.Scenario.replace>` makes a changed copy, with the dotted
  keys of ``vservo-sim sweep --set`` (``{"task.lambda": 0.5}``) and/or built fields (``start_cMo=...``);
- :func:`run` runs one scenario on the ideal camera or on its robot, recording it to a ``.rrd`` if asked, and
  returns a :class:`~vservo_sim.loop.run_result.RunResult`: ``t``, ``s``, ``s_d``, ``e`` (columns named by
  feature component in ``labels``), ``T_S``, ``cMo``, ``q`` and ``qdot`` (robots), ``status`` and ``summary``;
- :func:`batch_table` runs N ideal runs at once (:func:`vservo_sim.sim.batch.run_batch`) and :func:`sweep_table` a
  convergence domain (``vservo-sim sweep``'s parameters, in this process): each returns a ``pyarrow.Table``
  (``table.to_pandas()`` where pandas is installed).

A secondary task of one's own (Eq. 42) is a :class:`~vservo_sim.control.task.SecondaryTask`, e.g.
``GeneralCost(g, dg_dt)`` of two Python functions of ``(t, x)``, given as ``secondary=`` to :func:`run` or
:func:`batch_table`. Bad input raises :class:`~vservo_sim.errors.InputError` (its subclass ``ScenarioError`` for a
scenario), whose one-line message names the file or key.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .control.task import SecondaryTask
from .errors import InputError
from .loop.run_result import RunResult
from .scenario.scenario import Scenario, list_scenarios, load_scenario, scenario_from_dict

if TYPE_CHECKING:
    import pyarrow as pa

__all__ = ["load", "from_dict", "scenarios", "run", "batch_table", "sweep_table"]

#: Dotted overrides: a mapping of keys to values, or ``KEY=JSON`` strings.
Overrides = Mapping[str, Any] | Iterable[str] | None


def load(name_or_path: str | Path, overrides: Overrides = None) -> Scenario:
    """A shipped scenario by name (``"cylinder"``: see :func:`scenarios`) or a TOML file, validated and built.

    Args:
        name_or_path: a shipped scenario's name, or a path to a ``.toml`` file.
        overrides: dotted keys set before validation, ``{"task.interaction": "current"}`` (None removes a key),
            or ``["task.interaction=current"]`` as ``vservo-sim sweep --set`` takes them.

    Raises:
        ScenarioError: the file is missing or invalid, or an override is refused (the message names the key).
    """
    if overrides is not None and not isinstance(overrides, Mapping):
        return load_scenario(name_or_path).replace(overrides)
    return load_scenario(name_or_path, overrides)


def from_dict(
    data: Mapping[str, Any], name: str = "scenario", *, overrides: Overrides = None, base: str | Path | None = None
) -> Scenario:
    """A scenario from its tables as a dict (the TOML file's tables, docs/scenarios.md), with no file.

    Args:
        data: ``{"targets": [...], "start": {"cMo": ...}, "task": {...}, ...}``.
        name: its name; error messages start with ``<name>:``.
        overrides: as :func:`load`'s.
        base: where relative paths in it (a scene file) are read from; default the current folder.

    Raises:
        ScenarioError: what the schema refuses, in one line naming the key (``<name>: task.lamda: unknown key
            (did you mean task.lambda?)``).
    """
    return scenario_from_dict(data, name, overrides=overrides, base=base)


def scenarios() -> list[tuple[str, str]]:
    """``(name, description)`` of each shipped scenario, by name."""
    return list_scenarios()


def _scenario(scenario: Scenario | str | Path, overrides: Overrides) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario.replace(overrides) if overrides else scenario
    return load(scenario, overrides)


def _check_max_iterations(max_iterations: int | None) -> None:
    from .scenario.schema import MAX_ITERATIONS

    if max_iterations is None:
        return
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int | np.integer):
        raise InputError(f"max_iterations: expected an integer in [1, {MAX_ITERATIONS}], got {max_iterations!r}")
    if not 1 <= max_iterations <= MAX_ITERATIONS:
        raise InputError(f"max_iterations: expected an integer in [1, {MAX_ITERATIONS}], got {max_iterations}")


def run(
    scenario: Scenario | str | Path,
    *,
    ideal: bool = False,
    max_iterations: int | None = None,
    overrides: Overrides = None,
    secondary: SecondaryTask | None = None,
    rrd: str | Path | None = None,
    out: str | Path | None = None,
    report: str | Path | None = None,
    overwrite: bool = False,
    view_every: int | None = None,
    progress: Callable[[int, float], None] | None = None,
) -> RunResult:
    """Run a scenario to its stop condition, as ``vservo-sim run`` does.

    Args:
        scenario: a :class:`Scenario`, or a shipped scenario's name or a file (:func:`load`).
        ideal: on the ideal camera (exact features of the true pose, ``run --ideal``) instead of the scenario's
            robot (``robot``: ``"ur5"`` or ``"cart"`` render images and extract the features from them).
        max_iterations: overrides ``task.stop.max_iterations`` (with ``[[phases]]``, caps the whole run).
        overrides: dotted keys, as :func:`load`'s.
        secondary: a secondary task of one's own instead of the scenario's ``task.secondary`` (not with
            ``[[phases]]``).
        rrd: record the run to this Rerun file (written whole, or not at all).
        out: write ``summary.json`` and ``trace.csv`` into this folder.
        report: draw the report figures into this folder (from the recording; ``rrd`` defaults to
            ``report/run.rrd``).
        overwrite: replace an earlier run's files in ``out`` (refused otherwise, as ``run --overwrite``).
        view_every: log the 3D view every this many periods (the recording's default otherwise).
        progress: called as ``progress(iteration, error_norm)`` every 25 iterations.

    Returns:
        The :class:`RunResult`; a run that ends ``lost``, ``diverged``, on a joint limit ... returns too: see
        its ``status`` and ``summary["message"]``.

    Raises:
        InputError: a bad scenario, override, argument or output path, before anything runs.
        OutputWriteError: an output could not be written after the run (the others were).
    """
    from .app.commands.run import _recorder
    from .app.outputs import RunOutputs
    from .loop.phases import check_phases
    from .loop.runner import run as run_loop
    from .scenario.plants import make_plant
    from .scenario.task import make_task

    _check_max_iterations(max_iterations)
    sc = _scenario(scenario, overrides)
    if secondary is not None:
        if sc.phases is not None:
            raise InputError(f"{sc.name}: secondary=: a scenario with [[phases]] builds a task per phase")
        if not isinstance(secondary, SecondaryTask):
            raise InputError(f"secondary: expected a vservo_sim.SecondaryTask, got {type(secondary).__name__}")
    files = out is not None or rrd is not None or report is not None
    outputs = None
    if files:
        outputs = RunOutputs(
            None if out is None else str(out), None if rrd is None else str(rrd),
            None if report is None else str(report), overwrite=overwrite,
        )  # fmt: skip
    plant = make_plant(sc, ideal=ideal)
    result = recorder = None
    try:
        check_phases(sc, plant)
        task = None if sc.phases is not None else make_task(sc, secondary)
        if outputs is not None:
            outputs.begin()
            if outputs.rrd_tmp is not None:
                recorder = _recorder(sc, plant, outputs.rrd_tmp, view_every)
        result = run_loop(sc, plant=plant, task=task, max_iterations=max_iterations, recorder=recorder,
                          progress=progress)
    except Exception as exc:  # a bug: the run so far is still written
        result = getattr(exc, "partial_result", None)
        raise
    finally:
        try:
            plant.close()
        finally:
            if outputs is not None:  # the recording closed and renamed, the files written, the lock released
                outputs.finish(result, recorder)
    return result


def _table(columns: dict[str, list]) -> pa.Table:
    import pyarrow as pa

    return pa.table(columns)


def batch_table(
    scenario: Scenario | str | Path,
    *,
    start_cMo: np.ndarray | None = None,
    lam: float | Sequence[float] | None = None,
    interaction: str | Sequence[str] | None = None,
    seed: int | Sequence[int] | None = None,
    noise_px: float | Sequence[float] | None = None,
    max_iterations: int | None = None,
    overrides: Overrides = None,
    secondary: SecondaryTask | None = None,
) -> pa.Table:
    """N ideal runs of one scenario at once (:func:`vservo_sim.sim.batch.run_batch`), one row per run.

    Each of ``start_cMo`` ((N, 4, 4) poses), ``lam``, ``interaction`` (``desired``, ``current``, ``mean``),
    ``seed`` and ``noise_px`` is one value for every run or one per run; unset, the scenario's.

    Returns:
        A table with the columns ``run``, ``lam``, ``interaction``, ``seed``, ``noise_px``, then
        :data:`vservo_sim.sweep.chunk.COLUMNS` (``status``, ``iterations``, ``converged_at``,
        ``final_error_norm``, ``cond_min``, ``cond_max``, ``max_distance``, ``limit_hits``, ``failure``).

    Raises:
        BatchError: an option the batch cannot reproduce exactly (``[[phases]]``, a moving target, ...), or a
            parameter of the wrong length.
    """
    from .scenario.task import make_task
    from .sim.batch import run_batch
    from .sweep.chunk import batch_columns

    _check_max_iterations(max_iterations)
    sc = _scenario(scenario, overrides)
    b = run_batch(sc, start_cMo=start_cMo, lam=lam, interaction=interaction, seed=seed, noise_px=noise_px,
                  task=make_task(sc, secondary), max_iterations=max_iterations)
    cols: dict[str, list] = {"run": list(range(len(b))), "lam": b.lam.tolist(), "interaction": list(b.interaction),
                             "seed": b.seed.tolist(), "noise_px": b.noise_px.tolist()}
    return _table(cols | batch_columns(b))


def sweep_table(
    scenario: Scenario | str | Path,
    grid: Sequence[str] = (),
    samples: Sequence[str] = (),
    *,
    count: int = 1000,
    sample_seed: int = 0,
    max_iterations: int | None = None,
    overrides: Overrides = None,
    chunk: int = 500,
) -> pa.Table:
    """A convergence-domain sweep in this process: ``vservo-sim sweep``'s runs and table, nothing written.

    Args:
        scenario: a :class:`Scenario`, or a name or file (:func:`load`).
        grid: ``NAME=a:b:n`` or ``NAME=v1,v2,...`` entries, crossed (:mod:`vservo_sim.sweep.spec` lists the
            parameters: ``azimuth_deg``, ``elevation_deg``, ``distance``, ``roll_deg``, ``tx``, ``ty``,
            ``lambda``, ``noise_px``, ``seed``, ``interaction``).
        samples: ``NAME=a:b`` or ``NAME=v1,v2,...`` entries, drawn ``count`` times (seeded by ``sample_seed``).
        max_iterations: overrides ``task.stop.max_iterations``.
        overrides: dotted keys, as :func:`load`'s.
        chunk: runs per batched loop.

    Returns:
        The table of ``vservo-sim sweep``'s ``runs.parquet``: ``run``, one column per swept parameter, then
        :data:`vservo_sim.sweep.chunk.COLUMNS`, one row per run in run order.

    Raises:
        SweepError: a bad parameter or range, or a value the scenario refuses (the message names it).
    """
    import pyarrow as pa

    from .sweep.chunk import chunk_columns
    from .sweep.run import validate_runs
    from .sweep.spec import SweepError, parse_spec

    _check_max_iterations(max_iterations)
    if isinstance(grid, str) or isinstance(samples, str):
        raise SweepError("grid, samples: expected a list of NAME=SPEC strings, got one string")
    if chunk < 1:
        raise SweepError(f"chunk: expected a positive number of runs, got {chunk}")
    sc = _scenario(scenario, overrides)
    spec = parse_spec(list(grid), list(samples), count, sample_seed)
    validate_runs(sc.replace, spec.checks, max_iterations, "max_iterations")
    tables = []
    for lo in range(0, spec.size, chunk):
        r = range(lo, min(lo + chunk, spec.size))
        params = {k: v[r.start : r.stop] for k, v in spec.params.items()}
        tables.append(pa.table(chunk_columns(sc, list(r), params, max_iterations)))
    return pa.concat_tables(tables)
