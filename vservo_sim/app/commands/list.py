"""``vservo-sim list``: the shipped scenarios."""

from __future__ import annotations

import sys

from ...scenario.scenario import list_scenarios

__all__ = ["cmd_list"]


def cmd_list(args) -> int:
    """``vservo-sim list``: one line per shipped scenario, ``name  description``."""
    items = list_scenarios()
    width = max((len(n) for n, _ in items), default=0)
    for name, desc in items:
        sys.stdout.write(f"{name:<{width}}  {desc}\n")
    return 0
