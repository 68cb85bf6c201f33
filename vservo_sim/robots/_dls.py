"""Resolved-rate control shared by the arm and the cart: damped least squares, whole-command scaling, limit stop.

Both robots realise a camera twist ``T_S`` through their camera Jacobian ``J`` (6 x n) as ``x = J+ T_S``
(``x`` the joint velocities of the arm, the inputs ``u`` of the cart):

- ``J`` is singular, and the robot stops, when its smallest singular value is below ``sigma_stop``;
- below ``sigma_damp`` the pseudo-inverse is damped (Nakamura's variable damping,
  ``lambda^2 = (1 - (sigma_min/sigma_damp)^2) damping_max^2``), ``x = J^T (J J^T + lambda^2 I)^-1 T_S``;
- the whole ``x`` is scaled down if any component exceeds its limit (the twist keeps its direction):
  :func:`vservo_sim.control.limits.scale_to_limits`, which the task's camera-twist limits use too;
- a joint within ``joint_margin`` of a limit (or that would cross it within ``dt``), driven towards it,
  stops the robot;
- ``cond(J)`` above ``cond_stop`` stops it too (status ``singular``, the configuration in the message): a robot
  never drifts on into a singular configuration.

:func:`resolve` is that whole rule for an arm of any number of joints ``n``
(:mod:`vservo_sim.control.redundancy` for the two cases that differ from six joints):

- ``n > 6``: ``qdot = J+ T_S + (I - J+ J) z``, ``z = -joint_limit_gain grad H(q) + manipulability_gain
  grad log w(q)`` (Liegeois 1977; Zghal et al. 1990; Yoshikawa 1985), which leaves ``J qdot`` unchanged; the
  null-space motion within ``NULL_SPACE_SHARE`` of the joint velocity limits;
- ``n < 6`` and the task's prescribed components ``W`` known: the task first, ``W J qdot = W T_S`` (the error
  of Eq. 43 then follows Eq. 44 as it would with six joints, since ``de1/dt = C L T_S`` only sees ``W T_S``),
  solved by damped least squares; the rest of ``T_S`` (the secondary task's motion along ``Ker L``, Eq. 42)
  in the least-squares sense within ``Ker (W J)`` (task priority: Nakamura, Hanafusa & Yoshikawa 1987).
  Without ``W``, the least-squares ``qdot = J+ T_S``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..control.limits import scale_to_limits
from ..control.redundancy import joint_limit_gradient, manipulability_gradient

__all__ = ["DampedSolution", "ResolvedRate", "RobotCommand", "damped_solve", "limit_reached", "resolve"]

#: ``ResolvedRate.cond_stop`` by default: the UR5's shipped runs stay below 60 (docs/robots.md, "singular").
COND_STOP = 1e3
#: ``ResolvedRate.joint_limit_gain`` by default (1/s): the null-space joint-limit task of arms with n > 6.
JOINT_LIMIT_GAIN = 0.5
#: ``ResolvedRate.manipulability_gain`` by default (rad/s): the null-space singularity avoidance of arms with n > 6.
MANIPULABILITY_GAIN = 1.0
#: The null-space motion ``(I - J+ J) z`` (``J+ J = Vt^T Vt`` at full row rank) is scaled, as a whole, within this
#: share of the joint velocity limits before it joins ``J+ T_S``: near a limit ``grad H`` grows without bound, and
#: it must not take the whole of the limits from the camera's task.
NULL_SPACE_SHARE = 0.5


@dataclass
class ResolvedRate:
    """The settings of the resolved-rate control above, one set per robot.

    Attributes:
        sigma_damp: below this smallest singular value of ``J``, damped least squares is used (Nakamura's
            variable damping, ``lambda^2 = (1 - (sigma/sigma_damp)^2) damping_max^2``).
        damping_max: the largest damping factor (at sigma_min = 0).
        sigma_stop: below this smallest singular value the robot is declared singular and stops.
        joint_margin: a joint closer than this (rad, or m) to a limit, and commanded towards it, stops the robot.
        cond_stop: above this condition number of ``J`` the robot is declared singular and stops.
        joint_limit_gain: ``k`` of the null-space joint-limit task ``z = -k grad H(q)`` of arms with more than six
            joints (:func:`resolve`; 0 turns it off).
        manipulability_gain: ``k_w`` of the null-space term ``k_w grad log w(q)`` of those arms, away from
            singular configurations (0 turns it off).
    """

    sigma_damp: float = 0.02
    damping_max: float = 0.02
    sigma_stop: float = 1e-5
    joint_margin: float = 0.02
    cond_stop: float = COND_STOP
    joint_limit_gain: float = JOINT_LIMIT_GAIN
    manipulability_gain: float = MANIPULABILITY_GAIN

    def solve(self, J: np.ndarray, b: np.ndarray) -> DampedSolution:
        """:func:`damped_solve` with these settings."""
        return damped_solve(J, b, self.sigma_damp, self.damping_max, self.sigma_stop, self.cond_stop)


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
        Vt: the right singular vectors of ``J`` (min(m, n) x n, orthonormal rows; ``Vt^T Vt = J+ J`` at full row
            rank).
    """

    x: np.ndarray | None
    cond: float
    lam2: float = 0.0
    message: str = ""
    Vt: np.ndarray | None = None

    @property
    def damping(self) -> float:
        """The damping factor ``lambda``."""
        return float(np.sqrt(self.lam2))


