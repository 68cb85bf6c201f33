"""Reading a recording back (:func:`summarize`, :func:`read_scalars`) and the ``vservo-sim replay`` command.

A recording is *complete* when it has Rerun's footer (the writer finished the file) and the run summary that
:meth:`~vservo_sim.record.Recorder.close` logs. A file cut short (a crash, a full disk, a copy interrupted)
or closed without a summary is read up to its last whole message, and replay says up to which iteration
it holds data. A file that is not a recording, or one written by a newer vservo-sim recording format or a
newer Rerun, is a :class:`~vservo_sim.errors.InputError`.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from ..errors import InputError
from .metadata import FORMAT, SUMMARY, WRITER

log = logging.getLogger(__package__)


@dataclass
class EntitySummary:
    """What one entity of a recording holds."""

    path: str
    #: rows on the timelines (one per logged step).
    rows: int = 0
    #: whether it also holds static data (logged once, valid at all times).
    static: bool = False
    timelines: set[str] = field(default_factory=set)
    components: set[str] = field(default_factory=set)


@dataclass
class RecordingSummary:
    """What a recording holds: its entities, timelines, iterations and final error norm."""

    path: Path
    entities: dict[str, EntitySummary]
    timelines: set[str]
    iterations: int
    final_error_norm: float | None
    scenario: str | None
    #: whether the file ends with Rerun's footer (the writer finished it).
    footer: bool = True
    #: the run summary logged by ``Recorder.close(summary)``, or None.
    run: dict[str, Any] | None = None
    #: the ``writer`` document (format and versions), or None (a recording from before it existed).
    writer: dict[str, Any] | None = None
    #: the largest iteration that the file holds data for, or None.
    last_iteration: int | None = None

    @property
    def problems(self) -> list[str]:
        """Why the recording is incomplete (empty when it is complete)."""
        out = []
        if not self.footer:
            out.append("no footer: the writer did not finish the file (cut short, or the process was killed)")
        if self.run is None:
            out.append("no run summary: the recorder was not closed with one")
        return out

    @property
    def complete(self) -> bool:
        return not self.problems

    @property
    def status(self) -> str | None:
        """The run's status from its summary (``converged``, ``interrupted``, ...), or None."""
        return None if self.run is None else self.run.get("status")


#: The first bytes of a Rerun file: the magic, then the writer's Rerun version (major, minor, patch, suffix).
_RRD_MAGIC = b"RRF2"


def _version(text: str) -> tuple[int, int]:
    major, minor = (text.split(".") + ["0"])[:2]
    return int(major), int("".join(c for c in minor if c.isdigit()) or 0)


def _check_header(p: Path) -> None:
    """A file that is not a Rerun recording, or one from a newer Rerun than this one reads: InputError."""
    with p.open("rb") as f:
        head = f.read(8)
    if len(head) < 8 or head[:4] != _RRD_MAGIC:
        raise InputError(f"not a Rerun recording: {p} (it does not start with Rerun's file header)")
    written, installed = (head[4], head[5]), _version(rr.__version__)
    if written > installed:
        raise InputError(
            f"{p} was written by Rerun {head[4]}.{head[5]}.{head[6]}, newer than the installed rerun-sdk "
            f"{rr.__version__}: install a newer rerun-sdk to read it"
        )


