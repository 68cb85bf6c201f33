"""A run's files: checked before the first iteration, locked against a second run, written atomically.

- :class:`RunOutputs` checks ``--out``, ``--rrd`` and ``--report`` before anything runs, changing nothing on
  disk: a refused run leaves every folder as it was. A folder that holds an earlier run's ``summary.json`` or
  ``trace.csv`` is refused unless ``overwrite`` (``run --overwrite``); a link, folder or FIFO where a file of
  ours should be is refused (:func:`vservo_sim.files.check_slot`).
- :class:`OutputLock` holds ``DIR/.vservo-sim.lock`` (``fcntl.flock``) for the whole run: a second run given
  the same folder refuses at once, naming the first one's process id. The lock file stays (deleting it would
  let two runs hold "the" lock at once); it holds the owner's pid. It is opened without following a link.
- :func:`write_outputs` writes ``summary.json`` and ``trace.csv`` through a temporary file and a rename, each
  whole or absent (:func:`vservo_sim.files.atomic_write`); the summary is written even when the trace cannot
  be. The pair of a previous run is removed when the lock is taken, so a folder never holds one run's summary
  beside another's trace.
- ``summary.json`` is strict JSON (:func:`vservo_sim.files.json_text`): a number that is missing or not finite
  is ``null``, and ``summary["missing"][key]`` says why.
- The recording is written to a temporary file in its folder and renamed onto ``--rrd`` only when it was
  finished: a recording cut short (a full disk) is removed, and the previous file stays.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any

from ..errors import InputError, OutputPathError, OutputWriteError, RecordingError
from ..files import (
    FIGURE_FILE,
    LOCK_FILE,
    SUMMARY_FILE,
    TRACE_FILE,
    OutputLock,
    atomic_write,
    check_file_path,
    check_out_dir,
    check_slot,
    json_text,
    make_out_dir,
    open_new,
    temporary_beside,
    write_text,
)
from ..geometry import DOF_NAMES
from ..loop.runner import RunResult

__all__ = ["RunOutputs", "OutputLock", "write_outputs", "write_json", "write_trace", "check_out_dir"]


def remove_stale(folder: Path) -> None:
    """Remove a previous run's summary and trace (called with the lock held, before the run starts)."""
    for name in (SUMMARY_FILE, TRACE_FILE):
        try:
            (folder / name).unlink()
        except FileNotFoundError:
            pass


def write_json(summary: dict[str, Any], path: str | os.PathLike) -> Path:
    """Write ``summary`` as strict JSON, atomically; non-finite numbers become null, explained in ``missing``."""
    path = Path(path)
    try:
        text = json_text(summary, explain_missing=True) + "\n"
    except TypeError as exc:
        raise OutputWriteError(f"cannot write {path}: {exc}") from exc
    return write_text(path, text)


def write_trace(result: RunResult, path: Path) -> Path:
    """``trace.csv``: one row per whole period (docs/scenarios.md lists the columns); a phased run adds the
    ``phase`` column (the phase's name) and leaves empty the errors of the features its phase does not use."""
    k = result.error.shape[1]
    header = ["iter", "t", *[f"e_{i}" for i in range(k)], "error_norm", *DOF_NAMES]
    header += ["tx", "ty", "tz", "tux", "tuy", "tuz", "limited"]
    phased = result.phase is not None
    if phased:
        header.append("phase")
    terms = result.terms_labels or []  # 3D terms estimated on-line: each estimate, then its ground truth
    header += [f"est_{lab}" for lab in terms] + [f"true_{lab}" for lab in terms]
    pose = result.cMo_tu()

    def num(x) -> str:  # a NaN (a feature its phase does not use, a joint-space period) is an empty cell
        x = float(x)
        return repr(x) if math.isfinite(x) else ""

    def write(tmp: Path) -> None:
        with open_new(tmp, "w", newline="") as fh:
            fill(fh)

    def fill(fh) -> None:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(len(result.iters)):
            row = [int(result.iters[i]), repr(float(result.t[i]))]
            row += [num(x) for x in result.error[i]]
            row.append(num(result.error_norm[i]))
            row += [repr(float(x)) for x in result.T_S[i]]
            row += [repr(float(x)) for x in pose[i]]
            row.append(int(result.limited[i]))
            if phased:
                row.append(result.phase_names[int(result.phase[i])])
            if terms:
                row += [num(x) for x in result.terms_estimated[i]] + [num(x) for x in result.terms_true[i]]
            w.writerow(row)

    return atomic_write(path, write)


