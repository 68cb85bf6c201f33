"""Paper §5.3 as one sequence on the cart: wall following, the arm's half-turn, the turn around the corner.

"We give a simple example where the robot task is defined by two successive visual servoing sub-tasks": the
camera first slides along the wall (the kernel translation of the two skirting-board lines, Eqs. 58-59); then
"after a half-turn of the arm and moving q2 on zero, we have now a vertical segment on the image", and the
camera turns about the corner edge (the kernel rotation of that segment, Eq. 60).

:class:`WallAndCornerPlan` holds the settings (the values a ``wall_and_corner`` scenario declares) and
:func:`run_wall_and_corner` drives the three phases by hand on a :class:`vservo_sim.sim.cart.CartPlant`:

1. ``wall``: the lines, ``s_d`` their image at the start, ``wz`` fixed, the kernel screw at ``wall_speed``
   towards the room's corner for ``wall_duration``;
2. ``half_turn``: a joint-space move of the arm, the base still, to ``(q1 + pi, 0, 0)`` from wherever the wall
   phase left it (:func:`half_turn_target`; ``q3`` is brought to 0 too, so that the camera is level), at most
   ``joint_speed`` per joint, all joints arriving together;
3. ``corner``: the corner segment from wherever the joint move left the camera, ``s_d`` its image there, the
   kernel rotation about the edge at ``corner_speed`` (counter-clockwise seen from above: into the room) for
   ``corner_duration``.

Each visual phase's ``s_d`` is what its first image shows (measured by the tracker; the exact projection with
exact features), and ``L(s_d)`` with its kernel come from the simulator's pose at the phase's start (as the
paper's simulator does: "knowing the height of this segment, the simulator can compute the interaction
matrix"). The control itself sees only the measured features and the arm's encoders.
Each phase reports its ground-truth metrics (:mod:`vservo_sim.sim.cart_metrics`).

The room and the start (``models/scenes/cart_room*.xml``, :data:`Q0`) are chosen so that the sequence works:
the cart drives along wall A towards the corner with the arm stretched backward (the paper's ``q1 = pi,
q2 = -pi/4, q3 = 0``) and the camera looking back at the skirting board, 0.42 m from the wall; after
``wall_duration`` the half-turn swings the arm through the room side (``q1`` increases by pi, away from the
wall) to point forward, and the level camera then sees the corner edge about 1.8 m ahead, 22 degrees off its
axis, the whole segment in view; the turn about the edge then sweeps into the room (wall A behind the camera,
towards wall B).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..canonical import NO_OMEGA_Z
from ..features import FeatureSet
from ..features.line import Line
from ..features.segment import Segment
from ..task import ScrewMotion, TaskFunction, kernel_basis
from .cart_metrics import corner_metrics, wall_metrics

__all__ = [
    "Q0",
    "WallAndCornerPlan",
    "PhaseRecord",
    "wall_features",
    "corner_features",
    "half_turn_target",
    "kernel_screw",
    "servo_phase",
    "joint_move",
    "run_wall_and_corner",
]

#: The start ``(x, y, phi, q1, q2, q3)``: the cart 5 degrees off wall A's direction (pointing away from it),
#: heading for the corner; the arm stretched backward, 45 degrees down (``q1 = -pi`` is the paper's ``pi``, on
#: the side from which the half-turn swings through the room); the camera 0.42 m from wall A, 0.45 m high,
#: 3.3 m from the corner along the wall, looking back at the board 5 degrees towards the wall.
Q0 = (-2.652978963748, -0.476257051081, -0.087266462600, -np.pi, -np.pi / 4.0, 0.0)


@dataclass(frozen=True)
class WallAndCornerPlan:
    """The settings of the §5.3 sequence (what a ``wall_and_corner`` scenario declares).

    Attributes:
        q0: the cart's start.
        dt: control period (s); lam: the gain lambda of both visual phases.
        wall_speed: speed along the unit kernel screw of the wall phase (m/s), towards the corner;
            wall_duration: how long (s).
        joint_speed: the joint move's bound on each joint's rate (rad/s); joint_tol: when it has arrived (rad);
            joint_max_s: how long it may take at most (s).
        corner_speed: speed along the unit kernel screw of the corner phase (counter-clockwise about the edge);
            corner_duration: how long (s).
        ramp: both visual phases start their kernel motion softly, the speed growing from 0 over ``ramp`` s
            (the wheeled base cannot follow a step in speed; :class:`vservo_sim.task.ScrewMotion`).
    """

    q0: tuple[float, ...] = Q0
    dt: float = 0.04
    lam: float = 1.0
    wall_speed: float = 0.1
    wall_duration: float = 5.5
    joint_speed: float = 1.0
    joint_tol: float = 2e-3
    joint_max_s: float = 8.0
    corner_speed: float = 0.25
    corner_duration: float = 10.0
    ramp: float = 1.0


@dataclass
class PhaseRecord:
    """What one phase did: how it ended, per period the error norm and the camera's positions (ground truth).

    ``positions`` starts with the position at the phase's start. ``metrics`` are the phase's ground-truth
    figures; ``settings`` what it ran with (desired features, kernel screw, targets).
    """

    name: str
    kind: str
    status: str = "ok"
    message: str = ""
    periods: int = 0
    error_norm: list[float] = field(default_factory=list)
    positions: list[np.ndarray] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """JSON-ready: name, kind, status, message, periods, max/final error norm, metrics, settings."""
        en = self.error_norm
        return {
            "name": self.name,
            "kind": self.kind,
            "status": self.status,
            "message": self.message,
            "periods": self.periods,
            "error_norm_max": float(max(en)) if en else None,
            "final_error_norm": float(en[-1]) if en else None,
            **self.metrics,
            "settings": self.settings,
        }


def wall_features() -> FeatureSet:
    """The two lines of skirting board A: its foot on the floor and its top against the wall (along x)."""
    return FeatureSet([Line([0.0, -0.01, 0.0], [1.0, 0.0, 0.0]), Line([0.0, 0.0, 0.1], [1.0, 0.0, 0.0])])


def corner_features() -> FeatureSet:
    """The vertical corner edge between the boards' top (0.1 m) and the walls' top (1.6 m)."""
    return FeatureSet([Segment([0.0, 0.0, 0.1], [0.0, 0.0, 1.6])])


def half_turn_target(q_arm: np.ndarray) -> np.ndarray:
    """The paper's "half-turn of the arm and moving q2 on zero" from ``q_arm``: ``(q1 + pi, 0, 0)``.

    ``q1`` increases, which swings the arm (stretched backward along the wall, ``q1`` near ``-pi``) through the
    room's side; ``q3 -> 0`` with ``q2`` levels the camera (it stays near 0 along the wall anyway).
    """
    q_arm = np.asarray(q_arm, dtype=float).reshape(3)
    return np.array([q_arm[0] + np.pi, 0.0, 0.0])


def kernel_screw(features: FeatureSet, cdMo: np.ndarray, sense: np.ndarray, rotation: bool) -> np.ndarray:
    """The unit kernel screw of ``L(s_d)`` with ``wz`` fixed (camera frame), signed to go along ``sense``.

    ``sense`` is a world (object-frame) direction: for a translation (``rotation = False``) the screw's
    velocity points along it, for a rotation its angular velocity does.
    """
    L = features.interaction(cdMo)
    S = NO_OMEGA_Z
    Kb = S @ kernel_basis(L @ S)
    if Kb.shape[1] != 1:
        raise ValueError(f"the kernel of L with wz fixed has {Kb.shape[1]} screws, expected 1")
    k = Kb[:, 0]
    axis_c = cdMo[:3, :3] @ np.asarray(sense, dtype=float)
    part = k[3:] if rotation else k[:3]
    return k if part @ axis_c >= 0 else -k


def servo_phase(
    plant,
    name: str,
    features: FeatureSet,
    sense,
    rotation: bool,
    speed: float,
    duration: float,
    lam: float,
    ramp: float = 0.0,
) -> PhaseRecord:
    """A visual phase: ``s_d`` and ``L(s_d)`` at the current pose, the kernel screw at ``speed`` for ``duration``.

    The loop of the runner, by hand: observe, ``e = s - s_d``, ``T_S`` (Eqs. 42-47), apply. It ends early when a
    feature is lost or the plant stops (status of the observation or of the plant).
    """
    rec = PhaseRecord(name, "visual")
    cdMo = plant.world.cMo_true  # ground truth: the simulator computes L at the phase's start (see module doc)
    features.set_desired_pose(cdMo)
    plant.set_features(features)
    k = kernel_screw(features, cdMo, sense, rotation)
    task = TaskFunction(
        features.interaction(cdMo), lam, plant.dt, mode="desired", secondary=ScrewMotion(k, None, speed, ramp),
        allowed=NO_OMEGA_Z, angle_mask=features.angle_mask,
    )
    task.reset()
    rec.settings = {
        "s_d": features.s_d.tolist(), "kernel_screw": k.tolist(), "speed": speed, "duration": duration, "ramp": ramp,
    }
    limited = 0
    rec.positions.append(plant.ground_truth()["camera_position"])
    for i in range(int(round(duration / plant.dt))):
        obs = plant.observe()
        if obs.status != "ok":
            rec.status, rec.message = "lost", obs.message
            break
        if i == 0 and plant.rendered:
            # "we have now a vertical segment on the image. Taking this segment as a new feature": s_d is what
            # the first image of the phase shows (a constant extraction bias then cancels out)
            features.set_desired(obs.s)
            rec.settings["s_d"] = obs.s.tolist()
        e = features.error(obs.s)
        rec.error_norm.append(float(np.linalg.norm(e)))
        T = task.step(e, None)
        info = plant.apply(T)
        task.commit(info.T_S_applied)
        limited += bool(info.limited)
        rec.periods += 1
        rec.positions.append(plant.ground_truth()["camera_position"])
        if info.status != "ok":
            rec.status, rec.message = info.status, info.message
            break
    rec.metrics["limited_periods"] = limited
    return rec


def joint_move(plant, name: str, target: np.ndarray, speed: float, tol: float, max_s: float) -> PhaseRecord:
    """A joint-space phase: the arm to ``target`` at most ``speed`` per joint, all joints arriving together."""
    rec = PhaseRecord(name, "joints")
    target = np.asarray(target, dtype=float).reshape(3)
    rec.settings = {"target": target.tolist(), "speed": speed, "from": plant.q.tolist()}
    rec.positions.append(plant.ground_truth()["camera_position"])
    dt = plant.dt
    for _ in range(int(round(max_s / dt))):
        rem = target - plant.q
        if np.max(np.abs(rem)) < tol:
            break
        rate = rem / max(dt, float(np.max(np.abs(rem))) / speed)
        info = plant.apply_joint_velocity(rate)
        rec.periods += 1
        rec.positions.append(plant.ground_truth()["camera_position"])
        if info.status != "ok":
            rec.status, rec.message = info.status, info.message
            break
    else:
        rec.status, rec.message = "timeout", f"the arm is {np.max(np.abs(target - plant.q)):.4f} rad from its target"
    rec.metrics = {"joint_error_rad": float(np.max(np.abs(target - plant.q))), "q_arm": plant.q.tolist()}
    return rec


def _slice_stats(plant, i0: int) -> dict[str, Any]:
    """The plant's slip, lateral speed and twist residual over the periods since ``i0`` (ground truth)."""
    h = plant.history

    def nanmax(key: str) -> float | None:
        v = np.array(h[key][i0:], dtype=float)
        return float(np.nanmax(v)) if v.size and np.isfinite(v).any() else None

    return {
        "lateral_speed_max_m_s": nanmax("lateral"),
        "wheel_slip_max_m_s": nanmax("slip"),
        "twist_residual_max": nanmax("residual"),
    }


