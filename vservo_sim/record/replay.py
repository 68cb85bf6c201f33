"""Reading a recording back (:func:`summarize`, :func:`read_scalars`) and the ``vservo-sim replay`` command."""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr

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


def _store(path: str | os.PathLike):
    from ..errors import UserError

    p = Path(path)
    if not p.is_file():
        raise UserError(f"recording not found: {p}")
    try:
        return rr.chunk.RrdReader(p).stream().collect()
    except (ValueError, OSError, RuntimeError) as exc:
        raise UserError(f"not a readable Rerun recording: {p} ({exc})") from exc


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
    """Read a recording back: entity paths, row counts, timelines, number of iterations, final error norm."""
    store = _store(path)
    entities: dict[str, EntitySummary] = {}
    iterations: set[int] = set()
    last_norm: tuple[int, float] | None = None
    scenario = None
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
    timelines = set().union(*(e.timelines for e in entities.values())) if entities else set()
    return RecordingSummary(
        Path(path), entities, timelines, len(iterations), None if last_norm is None else last_norm[1], scenario
    )


def format_summary(s: RecordingSummary) -> str:
    """A plain-text report of a :class:`RecordingSummary`."""
    norm = "n/a" if s.final_error_norm is None else f"{s.final_error_norm:.6g}"
    out = [
        f"recording: {s.path} ({s.path.stat().st_size / 1e6:.2f} MB)",
        f"scenario: {s.scenario or 'unknown'}",
        f"timelines: {', '.join(sorted(s.timelines)) or 'none'}",
        f"iterations: {s.iterations}",
        f"final error norm: {norm}",
        f"entities ({len(s.entities)}):",
    ]
    width = max((len(p) for p in s.entities), default=0)
    for p in sorted(s.entities):
        e = s.entities[p]
        kinds = sorted({c.split(":")[0] for c in e.components})
        rows = f"{e.rows:6d} rows" if e.rows else "".rjust(11)
        out.append(f"  {p:<{width}}  {rows}  {'static' if e.static else '      '}  {', '.join(kinds)}")
    return "\n".join(out)


def cmd_replay(args) -> int:
    """``vservo-sim replay FILE [--viewer]``: summarise a recording, or open it in the Rerun viewer."""
    from ..errors import UserError

    summary = summarize(args.rrd)
    if not getattr(args, "viewer", False):
        print(format_summary(summary))
        return 0
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UserError(
            f"the Rerun viewer needs a display (DISPLAY and WAYLAND_DISPLAY are unset); "
            f"run `rerun {args.rrd}` on a machine with one, or drop --viewer for a summary"
        )
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    log.info("opening %s in the Rerun viewer (needs a display)", args.rrd)
    return subprocess.call([exe, str(args.rrd)])
