"""On-line estimation of the target's contribution to ``ds/dt`` (the ``ds/dt hat`` of Eq. 47).

Each control period the measured rate of the features not explained by the camera's own motion,
``y_k = (s_k - s_{k-1}) / dt - L T_S(k-1)``, is a noisy sample of the target-induced velocity ``ds/dt``.
Its running integral ``p_k = p_{k-1} + y_k dt`` is the feature displacement caused by the target alone; the
filters below track ``p`` with a constant-velocity (Kalman) or constant-acceleration (alpha-beta-gamma)
model and return its velocity. All components are filtered independently (vectorised over ``s``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["FilterError", "RawRate", "AlphaBetaGamma", "KalmanCV", "abg_gains_problem", "make_filter"]


class FilterError(ValueError):
    """Bad filter parameters."""


def abg_gains_problem(alpha: float, beta: float, gamma: float) -> str | None:
    """Why the alpha-beta-gamma gains give an unstable tracker, or None when they are stable:
    ``0 < alpha < 1``, ``0 < beta < 2``, ``gamma >= 0`` and, for ``gamma > 0``, ``gamma < 2 alpha beta / (2 - alpha)``
    (the rule :class:`AlphaBetaGamma` and the scenario schema's ``task.feedforward`` both apply)."""
    if not (0 < alpha < 1 and 0 < beta < 2 and 0 <= gamma):
        return f"need 0 < alpha < 1, 0 < beta < 2, gamma >= 0, got alpha={alpha}, beta={beta}, gamma={gamma}"
    if gamma > 0 and not gamma < 2 * alpha * beta / (2 - alpha):
        return f"gamma={gamma} >= 2 alpha beta / (2 - alpha) = {2 * alpha * beta / (2 - alpha):.6g}: unstable"
    return None


class RawRate:
    """No filtering: the estimate is the last sample ``y_k``."""

    def __init__(self, dim: int, dt: float) -> None:
        self.dim, self.dt = dim, dt
        self.reset()

    def reset(self) -> None:
        self.v = np.zeros(self.dim)

    def update(self, y: np.ndarray) -> np.ndarray:
        self.v = np.asarray(y, dtype=float).copy()
        return self.v


class AlphaBetaGamma:
    """The alpha-beta-gamma tracker on ``p`` (position, velocity, acceleration per component).

    Predict ``p+ = p + v dt + a dt^2/2``, ``v+ = v + a dt``; correct with the residual ``r = p_meas - p+``:
    ``p += alpha r``, ``v += beta r / dt``, ``a += 2 gamma r / dt^2``. Stable for ``0 < alpha < 1``,
    ``0 < beta < 2``, ``0 < gamma < 2 alpha beta / (2 - alpha)`` (a constant-acceleration law is tracked with no
    steady-state error; a constant velocity too, even with ``gamma = 0``).
    """

    def __init__(self, dim: int, dt: float, alpha: float = 0.5, beta: float = 0.2, gamma: float = 0.02) -> None:
        problem = abg_gains_problem(alpha, beta, gamma)
        if problem is not None:
            raise FilterError(f"alpha-beta-gamma: {problem}")
        self.dim, self.dt = dim, dt
        self.alpha, self.beta, self.gamma = alpha, beta, gamma
        self.reset()

    def reset(self) -> None:
        self.p_meas = np.zeros(self.dim)
        self.p = np.zeros(self.dim)
        self.v = np.zeros(self.dim)
        self.a = np.zeros(self.dim)

    def update(self, y: np.ndarray) -> np.ndarray:
        """Feed one rate sample ``y_k``; return the velocity estimate."""
        dt = self.dt
        self.p_meas = self.p_meas + np.asarray(y, dtype=float) * dt
        p = self.p + self.v * dt + 0.5 * self.a * dt * dt
        v = self.v + self.a * dt
        r = self.p_meas - p
        self.p = p + self.alpha * r
        self.v = v + (self.beta / dt) * r
        self.a = self.a + (2.0 * self.gamma / (dt * dt)) * r
        return self.v


class KalmanCV:
    """Kalman filter with a constant-velocity model on ``p`` (state ``(p, v)`` per component).

    ``x+ = F x`` with ``F = [[1, dt], [0, 1]]``, white-acceleration process noise of intensity
    ``process_noise`` (``Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]``) and a position measurement of variance
    ``measurement_noise``. The covariance is shared by all components (same model for each).
    """

    def __init__(self, dim: int, dt: float, process_noise: float = 1.0, measurement_noise: float = 1e-6) -> None:
        if not (process_noise > 0 and measurement_noise > 0):
            raise FilterError(f"Kalman: noises must be positive, got q={process_noise}, r={measurement_noise}")
        self.dim, self.dt = dim, dt
        q, r = process_noise, measurement_noise
        self.F = np.array([[1.0, dt], [0.0, 1.0]])
        self.Q = q * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
        self.R = r
        self.reset()

    def reset(self) -> None:
        self.p_meas = np.zeros(self.dim)
        self.x = np.zeros((2, self.dim))
        self.P = np.diag([self.R, 1.0])

    def update(self, y: np.ndarray) -> np.ndarray:
        """Feed one rate sample ``y_k``; return the velocity estimate."""
        self.p_meas = self.p_meas + np.asarray(y, dtype=float) * self.dt
        x = self.F @ self.x
        P = self.F @ self.P @ self.F.T + self.Q
        S = P[0, 0] + self.R
        K = P[:, 0] / S
        self.x = x + np.outer(K, self.p_meas - x[0])
        self.P = P - np.outer(K, P[0, :])
        return self.x[1]


def make_filter(kind: str, dim: int, dt: float, **params: float) -> RawRate | AlphaBetaGamma | KalmanCV | None:
    """``"none"`` -> None, ``"raw"``, ``"abg"`` or ``"kalman"`` (params: alpha, beta, gamma / process_noise,
    measurement_noise; others ignored)."""
    if kind == "none":
        return None
    if kind == "raw":
        return RawRate(dim, dt)
    if kind == "abg":
        return AlphaBetaGamma(dim, dt, **{k: params[k] for k in ("alpha", "beta", "gamma") if k in params})
    if kind == "kalman":
        keys = ("process_noise", "measurement_noise")
        return KalmanCV(dim, dt, **{k: params[k] for k in keys if k in params})
    raise FilterError(f"unknown filter {kind!r} (none, raw, abg, kalman)")
