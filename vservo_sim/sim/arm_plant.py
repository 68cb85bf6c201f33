"""The arm plant: the loop closed on rendered images (docs/design.md, "one control period"), on the shipped UR5
or on the arm ``[arm] model`` names (docs/robots.md).

Each control period (the scenario's ``task.dt``, the camera period):

- ``observe()`` renders the eye-in-hand camera, and the vision tracker measures ``s`` from the RGB image
  only; the simulator's poses give ``cMo_true`` and the exact ``s_true`` of the same instant (ground
  truth, labelled, for the extraction error and the recording): :class:`vservo_sim.sim.vision_plant.VisionPlant`;
- ``apply(T_S)`` maps the camera twist to joint velocities through the Pinocchio camera Jacobian
  (:meth:`vservo_sim.robots.Arm.velocity`) and holds them for one period of physics.

Scenario sections read here, as the schema validated them (``vservo_sim.scenario.schema.ArmSection``, all
optional): ``[camera]`` width, height, fovy_deg; ``[arm]`` model, camera_link, camera_mount, base (the arm and its
camera: :func:`arm_description`), scene (models/scenes/<scene>.xml, default from the target), q0 (one angle per
joint; default: IK of [start] cMo), physics_dt, joint_margin; cond_stop, joint_limit_gain, manipulability_gain
(the joint-space mapping, :func:`set_rate`). The task is checked against the arm's joints at the start
(:func:`check_task`, docs/joint-space.md). ``[target_motion]``: the scene's target body is made a mocap body that
follows that path (:mod:`vservo_sim.sim.motion`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import InputError
from ..features import Cylinder, Feature, Sphere
from ..geometry import pose
from ..robots.arm import IKError, RestrictedTaskError
from ..robots.description import ArmDescription, DescriptionError, load_description
from .camera import CameraSizeError
from .motion import target_motion_law
from .plant import StepInfo
from .scene import SceneError, image_settings, scene_from
from .vision_plant import VisionPlant
from .world import World

__all__ = ["ArmPlant", "ArmConfigError", "arm_plant", "check_task", "set_rate"]

#: Scene used for a scenario whose [arm] names none, by the class of its first target's primitive.
DEFAULT_SCENES: dict[type[Feature], str] = {Cylinder: "ur5_cylinder", Sphere: "ur5_sphere"}
#: Camera defaults when the scenario has no [camera] section.
DEFAULT_CAMERA = {"width": 640, "height": 480, "fovy_deg": 45.0}


class ArmConfigError(InputError):
    """The scenario's [arm] / [camera] sections cannot drive the arm (unknown scene, bad q0, no scene)."""


