"""``vservo-sim list``: the shipped scenarios, and the arms a scenario names in ``[arm] model``."""

from __future__ import annotations

import sys
from pathlib import Path

from ...scenario.scenario import list_scenarios

__all__ = ["cmd_list"]


def cmd_list(args) -> int:
    """``vservo-sim list``: one line per shipped scenario, ``name  description``; then those of
    ``scenarios/robots/`` (``robots/NAME``); then one line per nameable arm, ``name  joints  URDF`` (docs/robots.md)."""
    items = list_scenarios()
    arms = list_scenarios("robots")
    width = max((len(n) for n, _ in items + arms), default=0)
    for name, desc in items:
        sys.stdout.write(f"{name:<{width}}  {desc}\n")
    sys.stdout.write("\nthe paper's tasks on other arms (make robots, docs/robots.md):\n")
    for name, desc in arms:
        sys.stdout.write(f"{name:<{width}}  {desc}\n")
    sys.stdout.write("\narms for [arm] model (example-robot-data; or a .urdf / MJCF .xml path):\n")
    for name, joints, source in arm_table():
        sys.stdout.write(f"{name:<{width}}  {joints} joints  {source}\n")
    return 0


def arm_table() -> list[tuple[str, int | str, str]]:
    """``(name, joint count, URDF)`` of each arm of :data:`vservo_sim.robots.description.NAMED_ARMS`; the count
    is ``"?"`` (and the source says why) where example-robot-data is missing."""
    from ...errors import InputError  # Pinocchio: only for this listing
    from ...robots.description import NAMED_ARMS, load_description

    rows: list[tuple[str, int | str, str]] = []
    for name, named in NAMED_ARMS.items():
        try:
            rows.append((name, load_description(name, Path(".")).nq, named.urdf))
        except InputError as exc:
            rows.append((name, "?", str(exc)))
    return rows