def open_recording(path: str | os.PathLike):
    """The chunk store of a recording, and whether the file has its footer.

    Raises:
        InputError: the file is missing, is not a Rerun recording, or comes from a newer Rerun.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"recording not found: {p}")
    _check_header(p)
    try:
        with warnings.catch_warnings():  # a file without a footer warns; we report it ourselves
            warnings.simplefilter("ignore")
            reader = rr.chunk.RrdReader(p)
            try:
                reader.store()
                footer = True
            except RuntimeError:
                footer = False
            return reader.stream().collect(), footer
    except (ValueError, OSError, RuntimeError) as exc:
        raise InputError(f"not a readable Rerun recording: {p} ({exc})") from exc


def _store(path: str | os.PathLike):
    return open_recording(path)[0]


def check_writer(p: Path, writer: dict[str, Any] | None) -> None:
    """A recording whose format is newer than this vservo-sim reads: InputError."""
    if writer is None:
        return
    from .. import __version__

    if int(writer.get("format", 0)) > FORMAT:
        raise InputError(
            f"{p} was written by vservo-sim {writer.get('vservo_sim', '?')} (recording format "
            f"{writer.get('format')}), newer than this vservo-sim {__version__} (format {FORMAT}): upgrade vservo-sim"
        )
    rerun = str(writer.get("rerun_sdk", "0.0"))
    if _version(rerun) > _version(rr.__version__):
        raise InputError(
            f"{p} was written with rerun-sdk {rerun}, newer than the installed {rr.__version__}: "
            "install a newer rerun-sdk to read it"
        )


def json_document(p: Path, entity: str, batch) -> dict[str, Any]:
    try:
        doc = json.loads(batch.column("TextDocument:text").to_pylist()[0][0])
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise InputError(f"{p}: the {entity} document is not JSON ({exc})") from exc
    if not isinstance(doc, dict):
        raise InputError(f"{p}: the {entity} document is not a JSON object")
    return doc


def read_scalars(path: str | os.PathLike, entity: str, timeline: str = "iteration") -> tuple[np.ndarray, np.ndarray]:
    """The series logged as ``rr.Scalars`` at ``entity``: its ``timeline`` values and its values, sorted."""
    entity = "/" + entity.strip("/")
    keys, vals = [], []
    for ch in _store(path).stream():
        if ch.entity_path != entity or ch.is_static:
            continue
        b = ch.to_record_batch()
        if "Scalars:scalars" not in b.schema.names:
            continue
        keys += b.column(timeline).cast("int64").to_pylist()
        vals += [v[0] for v in b.column("Scalars:scalars").to_pylist()]
    order = np.argsort(keys, kind="stable")
    return np.asarray(keys, dtype=np.int64)[order], np.asarray(vals, dtype=float)[order]


def summarize(path: str | os.PathLike) -> RecordingSummary:
    """Read a recording back: entity paths, row counts, timelines, iterations, final error norm, whether it
    is complete (footer and run summary) and up to which iteration it holds data.

    Raises:
        InputError: the file is missing, is not a Rerun recording, or was written by a newer recording
            format or a newer Rerun than this one reads.
    """
    p = Path(path)
    store, footer = open_recording(p)
    entities: dict[str, EntitySummary] = {}
    iterations: set[int] = set()
    last_norm: tuple[int, float] | None = None
    scenario = None
    docs: dict[str, dict[str, Any]] = {}
    for ch in store.stream():
        ep = ch.entity_path
        if ep.startswith("/__"):
            continue
        e = entities.setdefault(ep, EntitySummary(ep))
        if ch.is_static:
            e.static = True
        else:
            e.rows += ch.num_rows
        e.timelines |= set(ch.timeline_names)
        b = ch.to_record_batch()
        e.components |= {n for n in b.schema.names if ":" in n}
        if "iteration" in b.schema.names:
            it = b.column("iteration").to_pylist()
            iterations |= set(it)
            if ep == "/plots/error_norm" and "Scalars:scalars" in b.schema.names:
                for i, v in zip(it, b.column("Scalars:scalars").to_pylist()):
                    if last_norm is None or i >= last_norm[0]:
                        last_norm = (i, v[0])
        if ep == "/scenario" and "TextDocument:text" in b.schema.names:
            scenario = b.column("TextDocument:text").to_pylist()[0][0].splitlines()[0].lstrip("# ")
        if ep in (f"/{WRITER}", f"/{SUMMARY}") and ch.is_static:
            docs[ep[1:]] = json_document(p, ep[1:], b)
    check_writer(p, docs.get(WRITER))
    timelines = set().union(*(e.timelines for e in entities.values())) if entities else set()
    return RecordingSummary(
        p, entities, timelines, len(iterations), None if last_norm is None else last_norm[1], scenario,
        footer=footer, run=docs.get(SUMMARY), writer=docs.get(WRITER),
        last_iteration=max(iterations) if iterations else None,
    )  # fmt: skip


def incomplete_message(s: RecordingSummary) -> str:
    """One line: why the recording is incomplete and up to which iteration it holds data."""
    held = "no iteration" if s.last_iteration is None else f"data up to iteration {s.last_iteration}"
    return f"{s.path}: incomplete recording ({'; '.join(s.problems)}); it holds {held}"


def format_summary(s: RecordingSummary) -> str:
    """A plain-text report of a :class:`RecordingSummary`."""
    norm = "n/a" if s.final_error_norm is None else f"{s.final_error_norm:.6g}"
    out = [
        f"recording: {s.path} ({s.path.stat().st_size / 1e6:.2f} MB)",
        f"scenario: {s.scenario or 'unknown'}",
        f"complete: {'yes' if s.complete else 'no (' + '; '.join(s.problems) + ')'}",
        f"status: {s.status or 'unknown'}",
        f"timelines: {', '.join(sorted(s.timelines)) or 'none'}",
        f"iterations: {s.iterations}"
        + ("" if s.last_iteration is None else f" (data up to iteration {s.last_iteration})"),
        f"final error norm: {norm}",
    ]
    if s.run is not None:
        flat = {k: v for k, v in s.run.items() if v is None or isinstance(v, str | int | float | bool)}
        w = max((len(k) for k in flat), default=0)
        out.append("run summary:")
        out += [f"  {k:<{w}}  {'n/a' if v is None else v}" for k, v in flat.items()]
    out.append(f"entities ({len(s.entities)}):")
    width = max((len(p) for p in s.entities), default=0)
    for p in sorted(s.entities):
        e = s.entities[p]
        kinds = sorted({c.split(":")[0] for c in e.components})
        rows = f"{e.rows:6d} rows" if e.rows else "".rjust(11)
        out.append(f"  {p:<{width}}  {rows}  {'static' if e.static else '      '}  {', '.join(kinds)}")
    return "\n".join(out)


def cmd_replay(args) -> int:
    """``vservo-sim replay FILE [--report DIR] [--viewer]``: summarise a recording (and write its report:
    summary.json and figure.png, from the recording alone), or open it in the Rerun viewer.

    Returns 0 for a complete recording (whatever the run's status, ``interrupted`` included) and 1 for an
    incomplete one, after a line on stderr saying why and up to which iteration it holds data.

    Raises:
        InputError: see :func:`summarize`; ``--viewer`` without a display.
    """
    summary = summarize(args.rrd)
    if not getattr(args, "viewer", False):
        print(format_summary(summary))
        if getattr(args, "report", None):
            from ..report import write_report

            figure = write_report(args.rrd, args.report)
            print(f"report: {figure.parent / 'summary.json'}, {figure}")
        if not summary.complete:
            print(f"vservo-sim: {incomplete_message(summary)}", file=sys.stderr)
            return 1
        return 0
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise InputError(
            f"the Rerun viewer needs a display (DISPLAY and WAYLAND_DISPLAY are unset); "
            f"run `rerun {args.rrd}` on a machine with one, or drop --viewer for a summary"
        )
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    log.info("opening %s in the Rerun viewer (needs a display)", args.rrd)
    return subprocess.call([exe, str(args.rrd)])
