"""The scenario file's schema: every table and key, declared once, in typed models that refuse unknown keys.

A scenario file (docs/scenarios.md) is validated against :class:`ScenarioFile` before anything is built:
pydantic v2 with ``extra="forbid"`` at every depth, finite numbers in stated ranges, and discriminated unions on
``type`` / ``law``. :func:`error_text` turns a validation error into one line that names the key path and, for an
unknown key, the closest valid one: ``task.lamda: unknown key (did you mean task.lambda?)``.

The robot plants read their sections (``[arm]``, ``[cart]``, ``[camera]``) from these validated objects.
``vservo-sim schema`` prints :func:`json_schema`, for editors that complete and check TOML as it is typed.

One idea a module: :mod:`vservo_sim.values` (the value types: numbers in ranges, vectors, flags, ``Section``),
:mod:`.targets` (the ``[[targets]]`` tables: the union of the target models the feature modules declare),
:mod:`.models` (every other table, down from ``ScenarioFile``, and the robots' table ``ROBOT_TABLE``),
:mod:`.errors` (a validation error as one line), :mod:`.docs` (the JSON Schema and the docs' key table), and
:mod:`.introspect` (reading the models' annotations, for the last two).
"""

from .docs import DOCS_BEGIN, DOCS_END, json_schema, key_paths, markdown_keys, update_docs
from .errors import error_text
from .models import (
    MAX_ITERATIONS,
    ROBOT_TABLE,
    ROBOTS,
    ArmSection,
    CameraSection,
    CartSection,
    CircleMotion,
    ConstantMotion,
    Desired,
    Dof,
    EdgeMetrics,
    Feedforward,
    JointsPhase,
    KernelSecondary,
    Limits,
    Perturbations,
    Phase,
    PhaseMetrics,
    PhaseStop,
    Pose,
    Robot,
    ScenarioFile,
    ScrewSecondary,
    Secondary,
    SinusoidMotion,
    Start,
    Stop,
    TargetMotion,
    Task,
    TrajectorySecondary,
    VisualPhase,
    WallMetrics,
)
from .targets import TARGET_MODELS, Target, TargetModel

__all__ = [
    "MAX_ITERATIONS",
    "ROBOTS",
    "ROBOT_TABLE",
    "Robot",
    "ScenarioFile",
    "ArmSection",
    "CartSection",
    "CameraSection",
    "error_text",
    "json_schema",
    "key_paths",
    "markdown_keys",
    "update_docs",
    "DOCS_BEGIN",
    "DOCS_END",
    "Pose",
    "Start",
    "Desired",
    "Stop",
    "Task",
    "Secondary",
    "TrajectorySecondary",
    "ScrewSecondary",
    "KernelSecondary",
    "Limits",
    "Feedforward",
    "Dof",
    "TargetMotion",
    "CircleMotion",
    "ConstantMotion",
    "SinusoidMotion",
    "Perturbations",
    "Phase",
    "PhaseStop",
    "PhaseMetrics",
    "WallMetrics",
    "EdgeMetrics",
    "VisualPhase",
    "JointsPhase",
    "Target",
    "TargetModel",
    "TARGET_MODELS",
]
