"""The cart plant (paper §5.3): a differential-drive cart with a 3-DOF arm and its camera, in a MuJoCo room.

Each control period (the scenario's ``task.dt``):

- ``observe()`` renders the camera and the vision tracker measures ``s`` from the RGB image only (or, with
  ``[cart] features = "exact"``, returns the exact projection of the simulator's poses: the ground-truth
  mode); ``cMo_true`` and ``s_true`` come from the simulator's poses (labelled ground truth);
- ``apply(T_S)`` maps the camera twist to the inputs ``u = (v, omega, q1dot, q2dot, q3dot)`` through the
  Pinocchio camera Jacobian ``J_c = J_local S`` (:class:`vservo_sim.robots.cart.Cart`) and holds them for
  one period of physics. The base is kinematic: at each physics step the reference configuration moves by
  ``S(q_ref) u h`` (the differential-drive constraint, exactly), and per joint a position actuator tracks it
  while a velocity actuator tracks ``S(q_ref) u``.

Scenario keys read here (all optional)::

    [camera]  width, height, fovy_deg                # image size (px), vertical field of view (deg)
    [cart]    scene = "cart_room"                    # models/scenes/<scene>.xml
              q0 = [x, y, phi, q1, q2, q3]           # initial configuration (m, rad); default: the paper's arm
              features = "rendered"                  # rendered (vision on RGB) | exact (ground truth)
              physics_dt = 0.002                     # physics step (s)
              joint_margin = 0.02                    # stop this close (rad) to an arm joint limit
              start_tol = 1e-4                       # how far [start] cMo may be from the pose q0 gives

``[start] cMo`` must be the pose the cart's ``q0`` gives (so that ``--ideal`` starts where the cart does);
the plant checks it and, if not, says which ``cMo`` to write.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from ..features.base import DegenerateGeometryError  # noqa: E402
from ..geometry import as_se3, inverse  # noqa: E402
from ..robots.cart import CART_MJCF, JOINTS, PAPER_ARM_Q, Cart, nonholonomic_map  # noqa: E402
from .camera import OffscreenCamera  # noqa: E402
from .plant import Observation, StepInfo  # noqa: E402
from .world import SceneError, scene_path  # noqa: E402

__all__ = ["CartConfigError", "CartWorld", "CartPlant", "cart_plant", "CART_KEYS", "DEFAULT_CAMERA"]

log = logging.getLogger(__name__)

#: Camera defaults when the scenario has no [camera] section.
DEFAULT_CAMERA = {"width": 640, "height": 480, "fovy_deg": 60.0}
#: Keys of the scenario's [cart] section.
CART_KEYS = {"scene", "q0", "features", "physics_dt", "joint_margin", "start_tol"}


class CartConfigError(ValueError):
    """The scenario's [cart] / [camera] / [start] cannot drive the cart (unknown key, bad q0, start mismatch)."""


