"""The cart plant (paper §5.3): a differential-drive cart with a 3-DOF arm and its camera, in a MuJoCo room.

Each control period (the scenario's ``task.dt``):

- ``observe()`` renders the camera and the vision tracker measures ``s`` from the RGB image only (or, with
  ``[cart] features = "exact"``, returns the exact projection of the simulator's poses: the ground-truth
  mode); ``cMo_true`` and ``s_true`` come from the simulator's poses (labelled ground truth);
- ``apply(T_S)`` maps the camera twist to the inputs ``u = (v, omega, q1dot, q2dot, q3dot)`` through the
  Pinocchio camera Jacobian ``J_c = J_local S`` (:class:`vservo_sim.robots.cart.Cart`) and holds them for
  one period of physics. On its wheels (``[cart] base = "wheels"``, the default) the wheel speeds follow from
  ``(v, omega)`` and the chassis rolls on the floor, so it can slip (:mod:`.cart_wheels`); on the kinematic base
  (``base = "kinematic"``) the reference configuration moves by ``S(q_ref) u h`` at each physics step (the
  differential-drive constraint, exactly), and per joint a position actuator tracks it while a velocity
  actuator tracks ``S(q_ref) u``. The arm joints track their reference on either base.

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
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from ..control.limits import scale_to_limits
from ..errors import InputError
from ..geometry import as_se3, inverse
from ..robots._dls import limit_reached
from ..robots.cart import CART_MJCF, JOINTS, PAPER_ARM_Q, Cart, nonholonomic_map
from .camera import CameraSizeError
from .cart_scene import CartScene
from .contacts import CollisionWatch
from .plant import StepInfo
from .scene import SceneError, image_settings, scene_from
from .vision_plant import VisionPlant

__all__ = [
    "CartConfigError", "CartWorld", "CartPlant", "cart_plant", "cart_world", "BASES", "DEFAULT_CAMERA", "SLIP_STOP",
]

#: Camera defaults when the scenario has no [camera] section.
DEFAULT_CAMERA = {"width": 640, "height": 480, "fovy_deg": 60.0}
#: The bases a cart can have: on its wheels (default) or kinematic (an ideal nonholonomic base, the reference).
BASES = ("wheels", "kinematic")
#: Default ``[cart] slip_stop`` (m/s): a wheel slipping faster than this in a period stops the run.
SLIP_STOP = 0.05


class CartConfigError(InputError):
    """The scenario's [cart] / [camera] / [start] cannot drive the cart (unknown key, bad q0, start mismatch)."""


class CartWorld(CartScene):
    """A MuJoCo scene holding the cart (``models/cart/cart.xml``) and a body ``target`` (the object frame): an
    :class:`vservo_sim.sim.scene.EyeInHandScene`, whose arguments it takes (default scene ``cart_room``).

    ``q`` is ``(x, y, phi, q1, q2, q3)``; ``q_arm`` its last three (the arm's encoders). ``collision`` is the
    first contact of the cart or the arm with the room (None until one), ``period`` what the last period
    measured (the base's twist).
    """

    base = "kinematic"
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
        self._watching(CollisionWatch(self.model, ["cart_root"]))

    @property
    def q_arm(self) -> np.ndarray:
        """The arm's encoders ``(q1, q2, q3)`` (rad)."""
        return self.q[3:]

    def base_twist(self) -> np.ndarray:
        """``(v, v_lateral, omega)`` of the base in its own frame (from the simulated joint rates)."""
        qd = self.qdot
        c, s_ = np.cos(self.q[2]), np.sin(self.q[2])
        return np.array([c * qd[0] + s_ * qd[1], -s_ * qd[0] + c * qd[1], qd[2]])

    def _watch_step(self) -> bool:
        return self._collided()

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
        self.collision = None
        self.period = {}

    def step(self, u: np.ndarray, duration: float) -> int:
        """Hold the inputs ``u = (v, omega, q1dot, q2dot, q3dot)`` for ``duration`` s; returns the physics steps.

        The reference moves by ``S(q_ref) u h`` per step (the base never slips sideways); the position
        actuators track it, the velocity actuators track ``S(q_ref) u``. The period ends early on a collision
        (``collision`` is set), and after one no step moves the cart any more (until :meth:`reset`).
        """
        u = np.asarray(u, dtype=float).reshape(5)
        self.period = {}
        if self.collision is not None:
            return 0
        n = self._hold(lambda q_ref: nonholonomic_map(q_ref) @ u, duration, self._watch_step)
        v, lat, w = self.base_twist()
        self.period.update(v=float(v), lateral=float(lat), omega=float(w))
        return n


