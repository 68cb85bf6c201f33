"""An eye-in-hand arm: camera Jacobian, resolved-rate control of the camera twist, inverse kinematics.

The Pinocchio model is built from the same description that MuJoCo simulates: the shipped UR5's MJCF
(``pin.buildModelFromMJCF``), or any arm's :class:`vservo_sim.robots.description.ArmDescription`; the kinematics
agree by construction (tests/test_arm.py, tests/test_robots.py check them against ``mj_jacSite``).

The camera Jacobian ``J_c(q)`` maps ``qdot`` to the camera's twist ``T_S = (v, omega)`` expressed in
the camera's own (vision) frame: Pinocchio's ``LOCAL`` frame Jacobian of the ``camera`` site. The
control (docs/design.md, "one control period") is ``qdot = J_c+ T_S``, damped near singularities, scaled as a whole
to respect the joint velocity limits, and stopped (with a status and reason) before a joint limit.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..control.redundancy import restriction_problem, task_rows
from ..geometry import as_matrix, as_se3
from ..resources import MODELS_DIR
from ._dls import ResolvedRate, RobotCommand, resolve
from ._kinematics import frame_jacobian_dq
from ._mjcf import custom_numeric

__all__ = ["Arm", "ArmCommand", "ArmModelError", "IKError", "RestrictedTaskError", "UR5_MJCF", "UR5_HOME"]

log = logging.getLogger(__name__)

#: The generated UR5 model (models/make_ur5.py).
UR5_MJCF = MODELS_DIR / "ur5" / "ur5.xml"
#: A UR5 configuration with the camera looking straight down, elbow up, away from singularities.
UR5_HOME = np.array([0.0, -1.9, 1.9, -1.57079632679, -1.57079632679, 0.0])


class ArmModelError(ValueError):
    """The arm model cannot be used (missing camera frame, unreadable file, wrong sizes)."""


class IKError(ValueError):
    """Inverse kinematics found no configuration reaching the requested camera pose within the joint limits."""


class RestrictedTaskError(ValueError):
    """The arm's joints cannot realise a motion the task prescribes (a restricted configuration space, §3.2.7)."""


@dataclass(frozen=True)
class ArmCommand(RobotCommand):
    """The joint velocities chosen for a camera twist (``T_S_applied = J_c qdot``), and what limited them
    (:class:`vservo_sim.robots._dls.RobotCommand`)."""


