"""A sweep's files: one Parquet part per finished chunk, the whole table, summary.json and the domain figure.

``DIR/parts/chunk-NNNNN.parquet`` is written as each chunk finishes (so an interrupted sweep keeps its rows and
``--resume`` runs only the missing chunks); ``DIR/runs.parquet`` is all parts sorted by run; ``summary.json``
counts the statuses (strict JSON: no NaN); ``domain.png`` shows the status of each run over the swept
parameters (matplotlib, Agg backend).

Every file is created new (``mkstemp`` in its folder, ``O_EXCL``: a link is never followed) and renamed into
place, whole or not at all; a link (or anything but a plain file) where a file of ours should be is refused.
Each part says in its Parquet schema metadata which sweep it belongs to (a hash of the settings), which chunk
and runs it holds, and a digest of its rows: :func:`read_part` checks all of it, so a part copied under another
name, from another sweep, truncated or altered is refused, naming the file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import stat
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from ..files import atomic_write, check_slot, figure_file, open_new
from .spec import SweepError

__all__ = [
    "write_part", "read_part", "done_chunks", "read_table", "write_table", "write_summary", "plot_domain",
    "write_file", "refuse_link", "safe_folder", "settings_hash", "FILES", "STATUS_COLORS",
]

STATUS_COLORS = {
    "converged": "#2ca02c", "max_iterations": "#ff7f0e", "lost": "#d62728", "diverged": "#9467bd", "error": "#000000",
}
#: The files of a sweep folder beside ``parts/`` (checked before the sweep starts: no link may stand there).
FILES = ("sweep.json", "runs.parquet", "summary.json", "domain.png", "domain.pdf", "domain.svg")
_META = b"vservo_sim.sweep"
_PART = re.compile(r"chunk-(\d{5,})\.parquet")
_TEMP = re.compile(r"\.chunk-\d{5,}\.parquet\.[^/]*\.tmp")


def _pa():
    import pyarrow as pa
    import pyarrow.parquet as pq

    return pa, pq


def refuse_link(path: Path) -> None:
    """Raise unless ``path`` is absent or a plain file (not a link, a folder, a FIFO, ...)."""
    check_slot(path, "sweep", SweepError)


def safe_folder(path: Path) -> Path:
    """``path`` as a folder of ours (created): refused when it is a link or not a folder."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        path.mkdir(parents=False, exist_ok=True)
        return path
    if stat.S_ISLNK(st.st_mode) or not stat.S_ISDIR(st.st_mode):
        raise SweepError(f"{path} is a link or not a folder where the sweep's folder should be: refused")
    return path


def write_file(path: Path, write: Callable[[IO[bytes]], Any]) -> Path:
    """``write(fh)`` into a new temporary file beside ``path`` (never through a link), then renamed onto
    ``path`` (:func:`vservo_sim.files.atomic_write`): it is its old self or whole. A link or a non-file at
    ``path`` is refused."""
    refuse_link(path)

    def fill(tmp: Path) -> None:
        with open_new(tmp, "wb") as fh:
            write(fh)

    return atomic_write(path, fill, "sweep")


def settings_hash(settings: dict[str, Any]) -> str:
    """The sweep's identity: a SHA-256 of its settings (canonical JSON)."""
    return hashlib.sha256(json.dumps(settings, sort_keys=True, allow_nan=False).encode()).hexdigest()


def _digest(columns: dict[str, list]) -> str:
    return hashlib.sha256(json.dumps(columns, sort_keys=True).encode()).hexdigest()


def write_part(out: Path, chunk_id: int, columns: dict[str, list], sweep_id: str):
    """``parts/chunk-NNNNN.parquet`` with its identity in the schema metadata (sweep, chunk, runs, rows' digest);
    returns the rows as a pyarrow table (as :func:`read_part` reads them back)."""
    pa, pq = _pa()
    parts = safe_folder(out / "parts")
    runs = columns["run"]
    table = pa.table(columns)
    meta = {"sweep": sweep_id, "chunk": chunk_id, "runs": [runs[0], runs[-1] + 1] if runs else [0, 0],
            "digest": _digest(table.to_pydict())}
    tagged = table.replace_schema_metadata({_META: json.dumps(meta).encode()})
    write_file(parts / f"chunk-{chunk_id:05d}.parquet", lambda fh: pq.write_table(tagged, fh))
    return table


def _part_files(out: Path) -> dict[int, Path]:
    """The parts in ``DIR/parts`` by chunk id; a stale temporary file of ours is removed, anything else refused."""
    parts = out / "parts"
    if not os.path.lexists(parts):
        return {}
    safe_folder(parts)
    found: dict[int, Path] = {}
    for p in sorted(parts.iterdir()):
        m = _PART.fullmatch(p.name)
        if m is None and _TEMP.fullmatch(p.name) and p.is_file() and not p.is_symlink():
            p.unlink()  # a chunk cut by a kill while it was written
            continue
        if m is None:
            raise SweepError(f"{p}: not a part of a sweep (expected parts/chunk-NNNNN.parquet): refused")
        refuse_link(p)
        found[int(m.group(1))] = p
    return found


def done_chunks(out: Path) -> dict[int, Path]:
    """The chunk ids that have a part, with its file (names checked, see :func:`read_part` for the content)."""
    return _part_files(out)


