"""The MuJoCo world of an eye-in-hand arm: scene, joint-velocity actuation, camera, ground-truth poses.

A scene file (``models/scenes/*.xml``) holds a body named ``target`` whose frame is the scenario's object
frame (``wMo``), the floor and the lights; the arm is added at run time (:mod:`vservo_sim.sim.arm_model`). The
world

- resets the arm to a joint configuration, or to the IK solution of a camera pose ``wMc``;
- steps physics at its own rate (``physics_dt``, e.g. 2 ms) and, for one control period, holds the
  commanded ``qdot``: each actuated joint has a position actuator tracking the integrated command and a
  velocity actuator tracking the command itself (models/make_ur5.py);
- renders the eye-in-hand camera (:class:`vservo_sim.sim.camera.OffscreenCamera`);
- gives the true camera and target poses at the same instant (``cMo_true``), for exact features.

The scene plumbing it shares with the cart's world is :class:`vservo_sim.sim.scene.EyeInHandScene`; this
module re-exports ``SceneError``, ``scene_path`` and ``SCENES_DIR`` from there.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from ..features.base import Feature
from ..features.shapes import SolidCylinder, SolidSphere
from ..geometry import inverse
from ..robots.arm import UR5_HOME, UR5_MJCF, Arm
from ..robots.description import ArmDescription
from .arm_model import add_arm, attach_mjcf
from .scene import SCENES_DIR, EyeInHandScene, SceneError, scene_path

__all__ = ["SceneError", "TargetMismatchError", "World", "SCENES_DIR", "scene_path"]

log = logging.getLogger(__name__)

#: Geometric tolerance (m, and unit-vector components) for the scene/scenario target check.
TARGET_TOL = 1e-6


class TargetMismatchError(SceneError):
    """The scene's target geoms do not match the scenario's primitives."""


class World(EyeInHandScene):
    """A scene with an eye-in-hand arm (an :class:`vservo_sim.sim.scene.EyeInHandScene`, whose arguments it
    takes).

    The arm is ``description`` (an :class:`vservo_sim.robots.description.ArmDescription`, built into the scene at
    base pose ``wMb``: :mod:`vservo_sim.sim.arm_model`), or else the shipped UR5 of ``models/ur5/ur5.xml`` (or the
    MJCF ``robot_mjcf`` names), attached to the scene at the world origin. A scene that already holds the arm's
    joints (one that includes the robot MJCF itself) is used as it is.
    """

    ROBOT_MJCF = UR5_MJCF

    def __init__(
        self,
        scene: str | Path | None = None,
        *,
        description: ArmDescription | None = None,
        wMb: np.ndarray | None = None,
        **kwargs,
    ) -> None:
        self.description = description
        self._wMb = np.eye(4) if wMb is None else np.asarray(wMb, dtype=float)
        if description is not None:
            kwargs.setdefault("camera", description.camera_frame)
        super().__init__(scene, **kwargs)

    def _load_model(self, fovy_deg: float | None) -> mujoco.MjModel:
        try:
            spec = mujoco.MjSpec.from_file(str(self.scene))
        except ValueError as exc:
            raise SceneError(f"MuJoCo cannot load {self.scene}: {' '.join(str(exc).split())}") from exc
        self._mark_moving_target(spec)
        if len(spec.joints) > 0:  # the scene includes its robot
            return self._compile(spec)
        if self.description is not None:
            add_arm(spec, self.description, self._wMb)
        else:
            attach_mjcf(spec, Path(self._robot_mjcf), self._wMb)
        return self._compile(spec)

    def _compile(self, spec: mujoco.MjSpec) -> mujoco.MjModel:
        try:
            return spec.compile()
        except ValueError as exc:
            msg = " ".join(str(exc).split())
            raise SceneError(f"MuJoCo cannot build {self.scene.name} with its arm: {msg}") from exc

    def _home(self) -> np.ndarray:
        """The shipped UR5's home pose; for any other arm the middle of its joint ranges."""
        if self.description is None and self.arm.nq == UR5_HOME.size:
            return UR5_HOME
        return self.arm.middle()

    # -- construction checks -----------------------------------------------------------------------------

    def _attach_robot(self, camera: str) -> None:
        if self.description is not None:
            d = self.description
            self.arm = Arm(model=d.model, camera_frame=camera, qdot_max=d.qdot_max, wMb=self._wMb)
        else:
            self.arm = Arm(self._robot_mjcf, camera_frame=camera)
        names = self.arm.joint_names
        joints = self._ids(mujoco.mjtObj.mjOBJ_JOINT, names)
        for name, jid in zip(names, joints, strict=True):
            if jid < 0:
                raise SceneError(f"scene {self.scene.name} lacks the arm joint {name!r}")
        pos, vel = self._actuator_ids(names)
        for name, ids in zip(names, zip(pos, vel, strict=True), strict=True):
            if min(ids) < 0:
                raise SceneError(f"scene {self.scene.name} lacks the actuators {name}_pos / {name}_vel")
        self._bind(joints, pos, vel)
        self._links = [int(self.model.jnt_bodyid[j]) for j in joints]

    def _link_bodies(self) -> list[int]:
        return self._links

    def check_targets(self, targets: Sequence[Feature]) -> None:
        """Check that the target body's geoms realise the scenario's primitives (cylinders and spheres).

        A cylinder target needs a cylinder geom of the same radius whose axis is the primitive's axis (and
        long enough to leave the image); a sphere target a sphere geom of the same centre and radius.
        Other primitives (points, lines, ...) are not checked.

        Raises:
            TargetMismatchError: naming the primitive that has no matching geom.
        """
        bid = self.model.body(self.target_body).id
        geoms = [g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] == bid]
        for feature in targets:
            for solid in feature.solids():  # a selection's (or a reduced sphere's) whole primitive
                if not isinstance(solid, SolidCylinder | SolidSphere):
                    continue
                if not any(self._geom_matches(g, solid) for g in geoms):
                    names = [self.model.geom(g).name for g in geoms]
                    raise TargetMismatchError(
                        f"scene {self.scene.name}: no geom of body {self.target_body!r} (geoms {names}) matches the "
                        f"scenario's {feature.describe()} (object frame)"
                    )

    def _geom_matches(self, g: int, solid: SolidCylinder | SolidSphere) -> bool:
        gtype, size = self.model.geom_type[g], self.model.geom_size[g]
        pos = self.model.geom_pos[g]
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, self.model.geom_quat[g])
        axis = R.reshape(3, 3)[:, 2]
        if isinstance(solid, SolidSphere):
            return (
                gtype == mujoco.mjtGeom.mjGEOM_SPHERE
                and abs(size[0] - solid.radius) < TARGET_TOL
                and np.allclose(pos, solid.center, atol=TARGET_TOL)
            )
        u = np.array(solid.direction)
        off = pos - np.array(solid.point)
        return (
            gtype == mujoco.mjtGeom.mjGEOM_CYLINDER
            and abs(size[0] - solid.radius) < TARGET_TOL
            and abs(abs(axis @ u) - 1.0) < TARGET_TOL
            and np.linalg.norm(off - (off @ u) * u) < TARGET_TOL
        )

    # -- reset and stepping ------------------------------------------------------------------------------

    def q_problem(self, q0: np.ndarray) -> str | None:
        """What makes ``q0`` no configuration of the arm (a wrong length, a joint outside its limits), or None."""
        q0 = np.asarray(q0, dtype=float).reshape(-1)
        if q0.shape != (self.arm.nq,):
            return f"q0 must have {self.arm.nq} joint values, got {q0.shape[0]}"
        lo, hi = self.arm.q_lower, self.arm.q_upper
        out = (q0 < lo) | (q0 > hi)
        if np.any(out):
            j = int(np.flatnonzero(out)[0])
            return (
                f"q0[{j}] = {q0[j]:.4f} rad is outside the limits [{lo[j]:.4f}, {hi[j]:.4f}] of joint "
                f"{self.arm.joint_names[j]}"
            )
        return None

    def reset(self, q0: np.ndarray) -> None:
        """Put the arm at rest at ``q0`` (time 0); a ValueError names a joint outside its limits."""
        problem = self.q_problem(q0)
        if problem is not None:
            raise ValueError(problem)
        self._reset_at(np.asarray(q0, dtype=float).reshape(-1))

    def reset_to_camera(self, wMc: np.ndarray, q_init: np.ndarray | None = None) -> np.ndarray:
        """Reset to the IK solution placing the camera at ``wMc``; returns that configuration.

        Raises:
            vservo_sim.robots.IKError: the pose is out of reach.
        """
        if q_init is None and self.description is None:
            q_init = self._home()  # the shipped UR5: its home pose first
        q0 = self.arm.ik(wMc, q_init)
        self.reset(q0)
        return q0

    def reset_to_cMo(self, cMo: np.ndarray, q_init: np.ndarray | None = None) -> np.ndarray:
        """Reset so that the target is seen at ``cMo``: the camera goes to ``wMc = wMo cMo^-1``."""
        return self.reset_to_camera(self.wMo @ inverse(cMo), q_init)

    def step(self, qdot: np.ndarray, duration: float) -> int:
        """Hold the joint velocity command ``qdot`` for ``duration`` seconds of physics; returns the steps taken.

        The position actuators track ``q_ref``, the command integrated at each physics step.
        """
        qdot = np.asarray(qdot, dtype=float).reshape(self.arm.nq)
        return self._hold(qdot, duration)

    def __enter__(self) -> World:
        return self
