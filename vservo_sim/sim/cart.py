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

import os
from collections.abc import Callable
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from ..geometry import as_se3  # noqa: E402
from ..robots.cart import CART_MJCF, JOINTS, PAPER_ARM_Q, Cart, nonholonomic_map  # noqa: E402
from .plant import StepInfo  # noqa: E402
from .scene import EyeInHandScene, SceneError  # noqa: E402
from .vision_plant import VisionPlant  # noqa: E402

__all__ = ["CartConfigError", "CartWorld", "CartPlant", "cart_plant", "CART_KEYS", "DEFAULT_CAMERA"]

#: Camera defaults when the scenario has no [camera] section.
DEFAULT_CAMERA = {"width": 640, "height": 480, "fovy_deg": 60.0}
#: The bodies whose poses :meth:`CartWorld.link_poses` reports, base first.
LINKS = ("chassis", "turret", "upper_arm", "forearm")
#: Keys of the scenario's [cart] section.
CART_KEYS = {"scene", "q0", "features", "physics_dt", "joint_margin", "start_tol"}


class CartConfigError(ValueError):
    """The scenario's [cart] / [camera] / [start] cannot drive the cart (unknown key, bad q0, start mismatch)."""


class CartWorld(EyeInHandScene):
    """A MuJoCo scene holding the cart (``models/cart/cart.xml``) and a body ``target`` (the object frame): an
    :class:`vservo_sim.sim.scene.EyeInHandScene`, whose arguments it takes (default scene ``cart_room``).

    ``q`` is ``(x, y, phi, q1, q2, q3)``.
    """

    _target_role = "the object frame"
    ROBOT_MJCF = CART_MJCF
    DEFAULT_SCENE = "cart_room"

    def _home(self) -> np.ndarray:
        return np.r_[0.0, 0.0, 0.0, PAPER_ARM_Q]

    def _attach_robot(self, camera: str) -> None:
        self.cart = Cart(self._robot_mjcf, camera_frame=camera)
        joints = self._ids(mujoco.mjtObj.mjOBJ_JOINT, JOINTS)
        if min(joints) < 0:
            raise SceneError(f"scene {self.scene.name} lacks the cart joints {JOINTS}")
        pos, vel = self._actuator_ids(JOINTS)
        if min(pos + vel) < 0:
            raise SceneError(f"scene {self.scene.name} lacks the actuators <joint>_pos / <joint>_vel of {JOINTS}")
        self._bind(joints, pos, vel)

    def _link_bodies(self) -> list[int]:
        return [self.model.body(name).id for name in LINKS]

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
        self._reset_at(q0)

    def step(self, u: np.ndarray, duration: float) -> int:
        """Hold the inputs ``u = (v, omega, q1dot, q2dot, q3dot)`` for ``duration`` s; returns the physics steps.

        The reference moves by ``S(q_ref) u h`` per step (the base never slips sideways); the position
        actuators track it, the velocity actuators track ``S(q_ref) u``.
        """
        u = np.asarray(u, dtype=float).reshape(5)
        return self._hold(lambda q_ref: nonholonomic_map(q_ref) @ u, duration)


class CartPlant(VisionPlant):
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
    _lost_log = "cart: %s"
    _robot_name = "cart"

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
        self._setup(world, features, dt, tracker_factory, rendered=rendered, supply_terms=supply_terms)
        self.q0 = np.asarray(q0, dtype=float).reshape(6)
        self.reset()

    # -- Plant protocol ----------------------------------------------------------------------------------

    def reset(self) -> None:
        self.world.reset(self.q0)
        self._reset_tracking()
        #: per applied period: configuration after it, inputs, twist residual, cond(J_c), |q - q_ref|
        self.history: dict[str, list] = {k: [] for k in ("q", "u", "residual", "cond", "tracking")}

    def apply(self, T_S: np.ndarray) -> StepInfo:
        cmd = self._drive(self.world.cart, T_S, "u")
        q_new = self.world.q
        h = self.history
        h["q"].append(q_new)
        h["u"].append(cmd.u)
        h["residual"].append(cmd.residual)
        h["cond"].append(cmd.cond)
        h["tracking"].append(np.abs(q_new - self.world.q_ref))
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
            "mean_seconds": self._mean_seconds(),
        }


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
        world.cart.rate.joint_margin = float(cfg["joint_margin"])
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
