"""``vservo-sim linkage WHAT``: the virtual-linkage report of a scenario's features or a canonical example.

``WHAT`` is a scenario (a name in ``scenarios/`` or a path to a TOML file: ``L`` at ``s_d``, the scenario's
fixed motions) or else a canonical example of :mod:`vservo_sim.linkage.canonical` (``--examples`` lists them; write
``example:NAME`` for an example whose name is also a scenario's). ``--json`` prints the report as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import InputError
from ...geometry import DOF_NAMES
from ...linkage import canonical
from ...linkage.kernel import Linkage, analyse
from ...scenario.scenario import list_scenarios, load_scenario

__all__ = ["cmd_linkage", "resolve", "Subject", "render_text", "report_dict"]

EXAMPLE_PREFIX = "example:"


@dataclass(frozen=True, eq=False)
class Subject:
    """What is analysed: its origin, ``L`` at ``s_d``, row labels and allowed motions."""

    source: str  # "scenario" or "example"
    name: str
    title: str
    L: np.ndarray
    labels: list[str]
    allowed: np.ndarray | None
    at: np.ndarray | None
    path: str | None = None
    reference: str | None = None


def _is_path(what: str) -> bool:
    p = Path(what)
    return p.suffix == ".toml" or len(p.parts) > 1 or p.is_file()


def _from_scenario(what: str) -> Subject:
    s = load_scenario(what)  # a ScenarioError is an InputError
    L = s.L_desired()
    return Subject(
        source="scenario",
        name=s.name,
        title=s.description,
        L=np.asarray(L, dtype=float),
        labels=list(s.features.labels),
        allowed=s.allowed,
        at=None,
        path=_shown(Path(s.path)),
    )


def _shown(path: Path) -> str:
    """A path relative to the working directory when it lies below it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _from_example(name: str) -> Subject:
    task = canonical.get(name)
    r = task.build()
    labels = list(r.features.labels) if r.features is not None else [f"row{i}" for i in range(r.L.shape[0])]
    return Subject(
        source="example",
        name=task.name,
        title=task.summary,
        L=r.L,
        labels=labels,
        allowed=task.allowed,
        at=None if task.at is None else np.asarray(task.at, dtype=float),
        reference=task.reference,
    )


def _scenario_names() -> list[str]:
    return [n for n, _ in list_scenarios()]


def resolve(what: str) -> Subject:
    """The scenario (name or path) or canonical example named ``what``; scenarios first.

    Raises:
        InputError: no such scenario or example (the message lists the valid names), or an invalid scenario.
    """
    if what.startswith(EXAMPLE_PREFIX):
        name = what[len(EXAMPLE_PREFIX) :]
        if name not in canonical.EXAMPLES:
            raise InputError(f"no canonical example {name!r} (examples: {', '.join(canonical.names())})")
        return _from_example(name)
    scenarios = _scenario_names()
    if _is_path(what) or what in scenarios:
        return _from_scenario(what)
    if what in canonical.EXAMPLES:
        return _from_example(what)
    raise InputError(
        f"no scenario or canonical example named {what!r} "
        f"(scenarios: {', '.join(scenarios) or 'none'}; examples: {', '.join(canonical.names())})"
    )


def _point_for(subject: Subject, lk: Linkage) -> np.ndarray | None:
    """Where to show the kernel besides the origin: the subject's point, else the linkage's axis point or centre."""
    if subject.at is not None:
        return subject.at
    for p in (lk.axis_point, lk.centre):
        if p is not None and np.linalg.norm(p) > 1e-12:
            return np.where(np.abs(p) < 1e-12 * max(1.0, float(np.abs(p).max())), 0.0, p)
    return None


def analyse_subject(subject: Subject) -> Linkage:
    """The linkage of a resolved subject, with ``kernel_at`` at its report point."""
    lk = analyse(subject.L, allowed=subject.allowed)
    at = _point_for(subject, lk)
    return lk if at is None else analyse(subject.L, allowed=subject.allowed, at=at)


