"""Entity paths and names shared by the static scene, the worker, the blueprint and the readers (the one home
of every entity path of a recording; the package docstring says what each holds)."""

from __future__ import annotations

import rerun as rr

#: Names of the components of a camera screw ``T_S = (v, omega)`` (Eq. 3).
TWIST_LABELS = ("vx", "vy", "vz", "wx", "wy", "wz")
#: Length (m) of the axes drawn at the camera and at each robot link.
AXIS_LENGTH = 0.08
#: The scenario's description (static markdown: its first line is the scenario's name).
SCENARIO = "scenario"
#: The writer's versions and the run summary given to ``close`` (static JSON documents, :mod:`.metadata`).
WRITER_ENTITY, SUMMARY_ENTITY = "writer", "summary"
#: The 3D scene: its view coordinates, the targets (``targets/<k>_<kind>``), the camera and the robot.
WORLD = "world"
TARGETS = "world/targets"
#: The camera pose ``wMc`` (with its axes), its initial pose and the path of its centre.
CAMERA, CAMERA_START, CAMERA_PATH = "world/camera", "world/camera_start", "world/camera_path"
#: The camera's pinhole entity: image, border and drawn features live under it.
IMAGE = "world/camera/image"
#: The robot's link frames (``robot/<link>``), its stick figure, its joints and the path of its first link.
ROBOT = "world/robot"
SKELETON, JOINTS, BASE_PATH = "world/robot/skeleton", "world/robot/joints", "world/robot/base_path"
#: The scene's fixed surroundings (floor, walls): their boxes for the viewer, and as a JSON document
#: (``{"boxes": [{name, kind, centre, half_sizes, R}]}``, :func:`vservo_sim.sim.room.room_boxes`) for the report.
ROOM, ROOM_DOCUMENT = "world/room", "world/room/geometry"
#: The time series: ``s_i - s_di`` per label, ``||s - s_d||``, ``T_S`` per component, the extra scalars
#: (``qdot/<j>``, ``cond_J``, ...), and ``s - s_true`` per label.
ERROR, ERROR_NORM, T_S_SERIES = "plots/error", "plots/error_norm", "plots/T_S"
EXTRA, QDOT, COND_J = "plots/extra", "plots/extra/qdot", "plots/extra/cond_J"
MEASUREMENT_ERROR = "plots/measurement_error"
#: The 3D terms estimated on-line (``task.terms = "estimated"``): extra scalars named
#: ``terms/<label>/estimated`` and ``terms/<label>/true`` (:func:`terms_scalar`), under ``plots/extra/terms``.
TERMS_NAME = "terms"
TERMS = f"{EXTRA}/{TERMS_NAME}"


def terms_scalar(label: str, which: str) -> str:
    """The extra scalar's name (under :data:`EXTRA`) of an estimated 3D term ``label``: ``which`` is
    ``"estimated"`` or ``"true"`` (the ground truth)."""
    return f"{TERMS_NAME}/{label}/{which}"


def _entity_part(name: str) -> str:
    """``name`` as entity path parts: split at ``/``, each part escaped."""
    return "/".join(rr.escape_entity_path_part(p) for p in str(name).split("/") if p)


#: Phase or task transitions: a text row (its name) at the iteration where each begins.
PHASE = "phase"
