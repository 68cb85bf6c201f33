"""A MuJoCo scene with an eye-in-hand camera and a target body: what the arms' and the cart's worlds share.

A scene file (``models/scenes/*.xml``) holds a body (``target``) whose frame is the scenario's object frame,
and the robot: the cart's scenes include its MJCF; an arm's scenes hold only the targets, floor and lights, and
the arm is added at run time (:mod:`vservo_sim.sim.arm_model`). The robot's camera is both a MuJoCo
``<camera>`` (for rendering) and a ``<site>`` of the same name in the vision frame (z forward, x right, y down).
Each actuated joint ``j`` has a position actuator ``j_pos`` tracking a reference configuration ``q_ref`` and a
velocity actuator ``j_vel`` tracking its rate. :class:`EyeInHandScene` loads the scene, finds the camera and the
target, reads the simulated joints, integrates ``q_ref`` over a control period, renders and gives the ground-truth
poses (``cMo_true``).
Robot-specific worlds (:class:`vservo_sim.sim.world.World`, :class:`vservo_sim.sim.cart.CartWorld`) attach
their kinematic model, joints and actuators in :meth:`EyeInHandScene._attach_robot`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import ClassVar

import mujoco
import numpy as np

from ..errors import InputError
from ..geometry import inverse
from ..resources import SCENES_DIR
from .camera import OffscreenCamera

__all__ = ["SceneError", "EyeInHandScene", "SCENES_DIR", "scene_path", "scene_from"]


class SceneError(InputError):
    """The scene file cannot be used (missing, no camera, no target body, wrong joints, ...)."""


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


def scene_from(name_or_path: str | Path, folder: Path) -> str | Path:
    """A scene as a file names it: a name is kept (see :func:`scene_path`), a relative path (``.xml``) is taken
    from ``folder`` (the scenario file's), not from the current folder."""
    p = Path(name_or_path)
    return Path(folder) / p if p.suffix == ".xml" and not p.is_absolute() else name_or_path


def image_settings(camera, defaults: dict[str, float]) -> dict[str, float]:
    """``width``, ``height``, ``fovy_deg`` for a world: the scenario's ``[camera]`` (``vservo_sim.scenario.schema.
    CameraSection``, or None) where it gives them, the robot's ``defaults`` elsewhere."""
    out = dict(defaults)
    if camera is not None:
        out.update({k: getattr(camera, k) for k in out if getattr(camera, k) is not None})
    return {"width": int(out["width"]), "height": int(out["height"]), "fovy_deg": float(out["fovy_deg"])}


class EyeInHandScene(ABC):
    """A loaded scene: camera, target body, the robot's joints and actuators, ground-truth poses.

    Args:
        scene: scene name or path (see :func:`scene_path`).
        width, height: image size (px).
        fovy_deg: the camera's vertical field of view; default: the model's.
        physics_dt: physics time step (s); default: the scene's ``<option timestep>``.
        camera: name of the MuJoCo camera (and of the vision-frame site of the robot).
        target_body: name of the body holding the target (its frame is the object frame).
        robot_mjcf: the robot's own MJCF, for its kinematic model (what the scene includes); default
            :attr:`ROBOT_MJCF`.
        moving_target: make the target body a mocap body (loaded through ``mujoco.MjSpec``), so that
            :meth:`place_target` can move it along a path (the scenario's ``[target_motion]``).

    The world starts at rest at :meth:`_home`.

    Raises:
        SceneError: no such scene, MuJoCo cannot load it, a bad ``physics_dt``, no target body or camera.
    """

    #: How construction errors name the target body.
    _target_role = "the target"
    #: The robot's own MJCF, unless the constructor names another.
    ROBOT_MJCF: ClassVar[Path]
    #: The scene loaded when none is named; None: one must be named.
    DEFAULT_SCENE: ClassVar[str | None] = None

    def __init__(
        self,
        scene: str | Path | None = None,
        *,
        width: int = 640,
        height: int = 480,
        fovy_deg: float | None = None,
        physics_dt: float | None = None,
        camera: str = "camera",
        target_body: str = "target",
        robot_mjcf: str | Path | None = None,
        moving_target: bool = False,
    ) -> None:
        scene = self.DEFAULT_SCENE if scene is None else scene
        if scene is None:
            raise SceneError(f"{type(self).__name__} needs a scene (scenes in {SCENES_DIR})")
        self._robot_mjcf = self.ROBOT_MJCF if robot_mjcf is None else robot_mjcf
        self.scene = scene_path(scene)
        self._moving_target, self._target_name = bool(moving_target), target_body
        self.model = self._load_model(fovy_deg)
        self.data = mujoco.MjData(self.model)
        if physics_dt is not None:
            if not physics_dt > 0:
                raise SceneError(f"physics_dt must be positive, got {physics_dt}")
            self.model.opt.timestep = float(physics_dt)
        self._attach_robot(camera)
        self._target = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, target_body)
        if self._target < 0:
            raise SceneError(f"scene {self.scene.name} has no body named {target_body!r} ({self._target_role})")
        self.target_body = target_body
        cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam_id < 0:
            raise SceneError(f"scene {self.scene.name} has no camera named {camera!r}")
        if fovy_deg is not None:
            self.model.cam_fovy[cam_id] = float(fovy_deg)
        self.camera = OffscreenCamera(self.model, cam_id, width, height)
        self._site = self.model.site(camera).id
        self._links_named: tuple[tuple[str, ...], np.ndarray] | None = None  # link_poses' names and body ids
        self._mocap = int(self.model.body_mocapid[self._target])
        self.reset(self._home())

    def _mark_moving_target(self, spec: mujoco.MjSpec) -> None:
        """With ``moving_target``, make the target body of ``spec`` a mocap body (it must be a child of the world)."""
        if not self._moving_target:
            return
        body = spec.body(self._target_name)
        if body is None:
            raise SceneError(f"scene {self.scene.name} has no body named {self._target_name!r} ({self._target_role})")
        if body.parent.name != "world":
            raise SceneError(
                f"scene {self.scene.name}: the body {self._target_name!r} must be a child of the world body to move "
                f"([target_motion]), not of {body.parent.name!r}"
            )
        body.mocap = True

    # -- what a robot world provides ---------------------------------------------------------------------

    def _load_model(self, fovy_deg: float | None) -> mujoco.MjModel:
        """The compiled scene (a world whose scene lacks its robot composes the two here, and a moving target is
        made a mocap body: :meth:`_mark_moving_target`); raise SceneError."""
        try:
            if not self._moving_target:
                return mujoco.MjModel.from_xml_path(str(self.scene))
            spec = mujoco.MjSpec.from_file(str(self.scene))
            self._mark_moving_target(spec)
            return spec.compile()
        except ValueError as exc:
            raise SceneError(f"MuJoCo cannot load {self.scene}: {exc}") from exc

    @abstractmethod
    def _attach_robot(self, camera: str) -> None:
        """Build the robot's kinematic model (camera frame ``camera``), then :meth:`_bind`; raise SceneError."""

    @abstractmethod
    def _home(self) -> np.ndarray:
        """The configuration a new world starts at."""

    @abstractmethod
    def reset(self, q0: np.ndarray) -> None:
        """Put the robot at rest at ``q0`` (time 0)."""

    @abstractmethod
    def _link_bodies(self) -> list[int]:
        """Ids of the robot bodies :meth:`link_poses` reports, base first."""

    # -- construction helpers ----------------------------------------------------------------------------

    def _ids(self, obj: mujoco.mjtObj, names: Sequence[str]) -> list[int]:
        """MuJoCo ids of ``names`` (-1 where missing)."""
        return [mujoco.mj_name2id(self.model, obj, name) for name in names]

    def _actuator_ids(self, joints: Sequence[str]) -> tuple[list[int], list[int]]:
        """Ids of the ``<joint>_pos`` and ``<joint>_vel`` actuators (-1 where missing)."""
        return tuple(self._ids(mujoco.mjtObj.mjOBJ_ACTUATOR, [f"{j}_{k}" for j in joints]) for k in ("pos", "vel"))

    def _bind(self, joint_ids: Sequence[int], pos_act: Sequence[int], vel_act: Sequence[int]) -> None:
        """Record where the controlled joints live in ``qpos`` / ``qvel`` and their actuators (ids checked)."""
        self._qadr = np.array([self.model.jnt_qposadr[i] for i in joint_ids])
        self._vadr = np.array([self.model.jnt_dofadr[i] for i in joint_ids])
        self._pos_act, self._vel_act = np.array(pos_act), np.array(vel_act)
        self.q_ref = np.zeros(len(joint_ids))

    # -- state -------------------------------------------------------------------------------------------

    @property
    def dt_physics(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        """The controlled joints' positions now."""
        return self.data.qpos[self._qadr].copy()

    @property
    def qdot(self) -> np.ndarray:
        return self.data.qvel[self._vadr].copy()

    def _body_pose(self, bid: int) -> np.ndarray:
        M = np.eye(4)
        M[:3, :3] = self.data.xmat[bid].reshape(3, 3)
        M[:3, 3] = self.data.xpos[bid]
        return M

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
        return self._body_pose(self._target)

    @property
    def cMo_true(self) -> np.ndarray:
        """Ground truth ``cMo`` at this instant: for exact features and metrics, never for vision-based control."""
        return inverse(self.wMc) @ self.wMo

    @property
    def moving_target(self) -> bool:
        """Whether the target is a mocap body that :meth:`place_target` moves."""
        return self._mocap >= 0

    def place_target(self, wMo: np.ndarray) -> None:
        """Move the target (a mocap body, ``moving_target=True``) to the world pose ``wMo``, kinematics updated."""
        if self._mocap < 0:
            raise ValueError(f"the target of scene {self.scene.name} does not move: build the world with moving_target")
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(wMo[:3, :3]).reshape(9))
        self.data.mocap_pos[self._mocap] = wMo[:3, 3]
        self.data.mocap_quat[self._mocap] = quat
        mujoco.mj_forward(self.model, self.data)

    def link_poses(self) -> dict[str, np.ndarray]:
        """World poses (4x4) of the robot's bodies, base first, then the camera (for recording)."""
        if self._links_named is None:  # the names and ids, once: model.body() builds an accessor per call
            ids = list(self._link_bodies())
            self._links_named = ((*(self.model.body(b).name for b in ids), "camera"), np.array(ids, dtype=int))
        names, ids = self._links_named
        poses = np.zeros((len(names), 4, 4))
        poses[:, 3, 3] = 1.0
        poses[:-1, :3, :3] = self.data.xmat[ids].reshape(-1, 3, 3)
        poses[:-1, :3, 3] = self.data.xpos[ids]
        poses[-1] = self.wMc
        return dict(zip(names, poses))

    # -- reset and stepping ------------------------------------------------------------------------------

    def _reset_at(self, q0: np.ndarray) -> None:
        """Put the robot at rest at ``q0`` (already checked), time 0, the reference at ``q0``."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qadr] = q0
        self.q_ref = q0.copy()
        self.data.ctrl[self._pos_act] = self.q_ref
        self.data.ctrl[self._vel_act] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def _hold(
        self,
        rate: Callable[[np.ndarray], np.ndarray] | np.ndarray,
        duration: float,
        after_step: Callable[[], bool] | None = None,
    ) -> int:
        """Advance ``duration`` s of physics; returns the steps taken.

        At each physics step of length ``h`` the joint rate is ``qd = rate(q_ref)`` (or ``rate`` itself, an
        array: a rate held over the period, whose actuator commands are then computed once); the reference
        moves by ``qd h``, the position actuators track it and the velocity actuators track ``qd``.
        ``after_step()``, if given, runs after each step; when it returns True the period ends there (e.g. on a
        collision).
        """
        h = self.dt_physics
        n = max(1, int(round(duration / h)))
        model, data, ctrl, pos, vel = self.model, self.data, self.data.ctrl, self._pos_act, self._vel_act
        held = not callable(rate)
        if held:
            qd = np.asarray(rate, dtype=float)
            qd_h = qd * h
            ctrl[vel] = qd
        for i in range(n):
            if not held:
                qd = rate(self.q_ref)
                qd_h = qd * h
                ctrl[vel] = qd
            self.q_ref = self.q_ref + qd_h
            ctrl[pos] = self.q_ref
            mujoco.mj_step(model, data)
            if after_step is not None and after_step():
                n = i + 1
                break
        mujoco.mj_forward(self.model, self.data)  # poses (and the render) of the state mj_step ended in
        return n

    def render(self) -> np.ndarray:
        """The camera's RGB image now, ``(H, W, 3)`` uint8."""
        return self.camera.rgb(self.data)

    def close(self) -> None:
        self.camera.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
