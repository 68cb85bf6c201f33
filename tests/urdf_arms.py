"""Pinocchio models of example-robot-data arms, straight from their URDFs, with a camera frame on the last arm
link: what the joint-space mapping is tested on without a scene or a renderer (tests/test_redundancy.py)."""

from __future__ import annotations

import sysconfig
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from vservo_sim.robots._kinematics import frame_jacobian_dq

#: example-robot-data's robots folder (a cmeel package: data only, under site-packages).
ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"

#: name -> (URDF under ROBOTS, the gripper joints, held at their lower limit and left out of the arm)
URDFS = {
    "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2")),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", ()),
    "so100": ("so_arm_description/urdf/so100.urdf", ("gripper",)),
}


@dataclass
class UrdfArm:
    """An arm's joints (the URDF's, grippers out), their limits, and the camera Jacobian (LOCAL frame of
    ``camera``) over them. ``q`` counts the arm joints only; the grippers stay at ``q_fixed``."""

    name: str
    model: pin.Model
    fid: int
    active: np.ndarray  #: the arm joints' indices in the model's q (every joint here is one-dimensional)
    q_fixed: np.ndarray  #: the model's full q, whose active entries q replaces
    data: pin.Data = field(init=False)

    def __post_init__(self) -> None:
        self.data = self.model.createData()

    @property
    def nq(self) -> int:
        return int(self.active.size)

    @property
    def joint_names(self) -> list[str]:
        return [self.model.names[int(i) + 1] for i in self.active]

    @property
    def q_lower(self) -> np.ndarray:
        return np.array(self.model.lowerPositionLimit)[self.active]

    @property
    def q_upper(self) -> np.ndarray:
        return np.array(self.model.upperPositionLimit)[self.active]

    @property
    def qdot_max(self) -> np.ndarray:
        return np.array(self.model.velocityLimit)[self.active]

    def q_mid(self) -> np.ndarray:
        return 0.5 * (self.q_lower + self.q_upper)

    def _full(self, q: np.ndarray) -> np.ndarray:
        full = self.q_fixed.copy()
        full[self.active] = q
        return full

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        J = pin.computeFrameJacobian(self.model, self.data, self._full(q), self.fid, pin.LOCAL)
        return np.array(J)[:, self.active]

    def jacobian_dq(self, q: np.ndarray) -> np.ndarray:
        dJ = frame_jacobian_dq(self.model, self.data, self._full(q), self.fid)
        return dJ[self.active][:, :, self.active]

    def camera_pose(self, q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, self._full(q))
        return np.array(self.data.oMf[self.fid].homogeneous)


def urdf_arm(name: str, offset: float = 0.05) -> UrdfArm:
    """``name``'s arm with a frame ``camera`` on the last arm joint's link, ``offset`` m along its z axis (the
    vision frame: z forward along the link's z)."""
    path, locked = URDFS[name]
    model = pin.buildModelFromUrdf(str(ROBOTS / path))
    assert model.nq == model.nv == model.njoints - 1, f"{name}: one-dimensional joints expected"
    names = [model.names[j] for j in range(1, model.njoints)]
    active = np.array([i for i, n in enumerate(names) if n not in locked])
    last = int(active[-1]) + 1
    frame = pin.Frame("camera", last, pin.SE3(np.eye(3), np.array([0.0, 0.0, offset])), pin.FrameType.OP_FRAME)
    fid = model.addFrame(frame)
    return UrdfArm(name, model, fid, active, np.array(model.lowerPositionLimit))