class Arm:
    """Kinematics of a camera-carrying arm loaded from an MJCF file, or given as a Pinocchio model.

    Args:
        mjcf: path of the robot MJCF (the robot only, at the world origin: the base pose is ``wMb``).
        model: the arm's Pinocchio model instead (an :class:`vservo_sim.robots.description.ArmDescription`'s);
            then ``qdot_max`` is required and ``mjcf`` unused.
        camera_frame: name of the site at the camera, in the vision frame (z forward, x right, y down).
        wMb: pose of the model's world (the robot base) in the simulation world.
        qdot_max: joint velocity limits (rad/s); default: the model's ``<numeric name="*velocity_limit">``.
        rate: the damping, singularity and joint-margin settings (:class:`vservo_sim.robots._dls.ResolvedRate`,
            kept as ``rate``); default its defaults.
    """

    def __init__(
        self,
        mjcf: str | Path = UR5_MJCF,
        camera_frame: str = "camera",
        *,
        model: pin.Model | None = None,
        wMb: np.ndarray | None = None,
        qdot_max: np.ndarray | None = None,
        rate: ResolvedRate | None = None,
    ) -> None:
        if model is None:
            mjcf = Path(mjcf).resolve()
            if not mjcf.is_file():
                raise ArmModelError(f"no MJCF file at {mjcf}")
            model = pin.buildModelFromMJCF(str(mjcf))
        elif qdot_max is None:
            raise ArmModelError("an arm given as a Pinocchio model needs its qdot_max")
        self.model = model
        self.data = self.model.createData()
        if not self.model.existFrame(camera_frame):
            raise ArmModelError(f"the arm model has no frame (site) named {camera_frame!r}")
        self.camera_frame = camera_frame
        self._fid = self.model.getFrameId(camera_frame)
        self.nq = int(self.model.nq)
        if self.model.nv != self.nq:
            raise ArmModelError(f"only revolute/prismatic arms are supported (nq={self.nq}, nv={self.model.nv})")
        self.joint_names = [self.model.names[j] for j in range(1, self.model.njoints)]
        self.q_lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.q_upper = np.array(self.model.upperPositionLimit, dtype=float)
        self.qdot_max = np.asarray(qdot_max, dtype=float) if qdot_max is not None else _velocity_limits(mjcf, self.nq)
        if self.qdot_max.shape != (self.nq,) or np.any(self.qdot_max <= 0):
            raise ArmModelError(f"qdot_max must be {self.nq} positive values, got {self.qdot_max}")
        self.wMb = np.eye(4) if wMb is None else as_matrix(wMb).copy()
        self.rate = ResolvedRate() if rate is None else rate
        #: The task's prescribed twist components (:meth:`set_task`), used by an arm of fewer than six joints.
        self.task_W: np.ndarray | None = None

    # -- kinematics --------------------------------------------------------------------------------------

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (self.nq,):
            raise ValueError(f"q must have {self.nq} joint values, got {q.shape[0]}")
        return q

    def camera_pose(self, q: np.ndarray) -> np.ndarray:
        """``wMc``: the camera (vision frame) pose in the world at ``q``."""
        q = self._check_q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.wMb @ np.array(self.data.oMf[self._fid].homogeneous)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """``J_c(q)`` (6 x nq): ``T_S = J_c qdot``, the camera twist in the camera frame (Pinocchio LOCAL)."""
        q = self._check_q(q)
        return np.array(pin.computeFrameJacobian(self.model, self.data, q, self._fid, pin.LOCAL))

    # -- resolved-rate control ---------------------------------------------------------------------------

    def velocity(self, q: np.ndarray, T_S: np.ndarray, dt: float | None = None) -> ArmCommand:
        """Joint velocities realising the camera twist ``T_S``: ``qdot = J_c+ T_S`` (``_dls.resolve``).

        Damped least squares ``qdot = J^T (J J^T + lambda^2 I)^-1 T_S`` when the smallest singular value
        of ``J_c`` drops below ``rate.sigma_damp``; the whole ``qdot`` is scaled down if any joint would exceed
        its velocity limit (the twist keeps its direction). The arm stops (``qdot = 0``) when ``J_c`` is
        singular or ``cond(J_c) > rate.cond_stop``, or when a joint within ``rate.joint_margin`` of a limit (or
        one that would cross it within ``dt``) is driven towards it. With more than six joints, the null space
        of ``J_c`` keeps the joints from their limits (``rate.joint_limit_gain``); with fewer, the components of
        ``T_S`` that the task prescribes (:meth:`set_task`) are realised first.
        """
        q = self._check_q(q)
        T_S = np.asarray(T_S, dtype=float).reshape(6)
        J = self.jacobian(q)
        cmd = resolve(
            self.rate, J, T_S, q, self.q_lower, self.q_upper, self.qdot_max, self.joint_names, dt, self.task_W,
            dJ=lambda: frame_jacobian_dq(self.model, self.data, q, self._fid),
        )
        return ArmCommand(**vars(cmd))

    def set_task(self, L: np.ndarray, q: np.ndarray, allowed: np.ndarray | None = None) -> None:
        """Take the task of interaction matrix ``L`` (at ``s_d``; ``allowed``: the free camera DOFs of
        ``task.fixed``), after checking at ``q`` that the joints realise every motion it prescribes.

        The task drives its error through ``W T_S`` only (:func:`vservo_sim.control.redundancy.task_rows`); the
        arm realises it when ``W J_c`` has the rank of ``W`` and ``cond(W J_c) <= rate.cond_stop``. Always true
        for a non-singular six-joint arm; an arm of fewer joints (a restricted configuration space, §3.2.7)
        may lack a motion.

        Raises:
            RestrictedTaskError: naming the motion (camera frame) that the joints cannot give at ``q``.
        """
        q = self._check_q(q)
        W = task_rows(L, allowed)
        problem = restriction_problem(W, self.jacobian(q), self.rate.cond_stop)
        if problem is not None:
            raise RestrictedTaskError(f"{problem}, at q = [{', '.join(f'{x:.4f}' for x in q)}]")
        self.task_W = W

    # -- inverse kinematics ------------------------------------------------------------------------------

    def ik(
        self,
        wMc: np.ndarray,
        q_init: np.ndarray | None = None,
        *,
        tol: float = 1e-10,
        max_iter: int = 200,
        restarts: int = 20,
        seed: int = 0,
    ) -> np.ndarray:
        """A configuration placing the camera at ``wMc`` (damped Newton on ``log6``, in the camera frame).

        A solution from ``q_init`` (the shipped UR5's home pose, say) is taken if there is one. Otherwise the
        starts are the same for any arm: the middle of the joint ranges, then ``restarts`` configurations drawn
        within the limits (each angle within [-pi, pi]) from ``seed``; of their solutions within the joint
        limits with a non-singular Jacobian, the one farthest from every joint limit is kept (the same answer
        each time).

        Raises:
            IKError: no solution to ``tol`` was found.
        """
        target = as_se3(np.linalg.solve(self.wMb, as_matrix(wMc)))
        rng = np.random.default_rng(seed)
        lo, hi = np.maximum(self.q_lower, -np.pi), np.minimum(self.q_upper, np.pi)
        best_residual, best_q, best_margin = np.inf, None, -np.inf
        if q_init is not None:
            q, residual = self._solve_from(self._check_q(q_init), target, tol, max_iter)
            if q is not None:
                return q
            best_residual = residual
        starts = [self.middle()] + [rng.uniform(lo, hi) for _ in range(restarts)]
        for k, start in enumerate(starts):
            q, residual = self._solve_from(start, target, tol, max_iter)
            best_residual = min(best_residual, residual)
            if q is not None:
                margin = float(np.min(np.minimum(q - self.q_lower, self.q_upper - q)))
                if margin > best_margin:
                    log.debug("IK start %d: a solution %.3f rad from the limits", k, margin)
                    best_q, best_margin = q, margin
        if best_q is None:
            raise IKError(
                f"no IK solution for the camera pose within the joint limits (best residual {best_residual:.2e})"
            )
        return best_q

    def _solve_from(
        self, q: np.ndarray, target: pin.SE3, tol: float, max_iter: int
    ) -> tuple[np.ndarray | None, float]:
        """Damped Newton from ``q``: the solution (wrapped into the limits, non-singular) or None, and the residual."""
        for _ in range(max_iter):
            pin.framesForwardKinematics(self.model, self.data, q)
            err = np.array(pin.log6(self.data.oMf[self._fid].actInv(target)).vector)
            if np.linalg.norm(err) < tol:
                break
            J = self.jacobian(q)
            q = q + J.T @ np.linalg.solve(J @ J.T + 1e-10 * np.eye(6), err)
        residual = float(np.linalg.norm(err))
        q = self._wrap_into_limits(q)
        if residual >= tol or q is None:
            return None, residual
        if np.linalg.svd(self.jacobian(q), compute_uv=False)[-1] <= self.rate.sigma_damp:
            return None, residual
        return q, residual

    def middle(self) -> np.ndarray:
        """The middle of each joint's range, within [-pi, pi] (a generic start: no arm's own home pose)."""
        lo, hi = np.maximum(self.q_lower, -np.pi), np.minimum(self.q_upper, np.pi)
        return np.where(lo <= hi, (lo + hi) / 2, (self.q_lower + self.q_upper) / 2)

    def _wrap_into_limits(self, q: np.ndarray) -> np.ndarray | None:
        """Shift each revolute angle by multiples of 2 pi into the limits (closest to zero); None if impossible."""
        out = q.copy()
        for j in range(self.nq):
            candidates = out[j] + 2.0 * np.pi * np.arange(-3, 4)
            ok = candidates[
                (candidates >= self.q_lower[j] + self.rate.joint_margin)
                & (candidates <= self.q_upper[j] - self.rate.joint_margin)
            ]
            if ok.size == 0:
                return None
            out[j] = ok[np.argmin(np.abs(ok))]
        return out


def _velocity_limits(mjcf: Path, nq: int) -> np.ndarray:
    """The ``<custom><numeric name="..velocity_limit" data=".."/>`` of the MJCF (rad/s)."""
    values = custom_numeric(mjcf, lambda name: name.endswith("velocity_limit"), nq)
    if values is not None:
        return values
    raise ArmModelError(f"{mjcf.name} has no <numeric name='*velocity_limit'> with {nq} values: pass qdot_max")