class CartPlant(VisionPlant):
    """A scenario's features seen by the cart's camera (a :class:`vservo_sim.sim.plant.Plant`).

    Args:
        world: the MuJoCo world (room, cart, camera): a :class:`CartWorld` (kinematic base) or a
            :class:`vservo_sim.sim.cart_wheels.WheeledCartWorld` (the cart on its wheels).
        features: the scenario's FeatureSet.
        dt: the control period (s).
        q0: the initial configuration ``(x, y, phi, q1, q2, q3)``.
        rendered: measure ``s`` in the rendered image (True) or return the exact projection (False).
        tracker_factory: ``tracker_factory(features, intrinsics)``; default :class:`vservo_sim.vision.FeatureTracker`.
        supply_terms: also return the 3D terms of the current pose (ground truth, labelled).
        slip_stop: a period in which a wheel slips faster than this (m/s) ends the run with status ``slip``
            (wheeled base; ``inf`` never stops).
        perturbations: the scenario's ``[perturbations]`` (:class:`vservo_sim.sim.vision_plant.VisionPlant`).
        seed: seeds the feature noise.

    The controller reads only the arm's encoders (``q``): ``J_c = J_local S`` does not depend on the base's
    pose, so it is evaluated at ``(0, 0, 0, q1, q2, q3)``. The base's pose, its twist, the slip and the
    contacts come from the simulator (ground truth), for the reports and the stop reasons only.
    """

    robot = "cart"

    @property
    def qdot_names(self) -> tuple[str, ...]:
        """What each component of a step's ``qdot`` is, with its unit: on wheels the inputs ``(v, omega,
        q1dot, q2dot, q3dot)``; on the kinematic base ``S(0) u`` (forward, lateral (zero), yaw rate, then the
        arm's)."""
        arm = ("q1dot (rad/s)", "q2dot (rad/s)", "q3dot (rad/s)")
        if self.base == "wheels":
            return ("v (m/s)", "omega (rad/s)", *arm)
        return ("v (m/s)", "lateral (m/s)", "omega (rad/s)", *arm)
    _lost_log = "cart: %s"
    _robot_name = "cart"

    def __init__(
        self,
        world,
        features,
        dt: float,
        q0: np.ndarray,
        *,
        rendered: bool = True,
        tracker_factory: Callable[..., Any] | None = None,
        supply_terms: bool = False,
        slip_stop: float = SLIP_STOP,
        perturbations=None,
        seed: int = 0,
    ) -> None:
        if not dt > 0:
            raise CartConfigError(f"the control period must be positive, got {dt}")
        if not slip_stop > 0:
            raise CartConfigError(f"slip_stop must be positive (inf never stops), got {slip_stop}")
        self._setup(
            world,
            features,
            dt,
            tracker_factory,
            rendered=rendered,
            supply_terms=supply_terms,
            perturbations=perturbations,
            seed=seed,
        )
        self.q0 = np.asarray(q0, dtype=float).reshape(6)
        self.slip_stop = float(slip_stop)
        self.reset()

    @property
    def base(self) -> str:
        """``"wheels"`` or ``"kinematic"``."""
        return self.world.base

    @property
    def q(self) -> np.ndarray:
        """The arm's encoders ``(q1, q2, q3)`` (rad): all the controller reads of the robot."""
        return self.world.q_arm

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The arm's joint limits ``(lower, upper)`` (rad), from the model."""
        cart = self.world.cart
        return cart.q_lower[3:].copy(), cart.q_upper[3:].copy()

    def _q_control(self) -> np.ndarray:
        return np.r_[0.0, 0.0, 0.0, self.world.q_arm]

    # -- Plant protocol ----------------------------------------------------------------------------------

    def reset(self) -> None:
        self.world.reset(self.q0)
        self._reset_tracking()
        #: per applied period: configuration after it (ground truth), inputs, twist residual, cond(J_c),
        #: |q_arm - q_ref|, the worst wheel slip (m/s), lateral speed (m/s), base twist error (v, omega)
        self.history: dict[str, list] = {
            k: [] for k in ("q", "u", "residual", "cond", "tracking", "slip", "lateral", "twist_error")
        }
        self.stop_reason: str | None = None

    def apply(self, T_S: np.ndarray) -> StepInfo:
        """Map ``T_S`` to ``u = J_c+ T_S`` (arm encoders only) and hold it for one period."""
        t0 = time.perf_counter()
        cmd = self.world.cart.velocity(self._q_control(), T_S, self.dt)
        t1 = time.perf_counter()
        self.world.step(cmd.u, self.dt)
        self.timings["control"].append(t1 - t0)
        self.timings["physics"].append(time.perf_counter() - t1)
        return self._step_info(cmd.u, cmd.T_S_applied, cmd.cond, cmd.limited, cmd.status, cmd.message, cmd.residual)

    def apply_joint_velocity(self, qdot_arm: np.ndarray) -> StepInfo:
        """Turn the arm joints at ``qdot_arm`` (rad/s) for one period, the base still (``v = omega = 0``).

        For a joint-space phase. The rates are scaled as a whole to the arm's input limits; a joint that would
        come within the margin of its limit stops the arm (status ``joint_limit``). ``T_S_applied`` is the
        camera twist ``J_c u`` it produces.
        """
        qdot_arm = np.asarray(qdot_arm, dtype=float).reshape(3)
        if not np.all(np.isfinite(qdot_arm)):
            raise ValueError(f"qdot_arm must be 3 finite rates, got {qdot_arm.tolist()}")
        cart = self.world.cart
        q = self._q_control()
        u, limited = scale_to_limits(np.r_[0.0, 0.0, qdot_arm], cart.u_max)
        status, message = "ok", ""
        hit = limit_reached(q[3:], u[2:], self.dt, cart.q_lower[3:], cart.q_upper[3:], cart.rate.joint_margin)
        if hit is not None:
            j, bound = hit
            status = "joint_limit"
            message = (
                f"joint {JOINTS[j + 3]} at {q[j + 3]:.4f} would reach its limit {bound:.4f}"
                f" (margin {cart.rate.joint_margin})"
            )
            u = np.zeros(5)
        J = cart.jacobian(q)
        t1 = time.perf_counter()
        self.world.step(u, self.dt)
        self.timings["physics"].append(time.perf_counter() - t1)
        cond = float(np.linalg.cond(J))
        return self._step_info(u, J @ u, cond, limited, status, message, None)

    def _step_info(self, u, T_applied, cond, limited, status, message, residual) -> StepInfo:
        """Record the period and say how it ended: a collision or a slipping wheel overrides ``ok``."""
        w = self.world
        q_new = w.q
        per = w.period
        h = self.history
        h["q"].append(q_new)
        h["u"].append(np.asarray(u, dtype=float))
        h["residual"].append(np.nan if residual is None else residual)  # nan: a joint move, no twist asked
        h["cond"].append(cond)
        if self.base == "kinematic":
            h["tracking"].append(np.abs(q_new - w.q_ref))
        else:
            h["tracking"].append(np.r_[np.nan, np.nan, np.nan, np.abs(q_new[3:] - w.q_ref)])
        slip = per.get("slip_max")
        h["slip"].append(np.nan if slip is None else slip)
        h["lateral"].append(abs(per.get("lateral", 0.0)) if "lateral_max" not in per else per["lateral_max"])
        h["twist_error"].append([per.get("v", 0.0) - u[0], per.get("omega", 0.0) - u[1]])
        if w.collision is not None:
            status, message = "collision", w.collision.message
        elif slip is not None and slip > self.slip_stop:
            status = "slip"
            message = (
                f"a wheel slipped at {slip:.3f} m/s (> slip_stop {self.slip_stop:g} m/s) at t = {w.time:.3f} s: "
                f"the wheels roll at v = {per.get('v_wheels', 0.0):.3f} m/s,"
                f" omega = {per.get('omega_wheels', 0.0):.3f} rad/s, the chassis moves at"
                f" v = {per.get('v', 0.0):.3f} m/s, omega = {per.get('omega', 0.0):.3f} rad/s"
            )
        if status != "ok" and self.stop_reason is None:
            self.stop_reason = f"{status}: {message}"
            logging.getLogger(__name__).warning("cart stopped: %s: %s", status, message)
        S = nonholonomic_map(np.zeros(6))
        scalars = {"wheel_slip_m_s": np.nan if slip is None else float(slip), "lateral_speed_m_s": h["lateral"][-1]}
        return StepInfo(
            T_S_applied=np.asarray(T_applied, dtype=float),
            wMc=w.wMc,
            q=q_new,
            qdot=S @ np.asarray(u, dtype=float) if self.base == "kinematic" else np.r_[u[:2], u[2:]],
            cond=cond,
            limited=limited,
            status=status,
            message=message,
            scalars=scalars,
        )

    # -- ground truth ------------------------------------------------------------------------------------

    def ground_truth(self) -> dict[str, Any]:
        """The simulator's state now (ground truth, for metrics: never fed to the controller).

        Returns ``{"t": s, "camera_position": (3,), "wMc": (4, 4), "base": (x, y, phi), "q": (6,)}``.
        """
        w = self.world
        wMc = w.wMc
        q = w.q
        return {"t": w.time, "camera_position": wMc[:3, 3].copy(), "wMc": wMc, "base": q[:3], "q": q}

    # -- reporting ---------------------------------------------------------------------------------------

    def summary(self) -> dict[str, Any]:
        """Merged into the run summary's ``plant`` entry by the runner."""
        q_final = self.world.q
        h = self.history
        track = np.array(h["tracking"]) if h["tracking"] else np.zeros((1, 6))
        slip = np.array(h["slip"], dtype=float)
        lat = np.array(h["lateral"], dtype=float)
        terr = np.abs(np.array(h["twist_error"])) if h["twist_error"] else np.zeros((0, 2))
        wheels = self.base == "wheels" and slip.size > 0
        return {
            "scene": self.world.scene.stem,
            "base": self.base,
            "features_from": "rendered" if self.rendered else "exact",
            "image_size": [self.world.camera.width, self.world.camera.height],
            "q0": self.q0.tolist(),
            "q_final": q_final.tolist(),
            "heading_change_deg": float(np.rad2deg(q_final[2] - self.q0[2])),
            "cond_max": float(np.nanmax(h["cond"])) if h["cond"] else None,
            "twist_residual_max": _nanmax(h["residual"]),
            "tracking_error_max": {
                "base_xy_m": _nanmax(track[:, :2]),
                "joints_rad": _nanmax(track[:, 2:]),
            },
            # ground truth: the simulator's chassis twist against the commanded (v, omega), and the wheel slip
            "base_twist_error_max": {"v_m_s": float(terr[:, 0].max()), "omega_rad_s": float(terr[:, 1].max())}
            if terr.size else None,
            "lateral_speed_max_m_s": float(lat.max()) if lat.size else None,
            "wheel_slip_m_s": {"max": float(slip.max()), "mean": float(slip.mean()),
                               "periods_over_stop": int((slip > self.slip_stop).sum()), "slip_stop": self.slip_stop}
            if wheels else None,
            "collision": None if self.world.collision is None else self.world.collision.message,
            "frames": self._frame,
            "extraction_error": self.extraction_summary() or None,
            "mean_seconds": self._mean_seconds(),
        }


