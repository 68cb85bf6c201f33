"""``write_report``: summary.json and figure.png of a run, from its recording alone or from data in memory."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..app.outputs import check_out_dir
from ..record.metadata import strict_json
from ..record.replay import summarize
from .data import RunData
from .figure import save_figure
from .reading import read_run


def _atomic(path: Path, write) -> None:
    """``write(tmp)`` then rename onto ``path``: a reader never sees a half-written file."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp makes it private; a report is for reading
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _out_dir(out_dir: str | os.PathLike) -> Path:
    return check_out_dir(out_dir, "--report")


def write_run_report(data: RunData, out_dir: str | os.PathLike, summary: dict | None = None) -> Path:
    """Write ``summary.json`` (``summary``, else ``data.summary``) and ``figure.png`` into ``out_dir``.

    Returns:
        The path of figure.png.

    Raises:
        InputError: ``out_dir`` is a file or cannot be created.
    """
    out = _out_dir(out_dir)
    doc = summary if summary is not None else data.summary
    if doc is not None:
        text = strict_json(doc) + "\n"
        _atomic(out / "summary.json", lambda p: p.write_text(text))
    figure = out / "figure.png"
    _atomic(figure, lambda p: save_figure(data, p))
    return figure


def write_report(
    recording: str | os.PathLike, out_dir: str | os.PathLike, transitions: list[tuple[int, str]] | None = None
) -> Path:
    """The report of a recording, from the recording alone: ``summary.json`` and ``figure.png`` in ``out_dir``.

    summary.json is the run summary stored in the recording; a recording without one (an incomplete file)
    gets what the data say (iterations held, final error norm), with ``"status": null`` and the reasons
    under ``"incomplete"``.

    Args:
        recording: a ``.rrd`` file written by ``vservo-sim run --rrd``.
        out_dir: the folder to write into (created).
        transitions: ``(iteration, name)`` of phase or task changes to mark; None reads the recording's.

    Returns:
        The path of figure.png.

    Raises:
        InputError: the recording is missing, not a recording or from a newer version, or ``out_dir`` is bad.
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
    return write_run_report(data, out_dir, summary)


__all__ = ["write_report", "write_run_report"]
