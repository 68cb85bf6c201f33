"""The MuJoCo world of an eye-in-hand arm: scene, joint-velocity actuation, camera, ground-truth poses.

A scene file (``models/scenes/*.xml``) includes the robot MJCF and holds a body named ``target`` whose
frame is the scenario's object frame (``wMo``). The world

- resets the arm to a joint configuration, or to the IK solution of a camera pose ``wMc``;
- steps physics at its own rate (``physics_dt``, e.g. 2 ms) and, for one control period, holds the
  commanded ``qdot``: each actuated joint has a position actuator tracking the integrated command and a
  velocity actuator tracking the command itself (models/make_ur5.py);
- renders the eye-in-hand camera (:class:`vservo_sim.sim.camera.OffscreenCamera`);
- gives the true camera and target poses at the same instant (``cMo_true``), for exact features.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from ..features.base import Feature  # noqa: E402
from ..geometry import inverse  # noqa: E402
from ..robots.arm import UR5_HOME, UR5_MJCF, Arm  # noqa: E402
from .camera import OffscreenCamera  # noqa: E402

__all__ = ["SceneError", "TargetMismatchError", "World", "SCENES_DIR", "scene_path"]

log = logging.getLogger(__name__)

#: Where the scene files live.
SCENES_DIR = Path(__file__).resolve().parents[2] / "models" / "scenes"
#: Geometric tolerance (m, and unit-vector components) for the scene/scenario target check.
TARGET_TOL = 1e-6


class SceneError(ValueError):
    """The scene file cannot be used (missing, no camera, no target body, wrong joints, ...)."""


class TargetMismatchError(SceneError):
    """The scene's target geoms do not match the scenario's primitives."""


def scene_path(name_or_path: str | Path) -> Path:
    """A scene by name (``"ur5_cylinder"`` -> ``models/scenes/ur5_cylinder.xml``) or by path, absolute."""
    p = Path(name_or_path)
    if p.suffix != ".xml":
        p = SCENES_DIR / f"{p.name}.xml"
    p = p.resolve()  # MuJoCo resolves <include> meshes wrongly from a relative main path
    if not p.is_file():
        known = sorted(f.stem for f in SCENES_DIR.glob("*.xml"))
        raise SceneError(f"no scene file {p} (scenes in {SCENES_DIR}: {known})")
    return p


class World:
    """A scene with an eye-in-hand arm.

    Args:
        scene: scene name or path (see :func:`scene_path`).
        width, height: image size (px).
        fovy_deg: the camera's vertical field of view; default: the model's.
        physics_dt: physics time step (s); default: the scene's ``<option timestep>``.
        camera: name of the MuJoCo camera (and of the vision-frame site of the arm).
        target_body: name of the body holding the target (its frame is the object frame).
        robot_mjcf: the robot's own MJCF, for the Pinocchio model (must be what the scene includes).
    """

    def __init__(
        self,
        scene: str | Path,
        *,
        width: int = 640,
        height: int = 480,
        fovy_deg: float | None = None,
        physics_dt: float | None = None,
        camera: str = "camera",
        target_body: str = "target",
        robot_mjcf: str | Path = UR5_MJCF,
    ) -> None:
        self.scene = scene_path(scene)
        try:
            self.model = mujoco.MjModel.from_xml_path(str(self.scene))
        except ValueError as exc:
            raise SceneError(f"MuJoCo cannot load {self.scene}: {exc}") from exc
        self.data = mujoco.MjData(self.model)
        if physics_dt is not None:
            if not physics_dt > 0:
                raise SceneError(f"physics_dt must be positive, got {physics_dt}")
            self.model.opt.timestep = float(physics_dt)
        self.arm = Arm(robot_mjcf, camera_frame=camera)
        self._joint_qpos, self._joint_dof = self._arm_joints()
        self._pos_act, self._vel_act = self._actuators()
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, target_body) < 0:
            raise SceneError(f"scene {self.scene.name} has no body named {target_body!r} (the target)")
        self.target_body = target_body
        cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam_id < 0:
            raise SceneError(f"scene {self.scene.name} has no camera named {camera!r}")
        if fovy_deg is not None:
            self.model.cam_fovy[cam_id] = float(fovy_deg)
        self.camera = OffscreenCamera(self.model, cam_id, width, height)
        self._site = self.model.site(camera).id
        self._q_ref = np.zeros(self.arm.nq)
        self.reset(UR5_HOME if self.arm.nq == UR5_HOME.size else np.zeros(self.arm.nq))

    # -- construction checks -----------------------------------------------------------------------------

    def _arm_joints(self) -> tuple[np.ndarray, np.ndarray]:
        adr_q, adr_v = [], []
        for name in self.arm.joint_names:
            jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise SceneError(f"scene {self.scene.name} lacks the arm joint {name!r}")
            adr_q.append(self.model.jnt_qposadr[jid])
            adr_v.append(self.model.jnt_dofadr[jid])
        return np.array(adr_q), np.array(adr_v)

    def _actuators(self) -> tuple[np.ndarray, np.ndarray]:
        pos, vel = [], []
        for name in self.arm.joint_names:
            ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}_{k}") for k in ("pos", "vel")]
            if min(ids) < 0:
                raise SceneError(f"scene {self.scene.name} lacks the actuators {name}_pos / {name}_vel")
            pos.append(ids[0])
            vel.append(ids[1])
        return np.array(pos), np.array(vel)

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
            base = getattr(feature, "base", feature)
            kind = getattr(base, "kind", "")
            if kind not in ("cylinder", "sphere"):
                continue
            if not any(self._geom_matches(g, base) for g in geoms):
                names = [self.model.geom(g).name for g in geoms]
                raise TargetMismatchError(
                    f"scene {self.scene.name}: no geom of body {self.target_body!r} (geoms {names}) matches the "
                    f"scenario's {base.describe()} (object frame)"
                )

    def _geom_matches(self, g: int, base: Feature) -> bool:
        gtype, size = self.model.geom_type[g], self.model.geom_size[g]
        pos = self.model.geom_pos[g]
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, self.model.geom_quat[g])
        axis = R.reshape(3, 3)[:, 2]
        if base.kind == "sphere":
            return (
                gtype == mujoco.mjtGeom.mjGEOM_SPHERE
                and abs(size[0] - base.radius) < TARGET_TOL
                and np.allclose(pos, base.center, atol=TARGET_TOL)
            )
        u = base.direction
        off = pos - base.point
        return (
            gtype == mujoco.mjtGeom.mjGEOM_CYLINDER
            and abs(size[0] - base.radius) < TARGET_TOL
            and abs(abs(axis @ u) - 1.0) < TARGET_TOL
            and np.linalg.norm(off - (off @ u) * u) < TARGET_TOL
        )

    # -- state -------------------------------------------------------------------------------------------

    @property
    def dt_physics(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self._joint_qpos].copy()

    @property
    def qdot(self) -> np.ndarray:
        return self.data.qvel[self._joint_dof].copy()

    @property
    def wMc(self) -> np.ndarray:
        """The camera (vision frame) pose in the world, from the simulator (the camera site)."""
        M = np.eye(4)
        M[:3, :3] = self.data.site_xmat[self._site].reshape(3, 3)
        M[:3, 3] = self.data.site_xpos[self._site]
        return M

    @property
    def wMo(self) -> np.ndarray:
        """The target (object frame) pose in the world, from the simulator."""
        bid = self.model.body(self.target_body).id
        M = np.eye(4)
        M[:3, :3] = self.data.xmat[bid].reshape(3, 3)
        M[:3, 3] = self.data.xpos[bid]
        return M

    def link_poses(self) -> dict[str, np.ndarray]:
        """World poses (4x4) of the arm's moving bodies, base to flange, then the camera (for recording)."""
        out: dict[str, np.ndarray] = {}
        for name in self.arm.joint_names:
            bid = int(self.model.jnt_bodyid[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)])
            M = np.eye(4)
            M[:3, :3] = self.data.xmat[bid].reshape(3, 3)
            M[:3, 3] = self.data.xpos[bid]
            out[self.model.body(bid).name] = M
        out["camera"] = self.wMc
        return out

    @property
    def cMo_true(self) -> np.ndarray:
        """Ground truth ``cMo`` at this instant: for exact features and metrics, never for vision-based control."""
        return inverse(self.wMc) @ self.wMo

    # -- reset and stepping ------------------------------------------------------------------------------

    def reset(self, q0: np.ndarray) -> None:
        """Put the arm at rest at ``q0`` (time 0)."""
        q0 = np.asarray(q0, dtype=float).reshape(-1)
        if q0.shape != (self.arm.nq,):
            raise ValueError(f"q0 must have {self.arm.nq} joint values, got {q0.shape[0]}")
        out = (q0 < self.arm.q_lower) | (q0 > self.arm.q_upper)
        if np.any(out):
            j = int(np.flatnonzero(out)[0])
            raise ValueError(f"q0[{j}] = {q0[j]:.4f} rad is outside the limits of joint {self.arm.joint_names[j]}")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._joint_qpos] = q0
        self._q_ref = q0.copy()
        self._command(np.zeros(self.arm.nq))
        mujoco.mj_forward(self.model, self.data)

    def reset_to_camera(self, wMc: np.ndarray, q_init: np.ndarray | None = None) -> np.ndarray:
        """Reset to the IK solution placing the camera at ``wMc``; returns that configuration.

        Raises:
            vservo_sim.robots.IKError: the pose is out of reach.
        """
        q0 = self.arm.ik(wMc, q_init)
        self.reset(q0)
        return q0

    def reset_to_cMo(self, cMo: np.ndarray, q_init: np.ndarray | None = None) -> np.ndarray:
        """Reset so that the target is seen at ``cMo``: the camera goes to ``wMc = wMo cMo^-1``."""
        return self.reset_to_camera(self.wMo @ inverse(cMo), q_init)

    def _command(self, qdot: np.ndarray) -> None:
        self.data.ctrl[self._pos_act] = self._q_ref
        self.data.ctrl[self._vel_act] = qdot

    def step(self, qdot: np.ndarray, duration: float) -> int:
        """Hold the joint velocity command ``qdot`` for ``duration`` seconds of physics; returns the steps taken.

        The position actuators track ``q_ref``, the command integrated at each physics step.
        """
        qdot = np.asarray(qdot, dtype=float).reshape(self.arm.nq)
        n = max(1, int(round(duration / self.dt_physics)))
        h = self.dt_physics
        for _ in range(n):
            self._q_ref = self._q_ref + qdot * h
            self._command(qdot)
            mujoco.mj_step(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)  # poses (and the render) of the state mj_step ended in
        return n

    def render(self) -> np.ndarray:
        """The camera's RGB image now, ``(H, W, 3)`` uint8."""
        return self.camera.rgb(self.data)

    def close(self) -> None:
        self.camera.close()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
