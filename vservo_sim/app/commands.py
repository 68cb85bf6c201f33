"""``vservo-sim run``, ``list`` and ``schema``: a scenario to its files, with every failure accounted for.

``run`` checks everything it can before the first iteration (the scenario, the plant's sections, ``--out``,
``--rrd``, ``--max-iter``, the folder lock), then runs under :func:`vservo_sim.loop.interrupt.interruptible` and
always writes what it has: ``summary.json``, ``trace.csv`` (whole periods) and the recording (written to a
temporary file in its folder and renamed when finished, so a ``.rrd`` is whole or absent).

Exit status: 0 when the run ends ``converged``, ``max_iterations`` or ``completed``; 1 when it ends ``lost``,
``diverged``, ``timeout``, a plant stop or ``error`` (:data:`EXIT_CODES`); 130 / 143 after SIGINT / SIGTERM
(status ``interrupted``); 2 for bad input (raised as :class:`vservo_sim.errors.InputError` and printed by the
CLI). A bug still shows its traceback, after the outputs of the run so far are written.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from ..errors import InputError, OutputWriteError, RecordingError
from ..loop.interrupt import RunInterrupted, interruptible
from ..loop.phases import check_phases
from ..loop.runner import PLANT_STOPS, RunResult, run
from ..scenario.plants import make_plant
from ..scenario.scenario import list_scenarios, load_scenario
from ..scenario.schema import MAX_ITERATIONS
from ..scenario.task import make_task
from .outputs import OutputLock, check_file_path, check_out_dir, remove_stale, write_outputs

__all__ = ["EXIT_CODES", "cmd_run", "cmd_list", "cmd_schema", "summary_table"]

#: run status -> exit status of ``vservo-sim run``, for every status but ``interrupted`` (which exits 128 + the
#: signal's number): 0 for a run that ended as its scenario says, 1 for one that did not.
EXIT_CODES = {"converged": 0, "max_iterations": 0, "completed": 0, "lost": 1, "diverged": 1, "timeout": 1, "error": 1}
EXIT_CODES |= dict.fromkeys(PLANT_STOPS, 1)


def summary_table(result: RunResult):
    """The summary as a rich table (what ``run`` prints at the end)."""
    from rich.table import Table

    s = result.summary
    tab = Table(title=f"vservo-sim run {s['scenario']}", show_header=False)
    tab.add_column("key", style="bold")
    tab.add_column("value")
    fen = s["final_error_norm"]
    rows = [
        ("status", s["status"] + (f" ({s['message']})" if s["message"] else "")),
        ("robot / interaction", f"{s['robot']} / {s['interaction']}"),
        ("iterations", str(s["iterations"])),
        ("sim time", f"{s['sim_time']:.3f} s"),
        ("final ||s - s_d||", "none" if fen is None else f"{fen:.3e}"),
        ("final cMo t", str([round(x, 4) for x in s["final_cMo"]["t"]])),
        ("final cMo theta-u (deg)", str([round(x, 3) for x in s["final_cMo"]["thetau_deg"]])),
        ("wall time", f"{s['wall_time']:.3f} s ({1e6 * s['seconds_per_iteration']:.1f} us/iteration)"),
    ]
    if s["limits"] is not None:
        rows.append(("velocity limit hits", str(s["limits"]["hits"])))
    for kind, params in (s.get("extraction_error") or {}).items():
        if isinstance(params, dict):
            text = ", ".join(f"{name} {v['median']:.3g}/{v['max']:.3g} {v['unit']}" for name, v in params.items())
            rows.append((f"extraction error {kind} (median/max)", text))
    for r in rows:
        tab.add_row(*r)
    return tab


class _Outputs:
    """Where a run writes, checked and locked before it starts."""

    def __init__(self, out: str | None, rrd: str | None, report: str | None = None) -> None:
        self.out = None if out is None else check_out_dir(out, "--out")
        self.report = None if report is None else check_out_dir(report, "--report")
        if rrd is None and self.report is not None:  # the report is drawn from a recording: keep it beside
            rrd = str(self.report / "run.rrd")
        self.rrd = None if rrd is None else check_file_path(rrd, "--rrd", suffix=".rrd")
        self.lock = None if self.out is None else OutputLock(self.out, "--out")
        self.rrd_tmp: Path | None = None

    def begin(self) -> None:
        """The run will start: drop a previous run's summary and trace, open the recording's temporary file."""
        if self.out is not None:
            remove_stale(self.out)
        if self.rrd is not None:
            fd, tmp = tempfile.mkstemp(prefix=f".{self.rrd.stem}.", suffix=".rrd.part", dir=self.rrd.parent)
            mask = os.umask(0)
            os.umask(mask)
            os.fchmod(fd, 0o666 & ~mask)  # mkstemp's 0600 would make the recording private
            os.close(fd)
            self.rrd_tmp = Path(tmp)

    def finish(self, result: RunResult | None, recorder) -> None:
        """Close the recording with the run's summary (renamed into place), write the summary and trace, and
        draw the report from the finished recording."""
        try:
            if recorder is not None:
                failed = None
                try:
                    recorder.close(None if result is None else result.summary)
                except RecordingError as exc:  # the file is finished up to the failure: keep it, and say so
                    failed = exc
                try:
                    os.replace(self.rrd_tmp, self.rrd)
                except OSError as exc:
                    raise OutputWriteError(f"--rrd: cannot write {self.rrd}: {exc.strerror or exc}") from exc
                if failed is not None:
                    raise OutputWriteError(f"--rrd: {self.rrd}: {failed}") from failed
            elif self.rrd_tmp is not None:
                self.rrd_tmp.unlink(missing_ok=True)
        finally:
            try:
                if result is not None and self.out is not None:
                    write_outputs(result, self.out)
            finally:
                if self.lock is not None:
                    self.lock.release()
        if result is not None and recorder is not None and self.report is not None:
            from ..report import write_report

            write_report(self.rrd, self.report)


def _recorder(sc, plant, path: Path, view_every: int | None):
    from ..record import VIEW_EVERY, Recorder

    return Recorder(
        path, scenario_name=sc.name, features=sc.features, targets=sc.targets, intrinsics=plant.intrinsics,
        believed_intrinsics=plant.believed_intrinsics, wMo=plant.wMo,
        view_every=VIEW_EVERY if view_every is None else view_every,
    )  # fmt: skip


def _run_with_progress(sc, plant, task, n_max: int | None, recorder, quiet: bool) -> RunResult:
    if quiet:
        return run(sc, plant=plant, task=task, max_iterations=n_max, recorder=recorder)
    from rich.progress import BarColumn, Progress, TextColumn

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}  ||s - s_d|| = {task.fields[err]}"),
        transient=True,
    ) as prog:
        bar = prog.add_task(sc.name, total=n_max, err="?")  # None (phases): no total
        return run(
            sc, plant=plant, task=task, max_iterations=n_max, recorder=recorder,
            progress=lambda i, en: prog.update(bar, completed=i, err=f"{en:.2e}"),
        )


def cmd_run(args) -> int:
    """``vservo-sim run SCENARIO [--ideal] [--out DIR] [--rrd FILE] [--report DIR] [--max-iter N]
    [--view-every K] [--quiet]``."""
    if args.max_iter is not None and not 1 <= args.max_iter <= MAX_ITERATIONS:
        raise InputError(f"--max-iter: expected an integer in [1, {MAX_ITERATIONS}], got {args.max_iter}")
    if args.view_every is not None:
        if not 1 <= args.view_every <= MAX_ITERATIONS:
            raise InputError(f"--view-every: expected an integer in [1, {MAX_ITERATIONS}], got {args.view_every}")
        if args.rrd is None and args.report is None:
            raise InputError("--view-every: nothing is recorded (add --rrd FILE or --report DIR)")
    with interruptible() as sig:
        plant = outputs = None
        try:
            sc = load_scenario(args.scenario)
            outputs = _Outputs(args.out, args.rrd, args.report)
            plant = make_plant(sc, ideal=args.ideal)
            check_phases(sc, plant)
            task = None if sc.phases is not None else make_task(sc)
            outputs.begin()
        except RunInterrupted as exc:
            sig.shield()
            if plant is not None:
                plant.close()
            if outputs is not None:
                outputs.finish(None, None)
            sys.stderr.write(f"vservo-sim: {exc.signal_name} before the run started: nothing was run or written\n")
            return exc.exit_status
        except BaseException:
            if plant is not None:
                plant.close()
            if outputs is not None:
                outputs.finish(None, None)
            raise
        recorder = result = None
        n_max = sc.stop.max_iterations if args.max_iter is None else args.max_iter
        if sc.phases is not None and args.max_iter is None:
            n_max = None  # the phases' own stop rules
        try:
            if outputs.rrd_tmp is not None:
                recorder = _recorder(sc, plant, outputs.rrd_tmp, args.view_every)
            result = _run_with_progress(sc, plant, task, n_max, recorder, args.quiet)
        except RunInterrupted:  # between the loop and here (the loop itself turns it into a status)
            pass
        except Exception as exc:  # a bug: write what the run had, then show the traceback
            result = getattr(exc, "partial_result", None)
            raise
        finally:
            sig.shield()
            try:
                plant.close()
            finally:
                outputs.finish(result, recorder)
    if result is None:
        sys.stderr.write("vservo-sim: interrupted before the first period: nothing was run\n")
        return sig.exit_status or 130
    if not args.quiet:
        from rich.console import Console

        Console(stderr=result.status == "interrupted").print(summary_table(result))
    if result.status == "interrupted":
        where = ", ".join(str(p) for p in (outputs.out, outputs.rrd, outputs.report) if p is not None)
        sys.stderr.write(f"vservo-sim: {result.summary['message']}" + (f"; written: {where}\n" if where else "\n"))
        return sig.exit_status or 130
    if sig.exit_status is not None:  # a signal arrived while the outputs were being written
        return sig.exit_status
    return EXIT_CODES[result.status]


def cmd_list(args) -> int:
    """``vservo-sim list``: one line per shipped scenario, ``name  description``."""
    items = list_scenarios()
    width = max((len(n) for n, _ in items), default=0)
    for name, desc in items:
        sys.stdout.write(f"{name:<{width}}  {desc}\n")
    return 0


def cmd_schema(args) -> int:
    """``vservo-sim schema [--markdown | --update-docs FILE]``: the JSON Schema of scenario files, the docs' key
    table, or that table rewritten in place in FILE (between its schema markers)."""
    from ..scenario.schema import json_schema, markdown_keys, update_docs

    if args.update_docs:
        try:
            changed = update_docs(args.update_docs)
        except (OSError, ValueError) as exc:
            raise InputError(f"--update-docs: {args.update_docs}: {exc}") from exc
        sys.stdout.write(f"{args.update_docs}: {'updated' if changed else 'already up to date'}\n")
        return 0
    text: Any = markdown_keys() if args.markdown else json.dumps(json_schema(), indent=2) + "\n"
    sys.stdout.write(text)
    return 0
