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

import numpy as np

from ..errors import InputError, OutputPathError, OutputWriteError, RecordingError
from ..files import (
    LOCK_FILE,
    SUMMARY_FILE,
    TRACE_FILE,
    TRACE_PARQUET,
    OutputLock,
    atomic_write,
    check_file_path,
    check_out_dir,
    check_slot,
    figure_file,
    json_text,
    make_out_dir,
    open_new,
    temporary_beside,
    write_text,
)
from ..geometry import DOF_NAMES
from ..loop.runner import RunResult

__all__ = [
    "RunOutputs", "OutputLock", "TRACE_FORMATS", "write_outputs", "write_json", "write_trace", "trace_columns",
    "check_out_dir",
]  # fmt: skip


def remove_stale(folder: Path) -> None:
    """Remove a previous run's summary and trace (called with the lock held, before the run starts)."""
    for name in (SUMMARY_FILE, *TRACE_FORMATS.values()):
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


#: The formats of a run's trace (``run --trace-format``) and their files.
TRACE_FORMATS = {"csv": TRACE_FILE, "parquet": TRACE_PARQUET}


def trace_columns(result: RunResult) -> dict[str, np.ndarray | list[str]]:
    """The trace as named columns (docs/scenarios.md lists them): ``iter``, ``t``, ``s - s_d`` per feature
    component (named by :attr:`~vservo_sim.features.FeatureSet.labels`: ``cylinder0.rho1``; a phased run's
    after their phase: ``wall.line0.rho``), ``error_norm``, the twist ``vx .. wz``, the true pose ``tx .. tuz``
    (theta-u, rad), ``limited``; a phased run adds ``phase`` (the phase's name); a feature estimated from the
    image (a pose: PBVS, 2½-D) adds ``<component>.estimate_error`` (measured minus exact); estimated 3D terms add
    ``est_<term>`` and ``true_<term>`` (the estimate and its ground truth). NaN where there is no value: a
    feature its phase does not use, a joint-space period."""
    cols: dict[str, np.ndarray | list[str]] = {"iter": np.asarray(result.iters, dtype=np.int64), "t": result.t}
    if len(set(result.labels)) != len(result.labels) or {"iter", "t"} & set(result.labels):
        raise ValueError(f"trace: the feature components' names are not unique: {result.labels}")
    for j, name in enumerate(result.labels):
        cols[name] = result.error[:, j]
    cols["error_norm"] = result.error_norm
    for j, name in enumerate(DOF_NAMES):
        cols[name] = result.T_S[:, j]
    pose = result.cMo_tu()
    for j, name in enumerate(("tx", "ty", "tz", "tux", "tuy", "tuz")):
        cols[name] = pose[:, j]
    cols["limited"] = np.asarray(result.limited, dtype=np.int64)
    if result.phase is not None:
        cols["phase"] = [result.phase_names[int(k)] for k in result.phase]
    if result.estimated is not None and result.s_true is not None:  # a pose estimated from the image: its error
        for j in np.flatnonzero(result.estimated):
            cols[f"{result.labels[j]}.estimate_error"] = result.s[:, j] - result.s_true[:, j]
    for j, lab in enumerate(result.terms_labels or []):  # 3D terms estimated on-line: each estimate, its truth
        cols[f"est_{lab}"] = result.terms_estimated[:, j]
    for j, lab in enumerate(result.terms_labels or []):
        cols[f"true_{lab}"] = result.terms_true[:, j]
    return cols


def write_trace(result: RunResult, path: Path, fmt: str = "csv") -> Path:
    """The trace (:func:`trace_columns`), one row per whole period, as CSV (a missing value is an empty cell,
    a number as Python writes it: it reads back exactly) or Parquet (the same table, a missing value null)."""
    cols = trace_columns(result)

    def num(x) -> str:  # a NaN (a feature its phase does not use, a joint-space period) is an empty cell
        x = float(x)
        return repr(x) if math.isfinite(x) else ""

    def write_csv(tmp: Path) -> None:
        with open_new(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(cols))
            cells = [
                v if isinstance(v, list) else v.tolist() if v.dtype.kind == "i" else [num(x) for x in v]
                for v in cols.values()
            ]
            w.writerows(zip(*cells))

    def write_parquet(tmp: Path) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({k: pa.array(v, from_pandas=True) for k, v in cols.items()})  # NaN -> null
        with open_new(tmp, "wb") as fh:
            pq.write_table(table, fh)

    if fmt not in TRACE_FORMATS:
        raise ValueError(f"trace: no format {fmt!r} (expected one of {', '.join(TRACE_FORMATS)})")
    return atomic_write(path, write_csv if fmt == "csv" else write_parquet)


def write_outputs(result: RunResult, out: str | os.PathLike, trace_format: str = "csv") -> tuple[Path, Path]:
    """Write ``summary.json`` and the trace (``trace.csv``, or ``trace.parquet``) into ``out`` (created), each
    atomically; the summary even when the trace cannot be written.

    Raises:
        OutputWriteError: one of them could not be written (the message names each one and why).
    """
    out = make_out_dir(Path(out))
    failed = []
    trace = out / TRACE_FORMATS[trace_format]
    for write in (lambda: write_trace(result, trace, trace_format), lambda: write_json(result.summary,
                                                                                       out / SUMMARY_FILE)):
        try:
            write()
        except OutputWriteError as exc:
            failed.append(str(exc))
    if failed:
        raise OutputWriteError("; ".join(failed))
    return out / SUMMARY_FILE, trace


class RunOutputs:
    """Where a run writes: checked before it starts (nothing changes on disk until :meth:`begin`), locked while
    it runs, written whole by :meth:`finish`.

    Raises:
        OutputPathError: a bad path (see :func:`~vservo_sim.files.check_out_dir`), a link or anything but a
            regular file where a file of ours goes, another run's lock, or (without ``overwrite``) an ``--out``
            that holds an earlier run's outputs.
    """

    def __init__(
        self, out: str | None, rrd: str | None, report: str | None = None, *, overwrite: bool = False,
        trace_format: str = "csv", figure_format: str = "png",
    ):  # fmt: skip
        self.trace_format, self.figure_format = trace_format, figure_format
        self.out = None if out is None else check_out_dir(out, "--out", create=False)
        if self.out is not None:
            for name in (LOCK_FILE, SUMMARY_FILE, *TRACE_FORMATS.values()):
                check_slot(self.out / name, "--out")
            OutputLock.check(self.out, "--out")
            earlier = [n for n in (SUMMARY_FILE, *TRACE_FORMATS.values()) if (self.out / n).exists()]
            if earlier and not overwrite:
                raise OutputPathError(
                    f"--out: {self.out} holds the outputs of an earlier run ({', '.join(earlier)}); give "
                    "--overwrite to replace them, or choose another folder"
                )
        self.report = None if report is None else check_out_dir(report, "--report", create=False)
        if self.report is not None:
            for name in (SUMMARY_FILE, figure_file("figure", figure_format)):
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
                    write_outputs(result, self.out, self.trace_format)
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
                    write_report(self.rrd, self.report, fmt=self.figure_format)
                except InputError as exc:  # a full disk, or a recording the report cannot read
                    failed.append(str(exc) if str(exc).startswith("--report") else f"--report: {exc}")
        if failed:
            raise OutputWriteError("; ".join(failed))