class ArmPlant(VisionPlant):
    """A scenario's features, seen by an arm's eye-in-hand camera (the shipped UR5's, or the ``[arm] model``'s) in a
    MuJoCo scene.

    Args:
        world: the MuJoCo world (scene, arm, camera).
        features: the scenario's FeatureSet (primitives in the object frame, ``s_d``).
        dt: the control (camera) period (s).
        tracker_factory: ``tracker_factory(features, intrinsics)`` -> a tracker with the interface of
            :class:`vservo_sim.vision.FeatureTracker` (``init(image, cMo=...)``, ``update(image)``, each
            returning a result with ``ok``, ``s``, ``s_measured``, ``message``; ``measured``, the features the
            image measures); default: that class.
        start_cMo: where the camera starts (IK), unless ``q0`` is given.
        q0: initial joint configuration.
        supply_terms: also return the 3D terms of the current pose (ground truth, labelled).
        perturbations: the scenario's ``[perturbations]`` (:class:`vservo_sim.sim.vision_plant.VisionPlant`).
        seed: seeds the feature noise.
        target_law: ``t -> M(t)``: the target moves to ``wMo0 M(t)`` (the scenario's ``[target_motion]``,
            :mod:`vservo_sim.sim.motion`; the world built with ``moving_target=True``), or None.
    """

    robot = "ur5"
    _robot_name = "arm"

    def __init__(
        self,
        world: World,
        features,
        dt: float,
        tracker_factory: Callable[..., Any] | None = None,
        *,
        start_cMo: np.ndarray | None = None,
        q0: np.ndarray | None = None,
        supply_terms: bool = False,
        perturbations=None,
        seed: int = 0,
        target_law: Callable[[float], np.ndarray] | None = None,
    ) -> None:
        if not dt > 0:
            raise ArmConfigError(f"the control period must be positive, got {dt}")
        if start_cMo is None and q0 is None:
            raise ArmConfigError("give the arm's start: q0 or start_cMo")
        self._setup(
            world,
            features,
            dt,
            tracker_factory,
            rendered=True,
            supply_terms=supply_terms,
            perturbations=perturbations,
            seed=seed,
            target_law=target_law,
        )
        self._start_cMo = None if start_cMo is None else np.asarray(start_cMo, dtype=float)
        self._q0 = None if q0 is None else np.asarray(q0, dtype=float)
        self.reset()

    # -- Plant protocol ----------------------------------------------------------------------------------

    def reset(self) -> None:
        if self._q0 is not None:
            self.world.reset(self._q0)
        else:
            self.world.reset_to_cMo(self._start_cMo)
        self.q0 = self.world.q
        self._reset_tracking()
        self._cond_max = 0.0

    def apply(self, T_S: np.ndarray) -> StepInfo:
        cmd = self._drive(self.world.arm, T_S, "qdot")
        self._cond_max = max(self._cond_max, cmd.cond)
        return StepInfo(
            T_S_applied=cmd.T_S_applied,
            wMc=self.world.wMc,
            q=self.world.q,
            qdot=cmd.qdot,
            cond=cmd.cond,
            limited=cmd.limited,
            status=cmd.status,
            message=cmd.message,
        )

    # -- reporting ---------------------------------------------------------------------------------------

    def summary(self) -> dict[str, Any]:
        """Merged into the run summary's ``plant`` entry by the runner."""
        desc = self.world.description
        return {
            "arm": "ur5 (shipped)" if desc is None else f"{desc.name} ({desc.source.name})",
            "joints": self.world.arm.nq,
            "camera_link": "wrist_3_link" if desc is None else desc.camera_link,
            "scene": self.world.scene.stem,
            "image_size": [self.world.camera.width, self.world.camera.height],
            "fovy_deg": float(self.world.model.cam_fovy[self.world.camera.camera_id]),
            "q0": self.q0.tolist(),
            "q_final": self.world.q.tolist(),
            "cond_max": self._cond_max,
            "frames": self._frame,
            "extraction_error": self.extraction_summary(),
            "mean_seconds": self._mean_seconds(),
        }


def arm_description(sc) -> ArmDescription | None:
    """The arm ``[arm] model`` names (docs/robots.md), its camera mounted as ``[arm]`` says; None: the shipped UR5.

    Raises:
        ArmConfigError: no such arm or file, a camera link not in the chain, no joints (names the key).
    """
    arm_cfg = sc.section("arm")
    if arm_cfg.model is None:
        if sc.robot == "arm":
            raise ArmConfigError(f'{sc.path}: arm.model: robot = "arm" needs [arm] model (an arm name or a file)')
        if arm_cfg.camera_link is not None or arm_cfg.camera_mount is not None:
            raise ArmConfigError(f"{sc.path}: arm.camera_link: the shipped UR5's camera is fixed: name an arm.model")
        return None
    mount = arm_cfg.camera_mount
    try:
        return load_description(
            arm_cfg.model,
            sc.path.parent,
            camera_link=arm_cfg.camera_link,
            camera_t=None if mount is None else tuple(mount.t),
            camera_thetau_deg=None if mount is None else tuple(mount.thetau_deg),
        )
    except DescriptionError as exc:
        raise ArmConfigError(f"{sc.path}: {exc}") from exc