class CartWorld:
    """A MuJoCo scene holding the cart (``models/cart/cart.xml``) and a body ``target`` (the object frame).

    Args:
        scene: scene name or path (``vservo_sim.sim.world.scene_path``).
        width, height, fovy_deg: the camera image and its vertical field of view (default: the model's).
        physics_dt: physics step (s); default the scene's.
        robot_mjcf: the cart MJCF the scene includes (for the Pinocchio model).
    """

    def __init__(
        self,
        scene: str | Path = "cart_room",
        *,
        width: int = 640,
        height: int = 480,
        fovy_deg: float | None = None,
        physics_dt: float | None = None,
        robot_mjcf: str | Path = CART_MJCF,
        camera: str = "camera",
        target_body: str = "target",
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
        self.cart = Cart(robot_mjcf, camera_frame=camera)
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in JOINTS]
        if min(ids) < 0:
            raise SceneError(f"scene {self.scene.name} lacks the cart joints {JOINTS}")
        self._qadr = np.array([self.model.jnt_qposadr[i] for i in ids])
        self._vadr = np.array([self.model.jnt_dofadr[i] for i in ids])
        acts = [
            [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{j}_{k}") for j in JOINTS]
            for k in ("pos", "vel")
        ]
        if min(min(a) for a in acts) < 0:
            raise SceneError(f"scene {self.scene.name} lacks the actuators <joint>_pos / <joint>_vel of {JOINTS}")
        self._pos_act, self._vel_act = np.array(acts[0]), np.array(acts[1])
        self._target = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, target_body)
        if self._target < 0:
            raise SceneError(f"scene {self.scene.name} has no body named {target_body!r} (the object frame)")
        cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam_id < 0:
            raise SceneError(f"scene {self.scene.name} has no camera named {camera!r}")
        if fovy_deg is not None:
            self.model.cam_fovy[cam_id] = float(fovy_deg)
        self.camera = OffscreenCamera(self.model, cam_id, width, height)
        self._site = self.model.site(camera).id
        self.q_ref = np.zeros(6)
        self.reset(np.r_[0.0, 0.0, 0.0, PAPER_ARM_Q])

    @property
    def dt_physics(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def q(self) -> np.ndarray:
        """``(x, y, phi, q1, q2, q3)`` now."""
        return self.data.qpos[self._qadr].copy()

    @property
    def qdot(self) -> np.ndarray:
        return self.data.qvel[self._vadr].copy()

    @property
    def wMc(self) -> np.ndarray:
        """The camera (vision frame) in the world, from the simulator's ``camera`` site."""
        M = np.eye(4)
        M[:3, :3] = self.data.site_xmat[self._site].reshape(3, 3)
        M[:3, 3] = self.data.site_xpos[self._site]
        return M

    @property
    def wMo(self) -> np.ndarray:
        """The object frame (body ``target``) in the world."""
        M = np.eye(4)
        M[:3, :3] = self.data.xmat[self._target].reshape(3, 3)
        M[:3, 3] = self.data.xpos[self._target]
        return M

    @property
    def cMo_true(self) -> np.ndarray:
        """Ground truth ``cMo`` now: for exact features and metrics, never for vision-based control."""
        return inverse(self.wMc) @ self.wMo

    def link_poses(self) -> dict[str, np.ndarray]:
        """World poses of the chassis, the arm's links and the camera (for the recording's 3D view)."""
        out: dict[str, np.ndarray] = {}
        for name in ("chassis", "turret", "upper_arm", "forearm"):
            b = self.model.body(name).id
            M = np.eye(4)
            M[:3, :3] = self.data.xmat[b].reshape(3, 3)
            M[:3, 3] = self.data.xpos[b]
            out[name] = M
        out["camera"] = self.wMc
        return out

    def reset(self, q0: np.ndarray) -> None:
        """Put the cart at rest at ``q0`` (time 0)."""
        q0 = np.asarray(q0, dtype=float).reshape(-1)
        if q0.shape != (6,):
            raise ValueError(f"q0 must be 6 values (x, y, phi, q1, q2, q3), got {q0.size}")
        lo, hi = self.cart.q_lower, self.cart.q_upper
        out = (q0 < lo) | (q0 > hi)
        if np.any(out):
            j = int(np.flatnonzero(out)[0])
            raise ValueError(f"q0[{j}] = {q0[j]:.4f} is outside the limits [{lo[j]:.4f}, {hi[j]:.4f}] of {JOINTS[j]}")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qadr] = q0
        self.q_ref = q0.copy()
        self.data.ctrl[self._pos_act] = q0
        self.data.ctrl[self._vel_act] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def step(self, u: np.ndarray, duration: float) -> int:
        """Hold the inputs ``u = (v, omega, q1dot, q2dot, q3dot)`` for ``duration`` s; returns the physics steps.

        The reference moves by ``S(q_ref) u h`` per step (the base never slips sideways); the position
        actuators track it, the velocity actuators track ``S(q_ref) u``.
        """
        u = np.asarray(u, dtype=float).reshape(5)
        h = self.dt_physics
        n = max(1, int(round(duration / h)))
        for _ in range(n):
            qd = nonholonomic_map(self.q_ref) @ u
            self.q_ref = self.q_ref + qd * h
            self.data.ctrl[self._pos_act] = self.q_ref
            self.data.ctrl[self._vel_act] = qd
            mujoco.mj_step(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        return n

    def render(self) -> np.ndarray:
        """The camera's RGB image now, ``(H, W, 3)`` uint8."""
        return self.camera.rgb(self.data)

    def close(self) -> None:
        self.camera.close()


class CartPlant:
    """A scenario's features seen by the cart's camera (a :class:`vservo_sim.sim.plant.Plant`).

    Args:
        world: the MuJoCo world (room, cart, camera).
        features: the scenario's FeatureSet.
        dt: the control period (s).
        q0: the initial configuration ``(x, y, phi, q1, q2, q3)``.
        rendered: measure ``s`` in the rendered image (True) or return the exact projection (False).
        tracker_factory: ``tracker_factory(features, intrinsics)``; default :class:`vservo_sim.vision.FeatureTracker`.
        supply_terms: also return the 3D terms of the current pose (ground truth, labelled).
    """

    robot = "cart"

    def __init__(
        self,
        world: CartWorld,
        features,
        dt: float,
        q0: np.ndarray,
        *,
        rendered: bool = True,
        tracker_factory: Callable[..., Any] | None = None,
        supply_terms: bool = False,
    ) -> None:
        if not dt > 0:
            raise CartConfigError(f"the control period must be positive, got {dt}")
        self.world, self.features, self.dt = world, features, float(dt)
        self.q0 = np.asarray(q0, dtype=float).reshape(6)
        self.rendered, self.supply_terms = bool(rendered), bool(supply_terms)
        if tracker_factory is None and self.rendered:
            from ..vision import FeatureTracker

            tracker_factory = FeatureTracker
        self._make_tracker = tracker_factory
        self.reset()

    # -- Plant protocol ----------------------------------------------------------------------------------

    @property
    def wMc(self) -> np.ndarray:
        return self.world.wMc

    @property
    def wMo(self) -> np.ndarray:
        return self.world.wMo

    @property
    def intrinsics(self):
        """The camera's intrinsics (for the recorder)."""
        return self.world.camera.intrinsics

    def link_poses(self) -> dict[str, np.ndarray]:
        return self.world.link_poses()

    def reset(self) -> None:
        self.world.reset(self.q0)
        self.tracker = self._make_tracker(self.features, self.world.camera.intrinsics) if self.rendered else None
        self.timings: dict[str, list[float]] = {k: [] for k in ("render", "extract", "control", "physics")}
        #: per applied period: configuration after it, inputs, twist residual, cond(J_c), |q - q_ref|
        self.history: dict[str, list] = {k: [] for k in ("q", "u", "residual", "cond", "tracking")}
        self._s_meas: list[np.ndarray] = []
        self._s_true: list[np.ndarray] = []
        self._frame = 0

    def observe(self) -> Observation:
        cMo = self.world.cMo_true
        try:
            s_true = self.features.project(cMo)
        except DegenerateGeometryError:
            s_true = None
        frame = self._frame
        self._frame += 1
        image = None
        if self.rendered:
            t0 = time.perf_counter()
            image = self.world.render()
            t1 = time.perf_counter()
            if frame == 0:
                # as a user clicking the features on the first image: the start pose's exact projection is the
                # guess the tracker refines on the image
                res = self.tracker.init(image, self.features.project(cMo))
            else:
                res = self.tracker.update(image)
            self.timings["render"].append(t1 - t0)
            self.timings["extract"].append(time.perf_counter() - t1)
            s, msg = (res.s if res.ok else None), res.message
        else:
            s, msg = s_true, "" if s_true is not None else f"frame {frame}: the exact projection degenerates"
        if s is None:
            msg = msg or f"frame {frame}: feature lost"
            log.warning("cart: %s", msg)
            return Observation(None, cMo, status="lost", message=msg, s_true=s_true, image=image)
        s = np.asarray(s, dtype=float)
        if self.rendered and s_true is not None:
            self._s_meas.append(s)
            self._s_true.append(s_true)
        terms = self.features.terms(cMo) if self.supply_terms else None
        return Observation(
            s,
            cMo,
            terms=terms,
            terms_source="ground_truth" if terms is not None else "none",
            s_true=s_true if self.rendered else s,
            image=image,
            extras={"frame": frame},
        )

    def apply(self, T_S: np.ndarray) -> StepInfo:
        t0 = time.perf_counter()
        q = self.world.q
        cmd = self.world.cart.velocity(q, T_S, self.dt)
        t1 = time.perf_counter()
        self.world.step(cmd.u, self.dt)
        t2 = time.perf_counter()
        self.timings["control"].append(t1 - t0)
        self.timings["physics"].append(t2 - t1)
        q_new = self.world.q
        h = self.history
        h["q"].append(q_new)
        h["u"].append(cmd.u)
        h["residual"].append(cmd.residual)
        h["cond"].append(cmd.cond)
        h["tracking"].append(np.abs(q_new - self.world.q_ref))
        if cmd.status != "ok":
            log.warning("cart stopped: %s: %s", cmd.status, cmd.message)
        return StepInfo(
            T_S_applied=cmd.T_S_applied,
            wMc=self.world.wMc,
            q=q_new,
            qdot=cmd.qdot,
            cond=cmd.cond,
            limited=cmd.limited,
            status=cmd.status,
            message=cmd.message,
            extras={"u": cmd.u, "residual": cmd.residual, "damping": cmd.damping},
        )

    # -- reporting ---------------------------------------------------------------------------------------

    def extraction_summary(self) -> dict[str, Any]:
        """Median and max of the extraction error per feature type over the run (rendered mode only)."""
        if not self._s_meas:
            return {}
        from ..vision import extraction_error

        return extraction_error(
            self.features, np.array(self._s_meas), np.array(self._s_true), self.world.camera.intrinsics
        )

    def summary(self) -> dict[str, Any]:
        """Merged into the run summary's ``plant`` entry by the runner."""
        q_final = self.world.q
        h = self.history
        track = np.max(np.array(h["tracking"]), axis=0) if h["tracking"] else np.zeros(6)
        return {
            "scene": self.world.scene.stem,
            "features_from": "rendered" if self.rendered else "exact",
            "image_size": [self.world.camera.width, self.world.camera.height],
            "q0": self.q0.tolist(),
            "q_final": q_final.tolist(),
            "heading_change_deg": float(np.rad2deg(q_final[2] - self.q0[2])),
            "cond_max": float(max(h["cond"])) if h["cond"] else None,
            "twist_residual_max": float(max(h["residual"])) if h["residual"] else None,
            "tracking_error_max": {"base_xy_m": float(track[:2].max()), "joints_rad": float(track[2:].max())},
            "frames": self._frame,
            "extraction_error": self.extraction_summary() or None,
            "mean_seconds": {k: float(np.mean(v)) if v else 0.0 for k, v in self.timings.items()},
        }

    def close(self) -> None:
        self.world.close()


def _pose_text(cMo: np.ndarray) -> str:
    t = ", ".join(f"{x:.6f}" for x in cMo[:3, 3])
    tu = ", ".join(f"{x:.6f}" for x in np.rad2deg(pin.log3(cMo[:3, :3])))
    return f"cMo = {{ t = [{t}], thetau_deg = [{tu}] }}"


def cart_plant(sc, tracker_factory: Callable[..., Any] | None = None) -> CartPlant:
    """Build the cart plant of a scenario (the factory registered as ``robot = "cart"``).

    Raises:
        CartConfigError: an unknown [cart] key, a bad ``q0`` or ``features``, or a ``[start] cMo`` that is not
            the pose ``q0`` gives (the message gives the right one).
    """
    cfg = dict(sc.raw.get("cart", {}) or {})
    unknown = set(cfg) - CART_KEYS
    if unknown:
        raise CartConfigError(f"{sc.path}: cart: unknown key(s) {sorted(unknown)} (known: {sorted(CART_KEYS)})")
    mode = cfg.get("features", "rendered")
    if mode not in ("rendered", "exact"):
        raise CartConfigError(f"{sc.path}: cart.features: expected rendered or exact, got {mode!r}")
    q0 = np.asarray(cfg.get("q0", [0.0, 0.0, 0.0, *PAPER_ARM_Q]), dtype=float).reshape(-1)
    if q0.shape != (6,) or not np.all(np.isfinite(q0)):
        raise CartConfigError(f"{sc.path}: cart.q0: expected [x, y, phi, q1, q2, q3], got {cfg.get('q0')}")
    cam = {**DEFAULT_CAMERA, **(sc.camera or {})}
    world = CartWorld(
        cfg.get("scene", "cart_room"),
        width=int(cam["width"]),
        height=int(cam["height"]),
        fovy_deg=float(cam["fovy_deg"]),
        physics_dt=cfg.get("physics_dt"),
    )
    if "joint_margin" in cfg:
        world.cart.joint_margin = float(cfg["joint_margin"])
    try:
        world.reset(q0)
    except ValueError as exc:
        world.close()
        raise CartConfigError(f"{sc.path}: cart.q0: {exc}") from exc
    cMo = world.cMo_true
    tol = float(cfg.get("start_tol", 1e-4))
    err = pin.log6(as_se3(np.linalg.solve(cMo, sc.start_cMo))).vector
    if np.linalg.norm(err) > tol:
        world.close()
        raise CartConfigError(
            f"{sc.path}: start.cMo is {np.linalg.norm(err):.3g} away from the pose the cart's q0 gives: write "
            f"[start] {_pose_text(cMo)}"
        )
    return CartPlant(
        world,
        sc.features,
        sc.dt,
        q0,
        rendered=mode == "rendered",
        tracker_factory=tracker_factory,
        supply_terms=sc.interaction != "desired",
    )


def _register() -> None:
    from ..runner import register_plant

    register_plant("cart", cart_plant)


_register()
