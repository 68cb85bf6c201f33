"""The task function and its control law (paper §4, Eqs. 42-47).

With ``L`` the interaction matrix (k x 6, or k x n when some camera DOFs are fixed), the vision-based task is
``e1 = C (s - s_d)`` (Eq. 43), the task function ``e = W+ e1 + (I - W+ W) g_s`` (Eq. 42) and the camera screw
``T_S = -lambda e - de/dt_hat`` with ``de/dt_hat = W+ C ds/dt_hat + (I - W+ W) dg_s/dt`` (Eqs. 46-47).

Choice of W (documented in docs/scenarios.md): when ``L`` has full row rank, ``W = L`` (so ``C = L L+ = I``,
as in §5); otherwise ``W`` is the orthonormal basis of the row space of ``L`` given by its SVD, so that
``Ker W = Ker L`` and W has full rank. In both cases ``W+ C = L+`` and ``I - W+ W = I - L+ L``; the loop uses
those two precomputed products.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..geometry import wrap_angle

__all__ = [
    "TaskError",
    "Decomposition",
    "decompose",
    "pinv_and_projector",
    "pinv_and_projector_stack",
    "control_law",
    "limit_twists",
    "svd_reduced",
    "kernel_basis",
    "SecondaryTask",
    "TrajectoryTracking",
    "ScrewMotion",
    "GeneralCost",
    "VelocityLimits",
    "TaskFunction",
]

#: Singular values below ``RANK_RTOL * sigma_max`` count as zero (rank and kernel of L).
RANK_RTOL = 1e-9

def _private_svd():
    """The gufunc behind ``np.linalg.svd(full_matrices=False)`` for real doubles (numpy's private
    ``numpy.linalg._umath_linalg.svd_s``: the same LAPACK call, the same bits, without the Python wrapping), or
    None where this numpy has no such name; :func:`svd_reduced` then calls the public ``np.linalg.svd``.

    Measured (``benchmarks/bench_svd.py``, numpy 2.4.6, 2 shared cores, two runs): an 8 x 6 L (four points'
    ``current`` step) 13.3 / 17.9 us against 19.5 / 26.0 us for ``np.linalg.svd``, about 6-8 us (a third)
    saved per step; a stack of 1,000 (the batch) 9.4 / 12.2 ms against 11.0 / 12.1 ms, within the spread. The
    public call gives the same bits, and is what runs where the name is gone
    (tests/test_single_run_speedups.py)."""
    try:
        from numpy.linalg import _umath_linalg

        return _umath_linalg.svd_s
    except (ImportError, AttributeError):
        return None


_SVD_REDUCED = _private_svd()


def svd_reduced(L: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``U, sv, Vt`` of ``np.linalg.svd(L, full_matrices=False)`` for a float array (k x n, or a stack of them)."""
    if _SVD_REDUCED is not None and L.dtype == np.float64 and min(L.shape[-2:]) > 0:
        U, sv, Vt = _SVD_REDUCED(L, signature="d->ddd")
        # LAPACK gives NaN where it did not converge: then np.linalg.svd raises LinAlgError below
        if (math.isfinite(sv[0]) if sv.ndim == 1 else np.isfinite(sv).all()):
            return U, sv, Vt
    return np.linalg.svd(L, full_matrices=False)


def pinv_and_projector(
    L: np.ndarray, rtol: float = RANK_RTOL, *, projector: bool = True
) -> tuple[np.ndarray, np.ndarray | None, int]:
    """``L+``, ``I - L+ L`` (None unless ``projector``) and the rank of ``L``, from one SVD.

    These are the two products of Eqs. 42 and 46 (``W+ C = L+`` and ``I - W+ W = I - L+ L`` whatever W is), so
    the loop needs neither W nor C; the projector is only formed when a secondary task uses it.

    Raises:
        TaskError: ``L`` is zero (the features constrain nothing).
    """
    U, sv, Vt = svd_reduced(L)
    s0 = sv[0]
    if sv[-1] > rtol * s0:  # full rank (the usual case): no count, no slicing
        rank = sv.size
        K = (Vt.T / sv) @ U.T
        P = None if not projector else np.eye(L.shape[1]) - Vt.T @ Vt
        return K, P, rank
    rank = int((sv > rtol * max(s0, 1e-300)).sum())
    if rank == 0:
        raise TaskError("interaction matrix is zero: the features do not constrain the camera")
    Vr = Vt[:rank]
    K = (Vr.T / sv[:rank]) @ U[:, :rank].T
    P = np.eye(L.shape[1]) - Vr.T @ Vr if projector else None
    return K, P, rank