def _allowed_names(allowed: np.ndarray | None) -> str:
    if allowed is None:
        return "all six (vx, vy, vz, wx, wy, wz)"
    A = np.asarray(allowed, dtype=float)
    axes = [i for i in range(6) if np.any(np.abs(A[i]) > 0)]
    if A.shape[1] == len(axes) and np.allclose(np.abs(A[axes]).sum(axis=0), 1.0):
        return (
            ", ".join(DOF_NAMES[i] for i in axes)
            + f" ({', '.join(d for d in DOF_NAMES if DOF_NAMES.index(d) not in axes)} fixed)"
        )
    return f"the span of {A.shape[1]} given twists"


def _table(K: np.ndarray) -> list[str]:
    rows = ["      " + "".join(f"{d:>12}" for d in DOF_NAMES)]
    for j, col in enumerate(K.T):
        rows.append(f"  T{j + 1}: " + "".join(f"{(0.0 if abs(x) < 5e-13 else x):>12.5g}" for x in col))
    return rows


def render_text(subject: Subject, lk: Linkage) -> str:
    """The human-readable report."""
    where = f"scenario {subject.path}" if subject.source == "scenario" else f"canonical example, {subject.reference}"
    lines = [f"{subject.name} ({where}): {subject.title}"]
    lines.append(f"features: {len(subject.labels)} ({', '.join(subject.labels)})")
    lines.append(f"allowed camera motions: {_allowed_names(subject.allowed)}")
    lines.append("")
    lines.append(lk.describe())
    sv = " ".join(f"{x:.4g}" for x in lk.singular_values)
    lines.append(f"rank {lk.rank} of {lk.allowed_dim}; singular values (rows scaled to unit norm): {sv}")
    if lk.linkage_class:
        lines.append("kernel screws (v, omega) at the camera origin:")
        lines += _table(lk.kernel)
        if np.linalg.norm(lk.at) > 0:
            lines.append(f"the same screws at ({', '.join(f'{x:.4g}' for x in lk.at)}):")
            lines += _table(lk.kernel_at)
        lines.append("as screws:")
        lines += [f"  T{j + 1}: {s.describe()}" for j, s in enumerate(lk.screws)]
    return "\n".join(lines)


def report_dict(subject: Subject, lk: Linkage) -> dict[str, Any]:
    """The JSON report: the subject and :meth:`Linkage.to_dict`."""
    out: dict[str, Any] = {
        "source": subject.source,
        "what": subject.name,
        "title": subject.title,
        "path": subject.path,
        "reference": subject.reference,
        "labels": subject.labels,
        "L": [[float(x) for x in row] for row in subject.L],
        "allowed": None
        if subject.allowed is None
        else [[float(x) for x in col] for col in np.asarray(subject.allowed).T],
    }
    out.update(lk.to_dict())
    return out


def _examples_text() -> str:
    width = max(len(n) for n in canonical.names())
    rows = [f"{t.name:<{width}}  {t.expected:<12} {t.reference:<22} {t.summary}" for t in canonical.EXAMPLES.values()]
    return "\n".join(["canonical examples (name, linkage, paper, what):", *rows])


def cmd_linkage(args: argparse.Namespace) -> int:
    """Print the linkage report of ``args.what`` (or the example list with ``args.examples``)."""
    if getattr(args, "examples", False):
        if getattr(args, "json", False):
            data = [
                {"name": t.name, "expected": t.expected, "reference": t.reference, "summary": t.summary}
                for t in canonical.EXAMPLES.values()
            ]
            sys.stdout.write(json.dumps(data, indent=2) + "\n")
        else:
            sys.stdout.write(_examples_text() + "\n")
        return 0
    subject = resolve(args.what)
    lk = analyse_subject(subject)
    if getattr(args, "json", False):
        sys.stdout.write(json.dumps(report_dict(subject, lk), indent=2, allow_nan=False) + "\n")
    else:
        sys.stdout.write(render_text(subject, lk) + "\n")
    return 0
