"""Pinocchio models of example-robot-data arms, straight from their URDFs, with a camera frame on the last arm
link: what the joint-space mapping is tested on without a scene or a renderer (tests/test_redundancy.py,
studies/joint_space.py)."""

from __future__ import annotations

import sysconfig
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from vservo_sim.robots._dls import ResolvedRate, RobotCommand, resolve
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


def command(arm: UrdfArm, rate: ResolvedRate, q, T_S, dt=None, W=None) -> RobotCommand:
    """The arm's command for ``T_S`` at ``q``: :func:`vservo_sim.robots._dls.resolve`, as ``Arm.velocity`` calls it."""
    return resolve(rate, arm.jacobian(q), T_S, q, arm.q_lower, arm.q_upper, arm.qdot_max, arm.joint_names, dt, W,
                   dJ=lambda: arm.jacobian_dq(q))  # fmt: skip


def closest_to_limits(arm: UrdfArm, q: np.ndarray) -> float:
    """The closest approach of ``q`` to a joint limit, as a fraction of that joint's range."""
    lo, hi = arm.q_lower, arm.q_upper
    return float(np.min(np.minimum(q - lo, hi - q) / (hi - lo)))


def periodic_run(
    arm: UrdfArm, rate: ResolvedRate, q0: np.ndarray, periods: int, seed: int = 0, dt: float = 0.04
) -> tuple[str, float, float, int]:
    """Ideal kinematics (``q += qdot dt``) under a periodic camera twist (two harmonics of a 4 s period, seeded
    amplitudes up to 0.1 m/s and 0.4 rad/s): the final status, the closest approach to a limit (fraction of the
    range), the largest cond(J) and the periods run."""
    rng = np.random.default_rng(seed)
    scale = np.array([0.1, 0.1, 0.1, 0.4, 0.4, 0.4])
    A, B = rng.uniform(-1, 1, 6) * scale, rng.uniform(-1, 1, 6) * scale
    q, closest, cond = q0.copy(), 1.0, 0.0
    for k in range(periods):
        w = 2 * np.pi * k * dt / 4.0
        cmd = command(arm, rate, q, A * np.sin(w) + B * np.sin(2 * w), dt)
        cond = max(cond, cmd.cond)
        if cmd.status != "ok":
            return cmd.status, closest, cond, k
        q = q + cmd.qdot * dt
        closest = min(closest, closest_to_limits(arm, q))
    return "ok", closest, cond, periods
