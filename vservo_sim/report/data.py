"""What a report shows of a run: :class:`RunData`, filled from a recording (:mod:`.reading`) or in memory."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class ImageView:
    """The camera image at one iteration, with the features drawn in pixels.

    ``image`` is the recorded RGB frame, or None (ideal mode: a blank image plane is drawn). ``current`` and
    ``desired`` are ``(strips, points)``: a list of ``(m, 2)`` polylines and an ``(p, 2)`` array of points.
    """

    iteration: int
    image: np.ndarray | None
    current: tuple[list[np.ndarray], np.ndarray]
    desired: tuple[list[np.ndarray], np.ndarray]


def no_drawing() -> tuple[list[np.ndarray], np.ndarray]:
    return [], np.zeros((0, 2))


@dataclass
class RunData:
    """A run as the paper's Figures 6 and 7 show it. Series share the time axis ``t``.

    Attributes:
        name: the scenario's name (the figure's title).
        t: ``(n,)`` times (s) of the iterations ``iterations``.
        labels: the names of the components of ``s``.
        error: ``(n, k)`` ``s - s_d`` per component (angles wrapped).
        error_norm: ``(n,)`` ``||s - s_d||``.
        T_S: ``(n, 6)`` the camera screw ``(v, omega)`` sent (Eq. 3); NaN where none was sent.
        wMc: ``(n, 4, 4)`` the camera pose in the world (NaN where unknown).
        K, width, height: the camera's intrinsic matrix and image size (pixels).
        targets: 3D polylines ``(m, 3)`` of the targets, in the world.
        target_points: ``(p, 3)`` target points in the world.
        start, end: the camera image at the first and the last iteration.
        robot_start, robot_end: ``(m, 3)`` the robot's link origins in order (its stick figure) at the first and
            the last iteration, or None (the free camera).
        base_path: ``(p, 3)`` the path of the robot's first link (the cart's chassis) up to the end, or None.
        qdot: ``(n, j)`` joint velocities, or None (the free camera).
        cond_J: ``(n,)`` condition number of the robot's Jacobian, or None.
        transitions: ``(iteration, name)`` of each phase or task change, marked on every time plot.
        summary: the run's summary, or None.
        qdot_names: what each column of ``qdot`` is, with its unit (``"v (m/s)"``), or None (unknown).
        room: the scene's fixed boxes and planes (floor, walls), ``{name, kind, centre, half_sizes, R}``.
        robot_poses: ``(iteration, (m, 3))`` the robot's stick figure at each recorded view step.
    """

    name: str
    t: np.ndarray
    iterations: np.ndarray
    labels: list[str]
    error: np.ndarray
    error_norm: np.ndarray
    T_S: np.ndarray
    wMc: np.ndarray
    K: np.ndarray
    width: int
    height: int
    targets: list[np.ndarray] = field(default_factory=list)
    target_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    start: ImageView | None = None
    end: ImageView | None = None
    robot_start: np.ndarray | None = None
    robot_end: np.ndarray | None = None
    base_path: np.ndarray | None = None
    qdot: np.ndarray | None = None
    cond_J: np.ndarray | None = None
    transitions: list[tuple[int, str]] = field(default_factory=list)
    summary: dict[str, Any] | None = None
    qdot_names: list[str] | None = None
    room: list[dict[str, Any]] = field(default_factory=list)
    robot_poses: list[tuple[int, np.ndarray]] = field(default_factory=list)

    def joint_moves(self) -> list[tuple[int, int]]:
        """``(first, last)`` iterations of each joint-space phase (its T_S is the twist the arm produces, not
        a servo command), from the summary's phases."""
        out = []
        for ph in (self.summary or {}).get("phases") or []:
            if ph.get("type") == "joints" and ph.get("periods"):
                out.append((int(ph["start_iteration"]), int(ph["start_iteration"]) + int(ph["periods"])))
        return out

    def time_of(self, iteration: int) -> float:
        """The time (s) of ``iteration`` (interpolated between logged iterations)."""
        return float(np.interp(iteration, self.iterations, self.t))
