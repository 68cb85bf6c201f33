"""The two-wheeled cart with a 3-DOF arm carrying the camera (paper §5.3): camera Jacobian and control.

Configuration ``q = (x, y, phi, q1, q2, q3)``: the base pose in the plane (the slide, slide, hinge joints of
``models/cart/cart.xml``) and the arm joints. The base is a differential drive: it moves through the forward
speed ``v`` of the wheel-axle midpoint and the turning rate ``omega`` only (nonholonomic constraint), so the
controllable velocities are ``u = (v, omega, q1dot, q2dot, q3dot)`` and ``qdot = S(q) u`` with

.. math::
    S(q) = \\begin{pmatrix} \\cos\\phi & 0 & 0 \\\\ \\sin\\phi & 0 & 0 \\\\ 0 & 1 & 0 \\\\ 0 & 0 & I_3 \\end{pmatrix}

The camera twist (camera frame, ``(v, omega)``) is ``T_S = J_local(q) qdot = J_c(q) u`` with
``J_c = J_local S`` (6 x 5), ``J_local`` the Pinocchio ``LOCAL`` Jacobian of the ``camera`` site. Five inputs
for six camera DOF: ``range(J_c)`` is the 5-dimensional set of twists this robot can produce. With the arm's
first joint off the wheel-axle midpoint, it holds every translation and the rotations about the vertical
and about the arm's pitch axis (the camera's x axis); it lacks the rotation about ``up x x_c``, which is the
optical axis when the camera is level (``q2 + q3 = 0``). The control is ``u = J_c+ T_S`` (damped least
squares near singularities, scaled to the input limits): the least-squares twist, exact when ``T_S`` lies in
``range(J_c)``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..control.limits import scale_to_limits
from ..resources import MODELS_DIR
from ._dls import ResolvedRate, RobotCommand, limit_reached
from ._mjcf import custom_numeric

__all__ = [
    "Cart",
    "CartCommand",
    "CartModelError",
    "CART_MJCF",
    "JOINTS",
    "INPUTS",
    "PAPER_ARM_Q",
    "nonholonomic_map",
]

#: The generated cart model (models/make_cart.py).
CART_MJCF = MODELS_DIR / "cart" / "cart.xml"
#: Joint names, in ``q`` order.
JOINTS = ("base_x", "base_y", "base_yaw", "q1", "q2", "q3")
#: Names of the controllable velocities, in ``u`` order.
INPUTS = ("v", "omega", "q1dot", "q2dot", "q3dot")
#: The paper's initial arm configuration (§5.3): arm backward, 45 degrees down (see models/make_cart.py).
PAPER_ARM_Q = np.array([np.pi, -np.pi / 4.0, 0.0])


class CartModelError(ValueError):
    """The cart model cannot be used (missing joints or camera frame, unreadable file, wrong sizes)."""


def nonholonomic_map(q: np.ndarray) -> np.ndarray:
    """``S(q)`` (6 x 5): ``qdot = S(q) (v, omega, q1dot, q2dot, q3dot)`` for a differential-drive base."""
    phi = float(q[2])
    S = np.zeros((6, 5))
    S[0, 0], S[1, 0] = np.cos(phi), np.sin(phi)
    S[2, 1] = 1.0
    S[3:, 2:] = np.eye(3)
    return S


@dataclass(frozen=True, kw_only=True)
class CartCommand(RobotCommand):
    """The inputs chosen for a camera twist, and what limited them (:class:`vservo_sim.robots._dls.RobotCommand`:
    ``qdot = S(q) u``, ``T_S_applied = J_c u``; ``limited``: the input limits scaled ``u`` down), plus

    Attributes:
        u: ``(v, omega, q1dot, q2dot, q3dot)`` (m/s, rad/s); zero when the status is not ok.
        residual: ``|T_S - J_c u|`` before any scaling: the part of ``T_S`` outside ``range(J_c)``.
    """

    u: np.ndarray
    residual: float


class Cart:
    """Kinematics and resolved-rate control of the cart and its arm, from the MJCF MuJoCo simulates.

    Args:
        mjcf: the robot MJCF (the cart alone; its world is the simulation world).
        camera_frame: the site at the camera, in the vision frame.
        u_max: limits on ``|u_i|``; default the model's ``<numeric name="cart_input_limit">``.
        rate: as for :class:`vservo_sim.robots.Arm`.
    """

    def __init__(
        self,
        mjcf: str | Path = CART_MJCF,
        camera_frame: str = "camera",
        *,
        u_max: np.ndarray | None = None,
        rate: ResolvedRate | None = None,
    ) -> None:
        mjcf = Path(mjcf).resolve()
        if not mjcf.is_file():
            raise CartModelError(f"no MJCF file at {mjcf}")
        self.mjcf = mjcf
        self.model = pin.buildModelFromMJCF(str(mjcf))
        self.data = self.model.createData()
        names = tuple(self.model.names[j] for j in range(1, self.model.njoints))
        if names != JOINTS or self.model.nq != 6 or self.model.nv != 6:
            raise CartModelError(f"{mjcf.name}: expected the joints {JOINTS}, got {names}")
        if not self.model.existFrame(camera_frame):
            raise CartModelError(f"{mjcf.name} has no frame (site) named {camera_frame!r}")
        self._fid = self.model.getFrameId(camera_frame)
        self.q_lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.q_upper = np.array(self.model.upperPositionLimit, dtype=float)
        self.u_max = np.asarray(u_max, dtype=float) if u_max is not None else _input_limits(mjcf)
        if self.u_max.shape != (5,) or np.any(self.u_max <= 0):
            raise CartModelError(f"u_max must be 5 positive values, got {self.u_max}")
        self.rate = ResolvedRate() if rate is None else rate
        #: The arm's joints held still: the camera is rigidly attached to the base, whose two inputs (v, omega)
        #: alone move it (§5.3: then no gradient law in the image converges in general, the base cannot move
        #: sideways). Set by ``[cart] arm = "locked"``.
        self.locked_arm = False

    @property
    def driven_inputs(self) -> np.ndarray:
        """Indices of the inputs the control uses: all five, or ``(v, omega)`` with the arm locked."""
        return np.arange(2) if self.locked_arm else np.arange(5)

    @staticmethod
    def _check_q(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be 6 finite values (x, y, phi, q1, q2, q3), got {q.tolist()}")
        return q

    def camera_pose(self, q: np.ndarray) -> np.ndarray:
        """``wMc``: the camera (vision frame) in the world at ``q``."""
        q = self._check_q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array(self.data.oMf[self._fid].homogeneous)

    def jacobian_local(self, q: np.ndarray) -> np.ndarray:
        """``J_local(q)`` (6 x 6): the camera twist in its own frame per joint velocity (Pinocchio LOCAL)."""
        q = self._check_q(q)
        return np.array(pin.computeFrameJacobian(self.model, self.data, q, self._fid, pin.LOCAL))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """``J_c(q) = J_local(q) S(q)`` (6 x 5): the camera twist per input ``(v, omega, q1dot, q2dot, q3dot)``."""
        q = self._check_q(q)
        return self.jacobian_local(q) @ nonholonomic_map(q)

    def allowed_twists(self, q: np.ndarray) -> np.ndarray:
        """An orthonormal basis (6 x 5) of ``range(J_c(q))``, the camera twists the robot can produce at ``q``."""
        U, _, _ = np.linalg.svd(self.jacobian(q), full_matrices=False)
        return U

    def velocity(self, q: np.ndarray, T_S: np.ndarray, dt: float | None = None) -> CartCommand:
        """The inputs realising the camera twist ``T_S`` in the least-squares sense: ``u = J_c+ T_S``.

        Damped least squares when the smallest singular value of ``J_c`` drops below ``rate.sigma_damp``; the whole
        ``u`` is scaled down if any input would exceed its limit. The cart stops (``u = 0``) when ``J_c`` is
        singular, or when an arm joint within ``rate.joint_margin`` of a limit (or that would cross it within
        ``dt``) is driven towards it. With :attr:`locked_arm` only ``(v, omega)`` are solved for; the arm's
        rates stay zero.
        """
        q = self._check_q(q)
        T_S = np.asarray(T_S, dtype=float).reshape(6)
        S = nonholonomic_map(q)
        J = self.jacobian_local(q) @ S
        sol = self.rate.solve(J[:, self.driven_inputs], T_S)
        if sol.x is not None and self.locked_arm:  # u = (v, omega, 0, 0, 0)
            sol = replace(sol, x=np.concatenate([sol.x, np.zeros(3)]))
        if sol.x is None:
            return CartCommand(
                qdot=np.zeros(6),
                T_S_applied=np.zeros(6),
                cond=sol.cond,
                status="singular",
                message=sol.message,
                u=np.zeros(5),
                residual=float("nan"),
            )
        residual = float(np.linalg.norm(T_S - J @ sol.x))
        u, limited = scale_to_limits(sol.x, self.u_max)
        qdot = S @ u
        hit = limit_reached(q, qdot, dt, self.q_lower, self.q_upper, self.rate.joint_margin)
        if hit is not None:
            j, bound = hit
            msg = f"joint {JOINTS[j]} at {q[j]:.4f} would reach its limit {bound:.4f} (margin {self.rate.joint_margin})"
            zero = np.zeros(5)
            return CartCommand(
                qdot=S @ zero,
                T_S_applied=np.zeros(6),
                cond=sol.cond,
                damping=sol.damping,
                limited=limited,
                status="joint_limit",
                message=msg,
                u=zero,
                residual=residual,
            )
        return CartCommand(
            qdot=qdot, T_S_applied=J @ u, cond=sol.cond, damping=sol.damping, limited=limited, u=u, residual=residual
        )


def _input_limits(mjcf: Path) -> np.ndarray:
    """The ``<custom><numeric name="cart_input_limit" data=".."/>`` of the MJCF."""
    values = custom_numeric(mjcf, lambda name: name == "cart_input_limit", 5)
    if values is not None:
        return values
    raise CartModelError(f"{mjcf.name} has no <numeric name='cart_input_limit'> with 5 values: pass u_max")
