"""Entity paths and names shared by the static scene, the worker and the blueprint."""

from __future__ import annotations

import rerun as rr

#: Names of the components of a camera screw ``T_S = (v, omega)`` (Eq. 3).
TWIST_LABELS = ("vx", "vy", "vz", "wx", "wy", "wz")
#: Length (m) of the axes drawn at the camera and at each robot link.
AXIS_LENGTH = 0.08
#: The camera's pinhole entity: image, border and drawn features live under it.
IMAGE = "world/camera/image"


def _entity_part(name: str) -> str:
    """``name`` as entity path parts: split at ``/``, each part escaped."""
    return "/".join(rr.escape_entity_path_part(p) for p in str(name).split("/") if p)


#: Phase or task transitions: a text row (its name) at the iteration where each begins.
PHASE = "phase"
