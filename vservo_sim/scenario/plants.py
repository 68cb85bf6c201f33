"""Which plant runs a scenario: one static table of lazily imported factories, keyed by ``robot``.

``PLANT_FACTORIES[robot]`` is ``"module:function"``; the function builds the plant from a validated
:class:`~vservo_sim.scenario.scenario.Scenario`. Nothing registers itself on import: a robot exists when it is in this
table, and its simulator is imported only when a scenario asks for it. The table is read from the schema's
robots (``vservo_sim.scenario.schema.ROBOT_TABLE``), so that the ``robot`` choices and the plants are one list.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from ..errors import InputError
from ..sim.plant import Plant
from .scenario import Scenario, ScenarioError
from .schema import ROBOT_TABLE

__all__ = ["PLANT_FACTORIES", "PlantFactory", "PlantUnavailable", "plant_factory", "make_plant"]

PlantFactory = Callable[[Scenario], Plant]
#: robot name -> "module:function" building its plant from a scenario.
PLANT_FACTORIES: dict[str, str] = {r.name: r.plant for r in ROBOT_TABLE}


class PlantUnavailable(InputError):
    """A robot that no plant builds, or whose simulator module cannot be imported (the message says which)."""


def plant_factory(robot: str) -> PlantFactory:
    """The factory of ``robot``, imported now.

    Raises:
        PlantUnavailable: ``robot`` is not in :data:`PLANT_FACTORIES` (the message lists every robot), or its
            module fails to import (the message gives the import error).
    """
    target = PLANT_FACTORIES.get(robot)
    if target is None:
        raise PlantUnavailable(f"robot: unknown robot {robot!r} (robots: {', '.join(sorted(PLANT_FACTORIES))})")
    module, _, name = target.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise PlantUnavailable(
            f"robot: the plant of {robot!r} ({target}) cannot be loaded: {exc}; run the scenario with --ideal"
        ) from exc


def make_plant(sc: Scenario, *, ideal: bool = False) -> Plant:
    """The plant for ``sc.robot`` (or the ideal camera when ``ideal``).

    Raises:
        PlantUnavailable: see :func:`plant_factory`.
        ScenarioError: the plant refuses the scenario's sections (a bad scene, q0, ...).
    """
    robot = "ideal" if ideal else sc.robot
    if robot != "ideal" and sc.spec.task.visibility_band_px is not None:
        raise ScenarioError(
            f"{sc.path}: task.visibility_band_px: features weighted by their place in the image run on the ideal "
            f"camera only (run it with --ideal); the trackers of robot = {robot!r} do not weight their features"
        )
    try:
        return plant_factory(robot)(sc)
    except PlantUnavailable as exc:
        raise PlantUnavailable(f"{sc.path}: {exc}") from exc.__cause__
    except ScenarioError:
        raise