def arm_plant(sc, tracker_factory: Callable[..., Any] | None = None) -> ArmPlant:
    """Build the arm plant of a scenario (``robot = "arm"`` or ``"ur5"`` in ``vservo_sim.scenario.plants``).

    Raises:
        ArmConfigError: an unknown or unusable scene, or a target the scene does not hold (names the key).
    """
    arm_cfg = sc.section("arm")
    description = arm_description(sc)
    scene = arm_cfg.scene
    if scene is None:
        primitive = sc.targets[0].measured()
        if type(primitive) not in DEFAULT_SCENES:
            raise ArmConfigError(f"{sc.path}: arm.scene: no default scene for a {primitive.kind!r} target: name one")
        scene = DEFAULT_SCENES[type(primitive)]
    try:
        scene = scene_from(scene, sc.path.parent)
        world = World(
            scene,
            description=description,
            wMb=None if arm_cfg.base is None else pose(arm_cfg.base.t, arm_cfg.base.thetau_deg, degrees=True),
            **image_settings(sc.camera, DEFAULT_CAMERA),
            physics_dt=arm_cfg.physics_dt,
            moving_target=sc.target_motion is not None,
        )
    except CameraSizeError as exc:
        raise ArmConfigError(f"{sc.path}: camera: {exc}") from exc
    except SceneError as exc:
        raise ArmConfigError(f"{sc.path}: arm.scene: {exc}") from exc
    try:
        if arm_cfg.joint_margin is not None:
            world.arm.rate.joint_margin = float(arm_cfg.joint_margin)
        set_rate(world.arm, arm_cfg)
        try:
            world.check_targets(sc.targets)
        except SceneError as exc:
            raise ArmConfigError(f"{sc.path}: arm.scene: {exc}") from exc
        q0 = None if arm_cfg.q0 is None else np.asarray(arm_cfg.q0, dtype=float)
        if q0 is not None and q0.shape != (world.arm.nq,):
            raise ArmConfigError(f"{sc.path}: arm.q0: expected {world.arm.nq} joint angles, got {q0.tolist()}")
        if q0 is not None and (problem := world.q_problem(q0)) is not None:
            raise ArmConfigError(f"{sc.path}: arm.q0: {problem}")
        plant = ArmPlant(
            world,
            sc.plant_features,
            sc.dt,
            tracker_factory,
            start_cMo=sc.start_cMo,
            q0=q0,
            supply_terms=sc.interaction != "desired",
            perturbations=sc.perturbations,
            seed=sc.seed,
            target_law=target_motion_law(sc.target_motion),
        )
        plant.robot = sc.robot
        check_task(world.arm, sc, plant.q0)
        return plant
    except IKError as exc:
        world.close()
        raise ArmConfigError(f"{sc.path}: start.cMo: the arm cannot reach the start pose: {exc}") from exc
    except BaseException:
        world.close()
        raise



def set_rate(arm, arm_cfg) -> None:
    """The ``[arm]`` keys of the joint-space mapping (``cond_stop``, ``joint_limit_gain``,
    ``manipulability_gain``) into ``arm.rate`` (:class:`vservo_sim.robots.ResolvedRate`); unset keys keep its
    defaults."""
    for key in ("cond_stop", "joint_limit_gain", "manipulability_gain"):
        value = getattr(arm_cfg, key)
        if value is not None:
            setattr(arm.rate, key, float(value))


def check_task(arm, sc, q0) -> None:
    """Give the arm the scenario's task (:meth:`vservo_sim.robots.Arm.set_task`, ``L`` at ``s_d``), refusing a
    task that prescribes a camera motion its joints cannot realise at ``q0`` (an arm of fewer than six joints).

    Raises:
        ArmConfigError: naming the motion; or, for such an arm, a scenario with ``[[phases]]``.
    """
    if sc.phases is not None:
        if arm.nq < 6:
            raise ArmConfigError(
                f"{sc.path}: phases: an arm of {arm.nq} joints runs one visual task only (its motions are checked "
                "against that task's interaction matrix at the start)"
            )
        return
    try:
        arm.set_task(sc.L_desired(), q0, sc.allowed)
    except RestrictedTaskError as exc:
        raise ArmConfigError(f"{sc.path}: task: {exc}") from exc