def write_outputs(result: RunResult, out: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``summary.json`` and ``trace.csv`` into ``out`` (created), each atomically; the summary even when
    the trace cannot be written.

    Raises:
        OutputWriteError: one of them could not be written (the message names each one and why).
    """
    out = make_out_dir(Path(out))
    failed = []
    for write, path in ((write_trace, out / TRACE_FILE), (write_json, out / SUMMARY_FILE)):
        try:
            write(result if write is write_trace else result.summary, path)
        except OutputWriteError as exc:
            failed.append(str(exc))
    if failed:
        raise OutputWriteError("; ".join(failed))
    return out / SUMMARY_FILE, out / TRACE_FILE


class RunOutputs:
    """Where a run writes: checked before it starts (nothing changes on disk until :meth:`begin`), locked while
    it runs, written whole by :meth:`finish`.

    Raises:
        OutputPathError: a bad path (see :func:`~vservo_sim.files.check_out_dir`), a link or anything but a
            regular file where a file of ours goes, another run's lock, or (without ``overwrite``) an ``--out``
            that holds an earlier run's outputs.
    """

    def __init__(self, out: str | None, rrd: str | None, report: str | None = None, *, overwrite: bool = False):
        self.out = None if out is None else check_out_dir(out, "--out", create=False)
        if self.out is not None:
            for name in (LOCK_FILE, SUMMARY_FILE, TRACE_FILE):
                check_slot(self.out / name, "--out")
            OutputLock.check(self.out, "--out")
            earlier = [n for n in (SUMMARY_FILE, TRACE_FILE) if (self.out / n).exists()]
            if earlier and not overwrite:
                raise OutputPathError(
                    f"--out: {self.out} holds the outputs of an earlier run ({', '.join(earlier)}); give "
                    "--overwrite to replace them, or choose another folder"
                )
        self.report = None if report is None else check_out_dir(report, "--report", create=False)
        if self.report is not None:
            for name in (SUMMARY_FILE, FIGURE_FILE):
                check_slot(self.report / name, "--report")
        if rrd is None and self.report is not None:  # the report is drawn from a recording: keep it beside
            rrd = str(self.report / "run.rrd")
        self.rrd = None if rrd is None else check_file_path(rrd, "--rrd", suffix=".rrd", create=False)
        self.lock: OutputLock | None = None
        self.rrd_tmp: Path | None = None

    def begin(self) -> None:
        """The run will start: create the folders, take the lock, drop a previous run's summary and trace, open
        the recording's temporary file."""
        if self.out is not None:
            make_out_dir(self.out, "--out")
            self.lock = OutputLock(self.out, "--out")
            remove_stale(self.out)
        if self.report is not None:
            make_out_dir(self.report, "--report")
        if self.rrd is not None:
            make_out_dir(self.rrd.parent, "--rrd (its folder)")
            try:
                self.rrd_tmp = temporary_beside(self.rrd, ".rrd.part")
            except OSError as exc:
                raise OutputPathError(f"--rrd: cannot write in {self.rrd.parent} ({exc.strerror or exc})") from exc

    def _kept(self) -> str:
        return "the previous file is kept" if os.path.lexists(self.rrd) else "no recording was written"

    def _close_recording(self, result: RunResult | None, recorder) -> str | None:
        """Close the recording with the run's summary and rename it into place when it is whole; else remove
        it (the previous file stays). Returns what went wrong, or None."""
        if recorder is None:
            if self.rrd_tmp is not None:
                self.rrd_tmp.unlink(missing_ok=True)
            return None
        try:
            recorder.close(None if result is None else result.summary)
        except RecordingError as exc:  # a recording that failed is cut: never put in place
            self.rrd_tmp.unlink(missing_ok=True)
            return f"--rrd: {self.rrd}: the recording of this run is lost ({exc}); {self._kept()}"
        from ..record.reader import is_finished

        if not is_finished(self.rrd_tmp):  # Rerun's writer failed (a full disk) and only logged it
            self.rrd_tmp.unlink(missing_ok=True)
            return (f"--rrd: {self.rrd}: the recording of this run is lost (the file was cut short: the writer "
                    f"could not finish it, a full disk?); {self._kept()}")
        try:
            check_slot(self.rrd, "--rrd", OutputWriteError)
            os.replace(self.rrd_tmp, self.rrd)
        except (OSError, OutputWriteError) as exc:
            self.rrd_tmp.unlink(missing_ok=True)
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            return f"--rrd: cannot write {self.rrd}: {why}"
        return None

    def finish(self, result: RunResult | None, recorder) -> None:
        """Close the recording (renamed into place when whole), write the summary and trace, release the lock,
        and draw the report from the finished recording.

        Raises:
            OutputWriteError: an output could not be written; the others were (the message names each one lost).
        """
        failed = []
        try:
            lost = self._close_recording(result, recorder)
            if lost is not None:
                failed.append(lost)
        finally:
            try:
                if result is not None and self.out is not None:
                    write_outputs(result, self.out)
            except OutputWriteError as exc:
                failed.append(str(exc))
            finally:
                if self.lock is not None:
                    self.lock.release()
        if result is not None and recorder is not None and self.report is not None:
            if failed and failed[0].startswith("--rrd"):
                failed.append(f"--report: not drawn, the recording it is drawn from is lost: {self.report}")
            else:
                from ..report import write_report

                try:
                    write_report(self.rrd, self.report)
                except InputError as exc:  # a full disk, or a recording the report cannot read
                    failed.append(str(exc) if str(exc).startswith("--report") else f"--report: {exc}")
        if failed:
            raise OutputWriteError("; ".join(failed))