def read_part(path: Path, sweep_id: str, chunk_id: int, runs: range):
    """A part as a pyarrow table, checked: readable, of this sweep, of this chunk, holding exactly ``runs``, rows
    unaltered. Raises SweepError naming the file otherwise."""
    pa, pq = _pa()
    refuse_link(path)
    try:
        table = pq.read_table(path)
        meta = json.loads((table.schema.metadata or {})[_META])
        table = table.replace_schema_metadata(None)
        cols = table.to_pydict()
        digest = _digest(cols)
    except (OSError, KeyError, ValueError, TypeError, OverflowError, pa.ArrowException) as exc:
        raise SweepError(f"{path}: not a readable part of a sweep ({type(exc).__name__}): refused") from None
    if not isinstance(meta, dict) or meta.get("sweep") != sweep_id:
        raise SweepError(f"{path}: a part of another sweep (other settings): refused")
    if meta.get("chunk") != chunk_id or meta.get("runs") != [runs.start, runs.stop]:
        raise SweepError(f"{path}: holds chunk {meta.get('chunk')} (runs {meta.get('runs')}), not chunk {chunk_id}: "
                         "refused")
    if cols.get("run") != list(runs) or digest != meta.get("digest"):
        raise SweepError(f"{path}: its rows were altered (they do not match its digest): refused")
    return table


def read_table(tables: list):
    """The checked parts as one pyarrow table sorted by run."""
    pa, _ = _pa()
    return pa.concat_tables(tables).sort_by("run")


def write_table(out: Path, table) -> Path:
    _, pq = _pa()
    return write_file(out / "runs.parquet", lambda fh: pq.write_table(table, fh))


def _finite(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_summary(out: Path, table, info: dict[str, Any]) -> dict[str, Any]:
    """summary.json: the sweep's settings (``info``), the counts per status and per parameter value."""
    cols = table.to_pydict()
    status = cols["status"]
    n = len(status)
    conv = [i for i, s in enumerate(status) if s == "converged"]
    counts = Counter(status)
    summary: dict[str, Any] = dict(info)
    summary.update(
        runs=n,
        status_counts=dict(sorted(counts.items())),
        converged_fraction=(len(conv) / n) if n else None,
        iterations_of_converged={
            "median": _finite(sorted(cols["iterations"][i] for i in conv)[len(conv) // 2]) if conv else None,
            "max": max((cols["iterations"][i] for i in conv), default=None),
        },
        cond_max_overall=_finite(max(cols["cond_max"], default=float("nan"))),
    )
    reached = cols.get("reached_desired_pose")
    if reached and any(r is not None for r in reached):  # ground truth: converged to the desired pose, or elsewhere
        summary["reached_desired_pose_fraction"] = sum(r is True for r in reached) / n
        summary["converged_elsewhere"] = sum(r is False for r, s in zip(reached, status) if s == "converged")
    else:  # no desired pose (the desired given as s alone)
        summary["reached_desired_pose_fraction"] = summary["converged_elsewhere"] = None
    if "interaction" in cols:
        by: dict[str, dict[str, int]] = {}
        for m, s in zip(cols["interaction"], status):
            by.setdefault(m, Counter())[s] += 1
        summary["status_by_interaction"] = {m: dict(sorted(c.items())) for m, c in sorted(by.items())}
    text = json.dumps(summary, indent=2, allow_nan=False, default=_finite) + "\n"
    write_file(out / "summary.json", lambda fh: fh.write(text.encode()))
    return summary


def plot_domain(out: Path, table, params: list[str], title: str, fmt: str = "png") -> Path:
    """domain.png (``.pdf``, ``.svg``: ``fmt``): each run's status over the first two swept numeric parameters
    (or one, against a categorical parameter such as the interaction choice, or against the iterations). The
    legend's markers are drawn at a fixed, readable size, whatever the size of the plotted ones; it sits outside
    the axes, over no run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = table.to_pydict()
    numeric = [p for p in params if p != "interaction"]
    fig, ax = plt.subplots(figsize=(8.2, 5.0), dpi=110)
    if len(numeric) >= 2:
        x, y, xl, yl = cols[numeric[0]], cols[numeric[1]], numeric[0], numeric[1]
    elif numeric and "interaction" in cols:
        cats = sorted(set(cols["interaction"]))
        x, y, xl, yl = cols[numeric[0]], [cats.index(c) for c in cols["interaction"]], numeric[0], "interaction"
        ax.set_yticks(range(len(cats)), cats)
    elif numeric:
        x, y, xl, yl = cols[numeric[0]], cols["iterations"], numeric[0], "iterations"
    else:
        cats = sorted(set(cols["interaction"]))
        x, y, xl, yl = [cats.index(c) for c in cols["interaction"]], cols["iterations"], "interaction", "iterations"
        ax.set_xticks(range(len(cats)), cats)
    size = max(3.0, min(60.0, 30000.0 / max(len(x), 1)))  # points^2: a grid's cells about touch
    for st, color in STATUS_COLORS.items():
        idx = [i for i, s in enumerate(cols["status"]) if s == st]
        if idx:
            ax.scatter([x[i] for i in idx], [y[i] for i in idx], s=size, c=color, label=f"{st} ({len(idx)})",
                       marker="s", linewidths=0)
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    ax.set_title(title)
    leg = ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, title="status", markerscale=1.0,
                    frameon=False, handletextpad=0.4, borderaxespad=0.0)  # fmt: skip
    for handle in leg.legend_handles:
        handle.set_sizes([64.0])  # points^2: a square 8 pt wide, its colour readable
    fig.tight_layout()
    try:
        return write_file(out / figure_file("domain", fmt), lambda fh: fig.savefig(fh, format=fmt))
    finally:
        plt.close(fig)
