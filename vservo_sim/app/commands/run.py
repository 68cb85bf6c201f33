"""``vservo-sim run``: a scenario to its files, with every failure accounted for.

``run`` checks everything it can before the first iteration (the scenario, the plant's sections, ``--out``,
``--rrd``, ``--max-iter``, the folder lock), changing nothing on disk until then, then runs under
:func:`vservo_sim.loop.interrupt.interruptible` and always writes what it has (:class:`~..outputs.RunOutputs`):
``summary.json``, ``trace.csv`` (whole periods) and the recording (written to a temporary file in its folder
and renamed when finished, so a ``.rrd`` is whole or absent). An ``--out`` that holds an earlier run's outputs
is refused unless ``--overwrite``.

Exit status: 0 when the run ends ``converged``, ``max_iterations`` or ``completed``; 1 when it ends ``lost``,
``diverged``, ``timeout``, a plant stop or ``error`` (:data:`EXIT_CODES`), or when an output could not be written
after the run ran (a full disk: :class:`vservo_sim.errors.OutputWriteError`); 130 / 143 after SIGINT / SIGTERM
(status ``interrupted``); 2 for bad input (raised as :class:`vservo_sim.errors.InputError` and printed by the
CLI). A bug still shows its traceback, after the outputs of the run so far are written.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ...errors import InputError
from ...loop.interrupt import RunInterrupted, interruptible
from ...loop.phases import check_phases
from ...loop.runner import PLANT_STOPS, RunResult, run
from ...scenario.plants import make_plant
from ...scenario.scenario import load_scenario
from ...scenario.schema import MAX_ITERATIONS
from ...scenario.task import make_task
from ..outputs import RunOutputs

__all__ = ["EXIT_CODES", "cmd_run", "summary_table"]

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
        *_verdict_rows(s),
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


def _verdict_rows(s: dict) -> list[tuple[str, str]]:
    """The pose verdict (ground truth: vservo_sim/linkage/pose_error.py) as table rows."""
    if "pose_verdict" not in s:
        return []
    reached = s["reached_desired_pose"]
    rows = [("reached desired pose", "n/a" if reached is None else "yes" if reached else "NO"),
            ("pose verdict", s["pose_verdict"])]
    err = s["pose_error"]
    if err is not None:
        part = lambda p: f"{p['translation_m']:.3g} m, {p['rotation_deg']:.3g} deg"  # noqa: E731
        rows.append(("pose error: total / along ker L / outside",
                     f"{part(err)} / {part(err['along_kernel'])} / {part(err['outside_kernel'])}"))
    return rows


def _recorder(sc, plant, path: Path, view_every: int | None):
    from ...record import VIEW_EVERY, Recorder
    from ...sim.room import joint_rate_names, room_boxes

    model = getattr(getattr(plant, "world", None), "model", None)  # a MuJoCo plant's scene
    return Recorder(
        path, scenario_name=sc.name, features=sc.features, targets=sc.targets, intrinsics=plant.intrinsics,
        believed_intrinsics=plant.believed_intrinsics, wMo=plant.wMo,
        view_every=VIEW_EVERY if view_every is None else view_every,
        qdot_names=joint_rate_names(plant), room=None if model is None else room_boxes(model),
    )  # fmt: skip


def _run_with_progress(sc, plant, task, n_max: int | None, recorder, quiet: bool, console=None) -> RunResult:
    """The run, with its progress display (:class:`~..progress.RunProgress`: a line per phase) unless ``quiet``."""
    if quiet:
        return run(sc, plant=plant, task=task, max_iterations=n_max, recorder=recorder)
    from ..progress import RunProgress

    phases = None if sc.phases is None else len(sc.phases)
    with RunProgress(sc.name, phases, n_max, console=console) as prog:
        return run(
            sc, plant=plant, task=task, max_iterations=n_max, recorder=recorder, progress=prog.tick,
            on_phase=prog.phase,
        )  # fmt: skip


def cmd_run(args) -> int:
    """``vservo-sim run SCENARIO [--ideal] [--out DIR [--overwrite]] [--rrd FILE] [--report DIR] [--max-iter N]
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
            outputs = RunOutputs(
                args.out, args.rrd, args.report, overwrite=getattr(args, "overwrite", False),
                trace_format=getattr(args, "trace_format", "csv"), figure_format=getattr(args, "format", "png"),
            )  # fmt: skip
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