def run_wall_and_corner(plant, plan: WallAndCornerPlan | None = None) -> list[PhaseRecord]:
    """Drive the three phases on ``plant`` (a CartPlant at ``plan.q0``, reset here); one record per phase.

    A phase that ends badly (lost, collision, slip, joint limit) ends the sequence there.
    """
    plan = plan or WallAndCornerPlan()
    plant.reset()
    records: list[PhaseRecord] = []

    i0 = len(plant.history["slip"])
    wall = servo_phase(plant, "wall", wall_features(), [1.0, 0.0, 0.0], False, plan.wall_speed,
                       plan.wall_duration, plan.lam, plan.ramp)
    wall.metrics.update(**wall_metrics(wall.positions), **_slice_stats(plant, i0))
    records.append(wall)
    if wall.status != "ok":
        return records

    i0 = len(plant.history["slip"])
    move = joint_move(plant, "half_turn", half_turn_target(plant.q), plan.joint_speed, plan.joint_tol,
                      plan.joint_max_s)
    move.metrics.update(_slice_stats(plant, i0))
    move.metrics.pop("twist_residual_max", None)
    records.append(move)
    if move.status != "ok":
        return records

    i0 = len(plant.history["slip"])
    corner = servo_phase(plant, "corner", corner_features(), [0.0, 0.0, 1.0], True, plan.corner_speed,
                         plan.corner_duration, plan.lam, plan.ramp)
    corner.metrics.update(**corner_metrics(corner.positions), **_slice_stats(plant, i0))
    records.append(corner)
    return records
