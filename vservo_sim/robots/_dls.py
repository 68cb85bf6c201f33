"""Resolved-rate control shared by the arm and the cart: damped least squares, whole-command scaling, limit stop.

Both robots realise a camera twist ``T_S`` through their camera Jacobian ``J`` (6 x n) as ``x = J+ T_S``
(``x`` the joint velocities of the arm, the inputs ``u`` of the cart):

- ``J`` is singular, and the robot stops, when its smallest singular value is below ``sigma_stop``;
- below ``sigma_damp`` the pseudo-inverse is damped (Nakamura's variable damping,
  ``lambda^2 = (1 - (sigma_min/sigma_damp)^2) damping_max^2``), ``x = J^T (J J^T + lambda^2 I)^-1 T_S``;
- the whole ``x`` is scaled down if any component exceeds its limit (the twist keeps its direction):
  :func:`vservo_sim.control.limits.scale_to_limits`, which the task's camera-twist limits use too;
- a joint within ``joint_margin`` of a limit (or that would cross it within ``dt``), driven towards it,
  stops the robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DampedSolution", "ResolvedRate", "RobotCommand", "damped_solve", "limit_reached"]


@dataclass
class ResolvedRate:
    """The settings of the resolved-rate control above, one set per robot.

    Attributes:
        sigma_damp: below this smallest singular value of ``J``, damped least squares is used (Nakamura's
            variable damping, ``lambda^2 = (1 - (sigma/sigma_damp)^2) damping_max^2``).
        damping_max: the largest damping factor (at sigma_min = 0).
        sigma_stop: below this smallest singular value the robot is declared singular and stops.
        joint_margin: a joint closer than this (rad, or m) to a limit, and commanded towards it, stops the robot.
    """

    sigma_damp: float = 0.02
    damping_max: float = 0.02
    sigma_stop: float = 1e-5
    joint_margin: float = 0.02

    def solve(self, J: np.ndarray, b: np.ndarray) -> DampedSolution:
        """:func:`damped_solve` with these settings."""
        return damped_solve(J, b, self.sigma_damp, self.damping_max, self.sigma_stop)


@dataclass(frozen=True)
class RobotCommand:
    """What a robot chose for a camera twist, and what limited it.

    Attributes:
        qdot: joint velocities (rad/s, m/s for a prismatic or wheel joint).
        T_S_applied: the camera twist those velocities produce (camera frame, (v, omega)).
        cond: condition number of ``J_c`` (sigma_max / sigma_min).
        damping: the damped-least-squares factor used (0 away from singularities).
        limited: the velocity limits scaled the whole command down.
        status: ``"ok"``, ``"joint_limit"`` or ``"singular"``; when not ok, the command is zero.
        message: why, when the status is not ok.
    """

    qdot: np.ndarray
    T_S_applied: np.ndarray
    cond: float
    damping: float = 0.0
    limited: bool = False
    status: str = "ok"
    message: str = ""


@dataclass(frozen=True)
class DampedSolution:
    """``x = J+ b``, damped near singularities.

    Attributes:
        x: the solution, or ``None`` when ``J`` is singular (``message`` says why).
        cond: condition number of ``J`` (sigma_max / sigma_min; inf when sigma_min = 0).
        lam2: the squared damping factor used (0 away from singularities).
        message: why ``J`` counts as singular; empty otherwise.
    """

    x: np.ndarray | None
    cond: float
    lam2: float = 0.0
    message: str = ""

    @property
    def damping(self) -> float:
        """The damping factor ``lambda``."""
        return float(np.sqrt(self.lam2))


def damped_solve(
    J: np.ndarray, b: np.ndarray, sigma_damp: float, damping_max: float, sigma_stop: float
) -> DampedSolution:
    """Damped least squares ``x = J^T (J J^T + lambda^2 I)^-1 b`` through the SVD of ``J`` (see the module)."""
    U, sig, Vt = np.linalg.svd(J, full_matrices=False)
    cond = float(sig[0] / sig[-1]) if sig[-1] > 0 else float("inf")
    if sig[-1] < sigma_stop:
        msg = f"camera Jacobian singular: sigma_min = {sig[-1]:.2e} < {sigma_stop:.1e} (cond {cond:.3g})"
        return DampedSolution(None, cond, message=msg)
    lam2 = 0.0
    if sig[-1] < sigma_damp:
        lam2 = (1.0 - (sig[-1] / sigma_damp) ** 2) * damping_max**2
    return DampedSolution(Vt.T @ ((sig / (sig**2 + lam2)) * (U.T @ b)), cond, lam2)


def limit_reached(
    q: np.ndarray,
    qdot: np.ndarray,
    dt: float | None,
    q_lower: np.ndarray,
    q_upper: np.ndarray,
    margin: float,
) -> tuple[int, float] | None:
    """The first joint that ``qdot`` held for ``dt`` (0 if None) drives within ``margin`` of a limit, and that limit.

    Returns:
        ``(j, bound)``, or ``None`` when every joint stays clear (or moves away from its limit).
    """
    q_next = q + qdot * (0.0 if dt is None else float(dt))
    low = (q_next < q_lower + margin) & (qdot < 0)
    high = (q_next > q_upper - margin) & (qdot > 0)
    if not np.any(low | high):
        return None
    j = int(np.flatnonzero(low | high)[0])
    return j, float(q_lower[j] if low[j] else q_upper[j])