def _nanmax(values) -> float | None:
    v = np.asarray(values, dtype=float)
    return float(np.nanmax(v)) if v.size and np.isfinite(v).any() else None


def _pose_text(cMo: np.ndarray) -> str:
    t = ", ".join(f"{x:.6f}" for x in cMo[:3, 3])
    tu = ", ".join(f"{x:.6f}" for x in np.rad2deg(pin.log3(cMo[:3, :3])))
    return f"cMo = {{ t = [{t}], thetau_deg = [{tu}] }}"


def cart_world(base: str = "wheels", scene: str | Path = "cart_room", **kwargs):
    """The world of a cart on ``base``: the room ``scene`` (``models/scenes/<scene>.xml``) with the kinematic
    cart, or ``<scene>_wheels.xml`` with the wheeled one. ``kwargs`` go to the world (width, height, ...)."""
    if base not in BASES:
        raise CartConfigError(f"cart.base: expected one of {BASES}, got {base!r}")
    if base == "kinematic":
        return CartWorld(scene, **kwargs)
    from .cart_wheels import WheeledCartWorld

    p = Path(scene)
    name = p.with_name(f"{p.stem}_wheels.xml") if p.suffix == ".xml" else f"{p.name}_wheels"
    return WheeledCartWorld(name, **kwargs)


