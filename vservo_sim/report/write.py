"""``write_report``: summary.json and figure.png of a run, from its recording alone or from data in memory.

A report is whole or absent (:func:`vservo_sim.files.atomic_write_all`): both files are written to new
temporary files in the folder first (never through a link), then renamed into place; an interruption (SIGINT)
or a failure leaves neither.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import OutputWriteError
from ..files import SUMMARY_FILE, atomic_write_all, check_out_dir, check_slot, figure_file, json_text
from ..record.reader import summarize
from .data import RunData
from .figure import save_figure
from .reading import read_run

__all__ = ["write_report", "write_run_report"]


def _out_dir(out_dir: str | os.PathLike) -> Path:
    return check_out_dir(out_dir, "--report")


def write_run_report(
    data: RunData, out_dir: str | os.PathLike, summary: dict | None = None, fmt: str = "png"
) -> Path:
    """Write ``summary.json`` (``summary``, else ``data.summary``) and ``figure.png`` (``figure.pdf``,
    ``figure.svg``: ``fmt``) into ``out_dir``, both or neither.

    Returns:
        The path of the figure.

    Raises:
        OutputPathError: ``out_dir`` is a file or cannot be created, or a link or folder is where a file goes.
        OutputWriteError: a file could not be written (a full disk): neither is then in place.
    """
    out = _out_dir(out_dir)
    doc = summary if summary is not None else data.summary
    figure, js = out / figure_file("figure", fmt), out / SUMMARY_FILE
    writes = {}
    if doc is not None:
        try:
            text = json_text(doc) + "\n"
        except TypeError as exc:
            raise OutputWriteError(f"cannot write {js}: {exc}") from exc
        writes[js] = lambda tmp: tmp.write_text(text)
    writes[figure] = lambda tmp: save_figure(data, tmp, fmt)
    for path in writes:
        check_slot(path, "--report")
    atomic_write_all(writes)
    return figure


def write_report(
    recording: str | os.PathLike, out_dir: str | os.PathLike, transitions: list[tuple[int, str]] | None = None,
    fmt: str = "png",
) -> Path:
    """The report of a recording, from the recording alone: ``summary.json`` and ``figure.png`` in ``out_dir``.

    summary.json is the run summary stored in the recording; a recording without one (an incomplete file)
    gets what the data say (iterations held, final error norm), with ``"status": null`` and the reasons
    under ``"incomplete"``. A run that ended before its first period is drawn with what it holds.

    Args:
        recording: a ``.rrd`` file written by ``vservo-sim run --rrd``.
        out_dir: the folder to write into (created).
        transitions: ``(iteration, name)`` of phase or task changes to mark; None reads the recording's.
        fmt: the figure's format: ``png``, ``pdf`` or ``svg``.

    Returns:
        The path of the figure.

    Raises:
        InputError: the recording is missing, not a recording of vservo-sim or from a newer version, or
            ``out_dir`` is bad; OutputWriteError: see :func:`write_run_report`.
    """
    info = summarize(recording)
    data = read_run(recording, transitions)
    summary = info.run
    if summary is None:
        summary = {
            "scenario": info.scenario, "status": None, "incomplete": info.problems,
            "last_iteration": info.last_iteration, "final_error_norm": info.final_error_norm,
        }  # fmt: skip
    data.summary = summary
    return write_run_report(data, out_dir, summary, fmt)
