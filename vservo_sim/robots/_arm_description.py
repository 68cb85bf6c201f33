"""What an arm's description gives: the Pinocchio model of its chain with the camera frame, the links to draw, the
joint velocity limits (:class:`ArmDescription`), and the error a bad description raises. Read from URDF by
:mod:`.description`, from MJCF by :mod:`.mjcf_description`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InputError

__all__ = ["ArmDescription", "DescriptionError", "LinkGeom", "DEFAULT_VELOCITY"]

#: Joint velocity limit (rad/s, m/s) used where the description gives none.
DEFAULT_VELOCITY = 1.0


class DescriptionError(InputError):
    """The arm description cannot be used: the message names the key (``arm.model``, ``arm.camera_link``)."""


@dataclass(frozen=True)
class LinkGeom:
    """A shape to draw, fixed to joint ``joint`` of the reduced model at ``placement`` (joint frame).

    ``kind`` is ``mesh`` (``mesh`` a file, ``size`` its scale), ``box`` (half sizes), ``cylinder`` (radius,
    half length, along z), ``sphere`` (radius) or ``capsule`` (radius, half length, along z).
    """

    link: str
    joint: int
    placement: np.ndarray
    kind: str
    size: tuple[float, ...]
    mesh: Path | None = None


@dataclass
class ArmDescription:
    """A camera-carrying arm read from a URDF: the Pinocchio model of its chain, with a frame ``camera`` at the
    mount (vision frame: z forward, x right, y down), the links to draw, and the joint velocity limits."""

    name: str
    source: Path
    model: pin.Model
    camera_frame: str
    camera_link: str
    qdot_max: np.ndarray
    geoms: list[LinkGeom] = field(default_factory=list)
    #: per joint of the reduced model (1..n): the name of the link it moves (the MuJoCo body's name)
    link_names: list[str] = field(default_factory=list)
    #: the links of the chain (every link the camera may be mounted on)
    chain_links: list[str] = field(default_factory=list)
    #: an MJCF arm: its file (MuJoCo attaches it as it is) and the camera's pose in its link's frame
    mjcf: Path | None = None
    mount: np.ndarray | None = None

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def joint_names(self) -> list[str]:
        return [self.model.names[j] for j in range(1, self.model.njoints)]