def pinv_and_projector_stack(
    L: np.ndarray, rtol: float = RANK_RTOL, *, projector: bool = True
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
    """:func:`pinv_and_projector` for a stack of M matrices (M x k x n), from one batched SVD: ``L+``
    (M x n x k), ``I - L+ L`` (M x n x n, None unless ``projector``), the ranks (M) and the singular values
    (M x min(k, n)). A zero ``L`` has rank 0 (and ``L+ = 0``): the caller says so, as the scalar form raises."""
    U, sv, Vt = svd_reduced(L)
    keep = sv > rtol * np.maximum(sv[:, 0], 1e-300)[:, None]
    rank = keep.sum(axis=1)
    Vk = np.where(keep[:, :, None], Vt, 0.0)
    Vt_T = np.swapaxes(Vk, 1, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        K = np.where(keep[:, None, :], Vt_T / sv[:, None, :], 0.0) @ np.swapaxes(U, 1, 2)
    P = np.eye(L.shape[2]) - Vt_T @ Vk if projector else None
    return K, P, rank, sv


def _times(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A x`` for one matrix (n x k) or M of them (M x n x k), and one vector (k) or M stacked (M x k)."""
    if A.ndim == 2:  # (stacked rows: the product with x^T, so that errors kept by columns need no copy)
        return A @ x if x.ndim == 1 else (A @ x.T).T
    return (A @ x[..., None])[..., 0]


def limit_twists(T: np.ndarray, vmax: np.ndarray, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """Twists ``T`` (6, or M x 6) within ``|T_i| <= vmax_i``: scaled as a whole (``scale``, the direction kept)
    or clipped per component (``clip``), and which had to be (a bool, or M)."""
    r = np.max(np.abs(T) / vmax, axis=-1)
    limited = r > 1.0
    if T.ndim == 1:
        if not limited:
            return T, limited
        return (T / r if mode == "scale" else np.clip(T, -vmax, vmax)), limited
    if limited.any():
        T = T.copy()
        if mode == "scale":
            T[limited] = T[limited] / r[limited, None]
        else:
            T[limited] = np.clip(T[limited], -vmax, vmax)
    return T, limited


def control_law(
    e_s: np.ndarray,
    K: np.ndarray,
    lam: float | np.ndarray,
    *,
    P: np.ndarray | None = None,
    secondary: SecondaryTask | None = None,
    t: float = 0.0,
    x: np.ndarray | None = None,
    ds_hat: np.ndarray | None = None,
    S: np.ndarray | None = None,
    limits: VelocityLimits | None = None,
) -> tuple[np.ndarray, np.ndarray | bool]:
    """The camera twist of Eq. 46 for one error or M stacked ones, and whether the limits changed it.

    ``T_S = S (-lambda (L+ e_s + P S^T g_s) - (L+ ds/dt_hat + P S^T dg_s/dt))`` (Eqs. 42, 46-47, with
    ``W+ C = L+`` and ``I - W+ W = P``), then bounded by ``limits`` (:func:`limit_twists`). ``TaskFunction.step``
    calls it with one error, the batch with the errors of its runs stacked.

    Args:
        e_s: ``s - s_d`` (k), or M of them (M x k).
        K: ``L+`` (n x k: the task's reduced L, or M of them, M x n x k; :func:`pinv_and_projector`).
        lam: the gain (one, or one per row).
        P: ``I - L+ L`` (n x n, or M x n x n), needed with a secondary task.
        secondary, t, x: the secondary task, the time and the integrated displacement (6, or M x 6): ``g_s`` and
            ``dg_s/dt`` are its :meth:`SecondaryTask.g` (one row) or :meth:`SecondaryTask.g_stack` (M rows).
        ds_hat: the estimated ``ds/dt`` of a moving target (k, or M x k), or None.
        S: the 6 x n basis of the allowed camera motions (fixed DOFs removed), or None.
        limits: velocity bounds (their ``vmax`` and ``mode``; :meth:`VelocityLimits.apply` counts the hits).
    """
    e = _times(K, e_s)
    dedt = None if ds_hat is None else _times(K, ds_hat)
    if secondary is not None:
        if e_s.ndim == 1:
            gs, dg = secondary.g(t, x), secondary.dg_dt(t, x)
        else:
            gs, dg = secondary.g_stack(t, x), secondary.dg_dt_stack(t, x)
        if S is not None:
            gs, dg = _times(S.T, gs), _times(S.T, dg)
        e = e + _times(P, gs)
        dedt = _times(P, dg) if dedt is None else dedt + _times(P, dg)
    neg = -lam if isinstance(lam, float) else -np.asarray(lam)[..., None]
    T = neg * e if dedt is None else neg * e - dedt
    if S is not None:
        T = _times(S, T)
    if limits is None:
        return T, False
    return limit_twists(T, limits.vmax, limits.mode)


class TaskError(ValueError):
    """The task cannot be built as asked (a bad matrix shape, a secondary task along a constrained axis, ...)."""


@dataclass(frozen=True)
class Decomposition:
    """``W``, ``C``, ``W+`` for one interaction matrix, and the two products the control law uses."""

    W: np.ndarray
    C: np.ndarray
    W_pinv: np.ndarray
    K: np.ndarray  #: ``W+ C`` (= ``L+``)
    P: np.ndarray  #: ``I - W+ W``, the orthogonal projector on ``Ker L``
    rank: int


def decompose(L: np.ndarray, rtol: float = RANK_RTOL) -> Decomposition:
    """W, C = W L+ and W+ for ``L`` (Eqs. 42-43): W = L if L has full row rank, else an orthonormal row-space basis."""
    L = np.asarray(L, dtype=float)
    if L.ndim != 2 or L.shape[0] == 0:
        raise TaskError(f"interaction matrix must be k x n with k >= 1, got shape {L.shape}")
    U, sv, Vt = svd_reduced(L)
    rank = int((sv > rtol * max(sv[0], 1e-300)).sum()) if sv.size else 0
    if rank == 0:
        raise TaskError("interaction matrix is zero: the features do not constrain the camera")
    L_pinv = (Vt[:rank].T / sv[:rank]) @ U[:, :rank].T
    if rank == L.shape[0]:
        W = L
        W_pinv = L_pinv
    else:
        W = Vt[:rank]
        W_pinv = W.T
    C = W @ L_pinv
    n = L.shape[1]
    P = np.eye(n) - Vt[:rank].T @ Vt[:rank]
    return Decomposition(W=W, C=C, W_pinv=W_pinv, K=L_pinv, P=P, rank=rank)


def kernel_basis(L: np.ndarray, rtol: float = RANK_RTOL) -> np.ndarray:
    """An orthonormal basis of ``Ker L`` (n x N), each column signed so its largest entry is positive."""
    L = np.asarray(L, dtype=float)
    _, sv, Vt = np.linalg.svd(L, full_matrices=True)
    rank = int((sv > rtol * max(sv[0] if sv.size else 0.0, 1e-300)).sum())
    Kb = Vt[rank:].T.copy()
    for j in range(Kb.shape[1]):
        i = np.argmax(np.abs(Kb[:, j]))
        if Kb[i, j] < 0:
            Kb[:, j] *= -1
    return Kb


class SecondaryTask(ABC):
    """A secondary cost h_s given by its gradient ``g_s(t, x)`` and ``dg_s/dt(t, x)`` (Eq. 42, 47).

    ``t`` is the time since the start and ``x`` the camera displacement integrated from the commanded twist
    along each of the six camera axes (``x(0) = 0``).
    """

    def bind(self, P: np.ndarray) -> None:
        """Called once with the 6x6 projector ``I - W+ W`` at ``s_d`` (for weights that depend on it).

        The default keeps no state; :class:`TrajectoryTracking` derives its automatic weights here.
        """
        return None

    @abstractmethod
    def g(self, t: float, x: np.ndarray) -> np.ndarray:
        """The gradient ``g_s`` of the secondary cost (6-vector)."""

    @abstractmethod
    def dg_dt(self, t: float, x: np.ndarray) -> np.ndarray:
        """Its partial derivative in time ``dg_s/dt`` (6-vector)."""

    def g_stack(self, t: float, X: np.ndarray) -> np.ndarray:
        """:meth:`g` for M displacements ``X`` (M x 6) at the same ``t``: M x 6 (row by row by default)."""
        return np.array([self.g(t, x) for x in X]).reshape(len(X), 6)

    def dg_dt_stack(self, t: float, X: np.ndarray) -> np.ndarray:
        """:meth:`dg_dt` for M displacements ``X`` (M x 6): M x 6 (row by row by default)."""
        return np.array([self.dg_dt(t, x) for x in X]).reshape(len(X), 6)


class TrajectoryTracking(SecondaryTask):
    """Constant velocities ``V`` along the camera axes (Eqs. 52-53): ``g_s = beta (x - V t)``, ``dg_s/dt = -beta V``.

    Args:
        V: the 6 desired velocities (m/s, rad/s), 0 where no motion is asked.
        beta: the 6 weights, or None for ``beta_i = 1 / P_ii`` on the axes where ``V_i != 0`` (and 0 elsewhere),
            which makes the velocity along axis i equal ``V_i`` once ``e = 0`` (for the cylinder of §5.1 this is
            ``beta_x = l / (1 + rho_d^2)^2`` and ``beta_y = 1``, Eq. 54).
    """

    def __init__(self, V: np.ndarray, beta: np.ndarray | None = None) -> None:
        self.V = np.asarray(V, dtype=float).reshape(6)
        self.beta = None if beta is None else np.asarray(beta, dtype=float).reshape(6)
        self._bV = None if self.beta is None else self.beta * self.V

    def bind(self, P: np.ndarray) -> None:
        if self.beta is not None:
            return
        d = np.diag(P)
        moving = self.V != 0
        if (d[moving] < 1e-9).any():
            bad = [i for i in np.flatnonzero(moving) if d[i] < 1e-9]
            raise TaskError(f"trajectory tracking along camera axes {bad}: those motions are constrained by the task")
        self.beta = np.where(moving, 1.0 / np.where(moving, d, 1.0), 0.0)
        self._bV = self.beta * self.V

    def g(self, t: float, x: np.ndarray) -> np.ndarray:
        return self.beta * (x - self.V * t)

    def dg_dt(self, t: float, x: np.ndarray) -> np.ndarray:
        return -self._bV

    def g_stack(self, t: float, X: np.ndarray) -> np.ndarray:
        return self.beta * (X - self.V * t)

    def dg_dt_stack(self, t: float, X: np.ndarray) -> np.ndarray:
        return np.broadcast_to(-self._bV, X.shape)


class ScrewMotion(SecondaryTask):
    """Drive the camera along a screw ``(V, omega)`` given at ``point`` (camera frame): ``g_s = 0``,
    ``dg_s/dt = -speed * screw(O)``, so that ``T_S = speed * (I - W+ W) screw(O)`` once ``e1 = 0``.

    ``ramp`` (s) > 0 starts the motion softly: the speed grows linearly from 0 to ``speed`` over the first
    ``ramp`` seconds (a robot with bounded accelerations, e.g. a cart on its wheels, cannot follow a step)."""

    def __init__(
        self, screw: np.ndarray, point: np.ndarray | None = None, speed: float = 1.0, ramp: float = 0.0
    ) -> None:
        S = np.asarray(screw, dtype=float).reshape(6).copy()
        if point is not None:
            S[:3] = S[:3] - np.cross(S[3:], np.asarray(point, dtype=float).reshape(3))  # V(O) = V(m) + omega x mO
        if not ramp >= 0:
            raise TaskError(f"screw motion ramp must be >= 0 s, got {ramp}")
        self.screw = S
        self.ramp = float(ramp)
        self._dg = -speed * S
        self._zero = np.zeros(6)

    def g(self, t: float, x: np.ndarray) -> np.ndarray:
        return self._zero

    def dg_dt(self, t: float, x: np.ndarray) -> np.ndarray:
        if self.ramp > 0.0 and t < self.ramp:
            return self._dg * (max(t, 0.0) / self.ramp)
        return self._dg

    def g_stack(self, t: float, X: np.ndarray) -> np.ndarray:
        return np.zeros(X.shape)

    def dg_dt_stack(self, t: float, X: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.dg_dt(t, X[0] if len(X) else self._zero), X.shape)


class GeneralCost(SecondaryTask):
    """Any secondary cost, given by the callables ``g_s(t, x)`` and ``dg_s/dt(t, x)`` (6-vectors)."""

    def __init__(self, g: Callable[[float, np.ndarray], np.ndarray], dg_dt: Callable[[float, np.ndarray], np.ndarray]):
        self._g, self._dg = g, dg_dt

    def g(self, t: float, x: np.ndarray) -> np.ndarray:
        return np.asarray(self._g(t, x), dtype=float).reshape(6)

    def dg_dt(self, t: float, x: np.ndarray) -> np.ndarray:
        return np.asarray(self._dg(t, x), dtype=float).reshape(6)


class VelocityLimits:
    """Bounds on ``|T_S_i|``. ``mode="clip"`` clips each component; ``"scale"`` scales the whole twist so that
    every component is within its bound (direction kept). Each hit is counted (``hits``) and flagged."""

    def __init__(self, vmax: np.ndarray, mode: str = "scale") -> None:
        self.vmax = np.asarray(vmax, dtype=float).reshape(6)
        if not (self.vmax > 0).all():
            raise TaskError(f"velocity limits must be positive, got {self.vmax.tolist()}")
        if mode not in ("clip", "scale"):
            raise TaskError(f"velocity limit mode must be clip or scale, got {mode!r}")
        self.mode = mode
        self.hits = 0

    def apply(self, T_S: np.ndarray) -> tuple[np.ndarray, bool]:
        """``T_S`` within the bounds (:func:`limit_twists`), and whether it had to be (counted in ``hits``)."""
        T, limited = limit_twists(T_S, self.vmax, self.mode)
        self.hits += bool(limited)
        return T, bool(limited)


class TaskFunction:
    """The control law of Eqs. 42-47 for one feature set.

    Args:
        L_d: interaction matrix at ``s_d`` (k x 6), used in ``desired`` and ``mean`` modes and for the secondary
            task's weights.
        lam: the gain lambda of Eq. 44 (1/s).
        dt: control period (s), for the integrated displacement ``x`` and the target-motion estimate.
        mode: ``desired`` (L at s_d, computed once), ``current`` (L at each step), ``mean`` (their mean).
        secondary: a :class:`SecondaryTask`, or None.
        limits: :class:`VelocityLimits`, or None.
        estimator: a filter from :mod:`vservo_sim.control.filters` for ``ds/dt hat`` (Eq. 47), or None.
        allowed: 6 x n basis of the camera motions allowed (fixed DOFs removed), or None for all six.
        angle_mask: which components of ``s`` are angles (their differences are wrapped).
    """

    def __init__(
        self,
        L_d: np.ndarray,
        lam: float,
        dt: float,
        *,
        mode: str = "desired",
        secondary: SecondaryTask | None = None,
        limits: VelocityLimits | None = None,
        estimator=None,
        allowed: np.ndarray | None = None,
        angle_mask: np.ndarray | None = None,
    ) -> None:
        if mode not in ("desired", "current", "mean"):
            raise TaskError(f"interaction mode must be desired, current or mean, got {mode!r}")
        if not lam > 0 or not dt > 0:
            raise TaskError(f"lambda and dt must be positive, got lambda={lam}, dt={dt}")
        self.L_d = np.asarray(L_d, dtype=float)
        if self.L_d.ndim != 2 or self.L_d.shape[1] != 6:
            raise TaskError(f"L at s_d must be k x 6, got shape {self.L_d.shape}")
        self.lam, self.dt, self.mode = float(lam), float(dt), mode
        self.S = None if allowed is None else np.asarray(allowed, dtype=float)
        self.secondary, self.limits, self.estimator = secondary, limits, estimator
        k = self.L_d.shape[0]
        self.angle_mask = np.zeros(k, bool) if angle_mask is None else np.asarray(angle_mask, bool)
        if self.angle_mask.shape != (k,):
            raise TaskError(f"angle_mask must have one entry per feature component ({k}), got {self.angle_mask.shape}")
        self._has_angles = bool(self.angle_mask.any())
        self.desired = decompose(self.reduced(self.L_d))
        if secondary is not None:
            secondary.bind(self._full_projector(self.desired.P))
        self.reset()

    def reduced(self, L: np.ndarray) -> np.ndarray:
        """``L S``: L (k x 6, or a stack M x k x 6) on the allowed camera motions (itself with all six)."""
        return L if self.S is None else L @ self.S

    def driving_L(self, L_c: np.ndarray, mode: str | None = None) -> np.ndarray:
        """The L whose pseudo-inverse drives a step in ``mode`` (default the task's) from the current ``L_c``
        (one, or a stack M x k x 6): ``L_c`` itself (``current``) or ``(L_d + L_c) / 2`` (``mean``)."""
        return L_c if (mode or self.mode) == "current" else 0.5 * (self.L_d + L_c)

    def _full_projector(self, P: np.ndarray) -> np.ndarray:
        return P if self.S is None else self.S @ P @ self.S.T

    @property
    def projector(self) -> np.ndarray:
        """``I - W+ W`` at s_d, as a 6x6 matrix acting on camera twists."""
        return self._full_projector(self.desired.P)

    def reset(self) -> None:
        """Back to t = 0, zero integrated displacement, filters emptied."""
        self.t = 0.0
        self.x = np.zeros(6)
        self.limited = False
        self._prev_e: np.ndarray | None = None
        self._prev_move: np.ndarray | None = None
        self._uncommitted = False  # a step() whose twist has not been commit()ted yet
        self.ds_hat = np.zeros(self.L_d.shape[0])
        if self.limits is not None:
            self.limits.hits = 0
        if self.estimator is not None:
            self.estimator.reset()

    def _matrices(
        self, L_c: np.ndarray | None, weights: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.mode == "desired":
            if weights is None:
                return self.desired.K, self.desired.P, self.L_d
            L = self.L_d
        else:
            if L_c is None:
                raise TaskError(f"interaction mode {self.mode!r} needs the current L (features and 3D terms)")
            L = self.driving_L(L_c)
        if weights is None:
            K, P, _ = pinv_and_projector(self.reduced(L), projector=self.secondary is not None)
            return K, P, L
        # the weighted task: W+ C = (D L)+ D, I - W+ W = I - (D L)+ (D L), D = diag(weights)
        K, P, _ = pinv_and_projector(self.reduced(weights[:, None] * L), projector=self.secondary is not None)
        return K * weights[None, :], P, L

    def step(self, e_s: np.ndarray, L_c: np.ndarray | None = None, weights: np.ndarray | None = None) -> np.ndarray:
        """The twist ``T_S`` (Eq. 46) for the feature error ``e_s = s - s_d`` (angles wrapped).

        ``L_c`` is the current interaction matrix (needed in ``current`` and ``mean`` modes). ``weights`` (one per
        component, in [0, 1]) weight features in and out of the task (§3.2.5, "a process handling in a smooth way
        edge occurrence and removal"): ``C = (D L)+ D`` and ``W = D L`` in Eqs. 42-43, ``D = diag(weights)``, after
        Garcia-Aracil et al. (2005); a component of weight 0 has no effect, all weights 1 give the unweighted
        task. Call :meth:`commit` with the twist actually applied before the next step.
        """
        if self._uncommitted:
            raise TaskError("step() twice without commit(): call commit(T_S_applied) after each step")
        K, P, L = self._matrices(L_c, weights)
        ds_hat = None
        if self.estimator is not None:
            if self._prev_e is not None:
                de = e_s - self._prev_e
                if self._has_angles:
                    de[self.angle_mask] = wrap_angle(de[self.angle_mask])
                self.ds_hat = self.estimator.update(de / self.dt - self._prev_move)
            self._prev_e = e_s.copy()
            ds_hat = self.ds_hat
        T, limited = control_law(e_s, K, self.lam, P=P, secondary=self.secondary, t=self.t, x=self.x, ds_hat=ds_hat,
                                 S=self.S, limits=self.limits)
        if self.limits is not None:
            self.limits.hits += bool(limited)
            self.limited = bool(limited)
        if self.estimator is not None:
            self._L_last = L
        self._uncommitted = True
        return T

    def commit(self, T_S_applied: np.ndarray) -> None:
        """Advance time by dt with the twist that was applied (integrates ``x``; feeds the estimator).

        Raises:
            TaskError: no :meth:`step` is waiting for its commit.
        """
        if not self._uncommitted:
            raise TaskError("commit() without a step(): each commit() follows the step() whose twist was applied")
        self._uncommitted = False
        self.t += self.dt
        self.x += T_S_applied * self.dt
        if self.estimator is not None:
            self._prev_move = self._L_last @ T_S_applied