def set_wheel_friction(world, mu: float) -> None:
    """Set the sliding friction of the wheels' tyres (and MuJoCo uses the larger of the two geoms' values, so
    the floor's too) to ``mu``: a slippery floor."""
    if not mu >= 0:
        raise CartConfigError(f"cart.wheel_friction must be >= 0, got {mu}")
    m = world.model
    for name in ("wheel_left_tyre", "wheel_right_tyre", "floor"):
        m.geom_friction[m.geom(name).id][0] = float(mu)


def cart_plant(sc, tracker_factory: Callable[..., Any] | None = None) -> CartPlant:
    """Build the cart plant of a scenario (the factory registered as ``robot = "cart"``).

    Raises:
        CartConfigError: a ``[target_motion]`` (not supported), an unknown [cart] key, a bad ``base``, ``q0`` or
            ``features``, or a ``[start] cMo`` that is not the pose ``q0`` gives (the message gives the right one).
    """
    cfg = sc.section("cart")  # validated by vservo_sim.scenario.schema.CartSection
    if sc.target_motion is not None:
        raise CartConfigError(
            f"{sc.path}: target_motion: the cart's scenes hold their walls still (a moving target runs on the ideal "
            f"camera and on the arm)"
        )
    mode, base = cfg.features, cfg.base
    q0 = np.asarray(cfg.q0 if cfg.q0 is not None else [0.0, 0.0, 0.0, *PAPER_ARM_Q], dtype=float)
    slip_stop = float(cfg.slip_stop)
    try:
        scene = scene_from(cfg.scene, sc.path.parent)
        world = cart_world(base, scene, **image_settings(sc.camera, DEFAULT_CAMERA), physics_dt=cfg.physics_dt)
    except CameraSizeError as exc:
        raise CartConfigError(f"{sc.path}: camera: {exc}") from exc
    except SceneError as exc:
        raise CartConfigError(f"{sc.path}: cart.scene: {exc}") from exc
    if cfg.joint_margin is not None:
        world.cart.rate.joint_margin = float(cfg.joint_margin)
    world.cart.locked_arm = cfg.arm == "locked"
    if cfg.wheel_friction is not None:
        try:
            set_wheel_friction(world, float(cfg.wheel_friction))
        except (CartConfigError, TypeError, ValueError) as exc:
            world.close()
            raise CartConfigError(f"{sc.path}: cart.wheel_friction: {exc}") from exc
    try:
        world.reset(q0)
    except ValueError as exc:
        world.close()
        raise CartConfigError(f"{sc.path}: cart.q0: {exc}") from exc
    # the pose q0 gives on a rigid floor (the wheeled cart then settles on its tyres by a fraction of a mm)
    cMo = inverse(world.cart.camera_pose(q0)) @ world.wMo
    tol = float(cfg.start_tol)
    err = pin.log6(as_se3(np.linalg.solve(cMo, sc.start_cMo))).vector
    if np.linalg.norm(err) > tol:
        world.close()
        raise CartConfigError(
            f"{sc.path}: start.cMo is {np.linalg.norm(err):.3g} away from the pose the cart's q0 gives: write "
            f"[start] {_pose_text(cMo)}"
        )
    try:
        return CartPlant(
            world,
            sc.plant_features,
            sc.dt,
            q0,
            rendered=mode == "rendered",
            tracker_factory=tracker_factory,
            supply_terms=sc.interaction != "desired",
            slip_stop=slip_stop,
            perturbations=sc.perturbations,
            seed=sc.seed,
        )
    except CartConfigError as exc:
        world.close()
        raise CartConfigError(f"{sc.path}: cart: {exc}") from exc

