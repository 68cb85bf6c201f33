"""A sweep's files: one Parquet part per finished chunk, the whole table, summary.json and the domain figure.

``DIR/parts/chunk-NNNNN.parquet`` is written as each chunk finishes (so an interrupted sweep keeps its rows and
``--resume`` runs only the missing chunks); ``DIR/runs.parquet`` is all parts sorted by run; ``summary.json``
counts the statuses (strict JSON: no NaN); ``domain.png`` shows the status of each run over the swept
parameters (matplotlib, Agg backend).
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

__all__ = ["write_part", "done_chunks", "read_table", "write_table", "write_summary", "plot_domain", "STATUS_COLORS"]

STATUS_COLORS = {
    "converged": "#2ca02c", "max_iterations": "#ff7f0e", "lost": "#d62728", "diverged": "#9467bd", "error": "#000000",
}


def _pa():
    import pyarrow as pa
    import pyarrow.parquet as pq

    return pa, pq


def write_part(out: Path, chunk_id: int, columns: dict[str, list]) -> None:
    pa, pq = _pa()
    parts = out / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    tmp = parts / f"chunk-{chunk_id:05d}.parquet.tmp"
    pq.write_table(pa.table(columns), tmp)
    tmp.replace(parts / f"chunk-{chunk_id:05d}.parquet")  # a part is there whole or not at all


def done_chunks(out: Path) -> set[int]:
    return {int(p.stem.split("-")[1]) for p in (out / "parts").glob("chunk-*.parquet")}


def read_table(out: Path):
    """All finished parts as one pyarrow table sorted by run."""
    pa, pq = _pa()
    files = sorted((out / "parts").glob("chunk-*.parquet"))
    table = pa.concat_tables([pq.read_table(f) for f in files])
    return table.sort_by("run")


def write_table(out: Path, table) -> Path:
    _, pq = _pa()
    path = out / "runs.parquet"
    pq.write_table(table, path)
    return path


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
    if "interaction" in cols:
        by: dict[str, dict[str, int]] = {}
        for m, s in zip(cols["interaction"], status):
            by.setdefault(m, Counter())[s] += 1
        summary["status_by_interaction"] = {m: dict(sorted(c.items())) for m, c in sorted(by.items())}
    text = json.dumps(summary, indent=2, allow_nan=False, default=_finite)
    (out / "summary.json").write_text(text + "\n")
    return summary


def plot_domain(out: Path, table, params: list[str], title: str) -> Path:
    """domain.png: each run's status over the first two swept numeric parameters (or one, against a
    categorical parameter such as the interaction choice, or against the iterations)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = table.to_pydict()
    numeric = [p for p in params if p != "interaction"]
    fig, ax = plt.subplots(figsize=(7.0, 5.0), dpi=110)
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
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = out / "domain.png"
    fig.savefig(path)
    plt.close(fig)
    return path