def damped_solve(
    J: np.ndarray,
    b: np.ndarray,
    sigma_damp: float,
    damping_max: float,
    sigma_stop: float,
    cond_stop: float = float("inf"),
) -> DampedSolution:
    """Damped least squares ``x = J^T (J J^T + lambda^2 I)^-1 b`` through the SVD of ``J`` (see the module);
    no solution when ``sigma_min < sigma_stop`` or ``cond(J) > cond_stop``."""
    U, sig, Vt = np.linalg.svd(J, full_matrices=False)
    cond = float(sig[0] / sig[-1]) if sig[-1] > 0 else float("inf")
    if sig[-1] < sigma_stop:
        msg = f"camera Jacobian singular: sigma_min = {sig[-1]:.2e} < {sigma_stop:.1e} (cond {cond:.3g})"
        return DampedSolution(None, cond, message=msg)
    if cond > cond_stop:
        msg = f"camera Jacobian near singular: cond {cond:.3g} > {cond_stop:.3g}"
        return DampedSolution(None, cond, message=msg)
    lam2 = 0.0
    if sig[-1] < sigma_damp:
        lam2 = (1.0 - (sig[-1] / sigma_damp) ** 2) * damping_max**2
    return DampedSolution(Vt.T @ ((sig / (sig**2 + lam2)) * (U.T @ b)), cond, lam2, Vt=Vt)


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


def _show_q(q: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.4f}" for x in q) + "]"


def resolve(
    rate: ResolvedRate,
    J: np.ndarray,
    T_S: np.ndarray,
    q: np.ndarray,
    q_lower: np.ndarray,
    q_upper: np.ndarray,
    qdot_max: np.ndarray,
    joint_names: Sequence[str],
    dt: float | None = None,
    W: np.ndarray | None = None,
    dJ: Callable[[], np.ndarray] | None = None,
) -> RobotCommand:
    """The joint velocities of an n-joint arm for the camera twist ``T_S`` (the rules of the module), whole.

    Args:
        rate: the settings.
        J: the camera Jacobian at ``q`` (6 x n, camera frame).
        T_S: the camera twist asked for (6).
        q, q_lower, q_upper, qdot_max, joint_names: the configuration, the joint limits (rad, rad/s) and names.
        dt: how long ``qdot`` is held (the joint-limit stop looks that far ahead); None: now only.
        W: for ``n < 6``, the task's prescribed twist components (r x 6, orthonormal rows:
            :func:`vservo_sim.control.redundancy.task_rows`), realised first; ignored for ``n >= 6``.
        dJ: for ``n > 6``, gives ``dJ/dq_i`` (n x 6 x n) for the manipulability term; None leaves the term out.
    """
    n = J.shape[1]
    zero = np.zeros(n)
    if n < 6 and W is not None:
        qdot, cond, damping, message = _restricted(rate, J, T_S, W)
    else:
        sol = rate.solve(J, T_S)
        cond, damping, message = sol.cond, sol.damping, sol.message
        qdot = sol.x
        if qdot is not None and n > 6:
            z = -rate.joint_limit_gain * joint_limit_gradient(q, q_lower, q_upper)
            if dJ is not None and rate.manipulability_gain > 0:
                z = z + rate.manipulability_gain * manipulability_gradient(J, dJ())
            qdot = qdot + scale_to_limits(z - sol.Vt.T @ (sol.Vt @ z), NULL_SPACE_SHARE * qdot_max)[0]
    if qdot is None:
        return RobotCommand(zero, np.zeros(6), cond, status="singular", message=f"{message} at q = {_show_q(q)}")
    qdot, limited = scale_to_limits(qdot, qdot_max)
    hit = limit_reached(q, qdot, dt, q_lower, q_upper, rate.joint_margin)
    if hit is not None:
        j, bound = hit
        msg = (
            f"joint {joint_names[j]} at {q[j]:.4f} rad would reach its limit {bound:.4f} rad "
            f"(margin {rate.joint_margin} rad)"
        )
        return RobotCommand(zero, np.zeros(6), cond, damping, limited, "joint_limit", msg)
    return RobotCommand(qdot, J @ qdot, cond, damping, limited)


def _restricted(
    rate: ResolvedRate, J: np.ndarray, T_S: np.ndarray, W: np.ndarray
) -> tuple[np.ndarray | None, float, float, str]:
    """``qdot`` with ``W J qdot = W T_S`` (damped) and the rest of ``T_S`` least squares in ``Ker (W J)``;
    cond is that of ``J``, and ``J`` or ``W J`` past ``cond_stop`` (or short of rank) stops."""
    sig = np.linalg.svd(J, compute_uv=False)
    cond = float(sig[0] / sig[-1]) if sig[-1] > 0 else float("inf")
    if sig[-1] < rate.sigma_stop:
        return None, cond, 0.0, f"camera Jacobian singular: sigma_min = {sig[-1]:.2e} < {rate.sigma_stop:.1e}"
    if cond > rate.cond_stop:
        return None, cond, 0.0, f"camera Jacobian near singular: cond {cond:.3g} > {rate.cond_stop:.3g}"
    if W.shape[0] > J.shape[1]:
        return None, cond, 0.0, f"the task prescribes {W.shape[0]} twist components, more than {J.shape[1]} joints"
    b = W @ T_S
    sol = rate.solve(W @ J, b)
    if sol.x is None:
        why = sol.message.split(": ", 1)[-1]
        return None, cond, 0.0, f"the joints no longer realise the task's motions (W J: {why})"
    N = np.eye(J.shape[1]) - sol.Vt.T @ sol.Vt  # the projector on Ker (W J)
    rest = np.linalg.lstsq(J @ N, T_S - J @ sol.x, rcond=1e-9)[0]
    return sol.x + N @ rest, cond, sol.damping, ""
