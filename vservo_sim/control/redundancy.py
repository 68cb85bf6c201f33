"""What an arm's joints can do for a task: redundancy (n > 6) and restriction (n < 6) of the joint space.

The task of §4 prescribes the camera twist ``T_S = -lambda e`` (Eqs. 42, 46); an arm with ``n`` joints and
camera Jacobian ``J`` (6 x n) produces ``J qdot``. Two cases differ from the six-joint arm of §5:

- ``n > 6``: ``J qdot = T_S`` leaves ``n - 6`` joint velocities free. They serve a secondary joint-space
  task, the gradient projection of Liegeois (1977), ``qdot = J+ T_S + (I - J+ J) z`` with ``z = -k grad H(q)``,
  where ``H`` (:func:`joint_limit_cost`) is Liegeois' distance from the middle of the joint ranges (the
  joint-limit avoidance of Chaumette & Marchand 2001 uses the same projection); ``J (I - J+ J) = 0``, so the
  camera twist is unchanged.
- ``n < 6``: the camera moves in ``range(J)``, at most n-dimensional: the "restricted configuration space" of
  §3.2.7, met by the robot. The task constrains the camera only through the components ``W T_S`` that it
  prescribes (:func:`task_rows`: the row space of ``L``, plus the DOFs that ``task.fixed`` holds at zero);
  its error is driven as long as ``W J`` has the rank of ``W`` (:func:`unrealised_twist`). What the task needs
  and no joint gives is ``row(W) ∩ range(J)^⊥``.

Only numpy: no robot model here (the robots' Jacobians come from ``vservo_sim.robots``).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "RANK_RTOL",
    "describe_twist",
    "joint_limit_cost",
    "joint_limit_gradient",
    "row_basis",
    "task_rows",
    "unrealised_twist",
]

#: Singular values below ``RANK_RTOL * sigma_max`` count as zero (the rank of a task's L).
RANK_RTOL = 1e-9

_AXES = ("x", "y", "z")


def row_basis(M: np.ndarray, rtol: float = RANK_RTOL) -> np.ndarray:
    """Orthonormal rows (r x n) spanning the row space of ``M`` (k x n), ``r = rank M``."""
    _, sv, Vt = np.linalg.svd(np.atleast_2d(M), full_matrices=False)
    r = int((sv > rtol * max(sv[0] if sv.size else 0.0, 1e-300)).sum())
    return Vt[:r].copy()


def task_rows(L: np.ndarray, allowed: np.ndarray | None = None) -> np.ndarray:
    """``W`` (r x 6, orthonormal rows): the twist components a task prescribes (its error needs ``W J qdot = W T_S``).

    The row space of ``L`` (``Ker W = Ker L``, as the ``W`` of Eq. 42); with camera DOFs fixed by ``task.fixed``
    (``allowed`` the 6 x m basis of the free ones), the row space of ``L S`` among the free DOFs, plus each fixed
    DOF, which the task holds at zero.
    """
    L = np.asarray(L, dtype=float)
    if allowed is None:
        return row_basis(L)
    S = np.asarray(allowed, dtype=float)
    free = row_basis(L @ S) @ S.T
    fixed = np.eye(6)[[i for i in range(6) if not np.any(S[i])]]
    return np.vstack([free, fixed])


def unrealised_twist(W: np.ndarray, J: np.ndarray) -> tuple[float, np.ndarray]:
    """How well the joints realise what the task prescribes: ``cond(W J)`` and the twist they realise worst.

    Returns:
        ``(cond, t)``: the condition number of ``W J`` (r x n; inf when its rank is below ``r``), and the unit
        twist ``t = W^T u`` of its smallest singular value (``u`` the left singular vector): a motion the task
        needs (``t`` in ``row(W)``) that the joints give least; when the rank is short, ``t`` is orthogonal to
        ``range(J)``, a motion no joint velocity gives.
    """
    A = np.asarray(W, dtype=float) @ np.asarray(J, dtype=float)
    r = A.shape[0]
    U, sv, _ = np.linalg.svd(A, full_matrices=True)
    sig = np.zeros(r)
    sig[: sv.size] = sv
    cond = float(sig[0] / sig[-1]) if sig[-1] > RANK_RTOL * max(sig[0], 1e-300) else float("inf")
    t = W.T @ U[:, r - 1]
    return cond, t / np.linalg.norm(t)


def describe_twist(t: np.ndarray, tol: float = 0.05) -> str:
    """A camera-frame twist direction in words: ``"translation along z"``, ``"rotation about x"``, or a
    combination such as ``"0.71 translation along x + 0.71 rotation about y"`` (components below ``tol`` of
    the largest dropped; the sign chosen so that the largest is positive)."""
    t = np.asarray(t, dtype=float).reshape(6)
    t = t / np.max(np.abs(t))
    i = int(np.argmax(np.abs(t)))
    t = t if t[i] > 0 else -t
    t = t / np.linalg.norm(t)
    big = np.abs(t) >= tol * np.max(np.abs(t))
    names = [("translation along " if j < 3 else "rotation about ") + _AXES[j % 3] for j in range(6)]
    if big.sum() == 1:
        return names[i]
    terms = [f"{t[j]:.2f} {names[j]}" for j in range(6) if big[j]]
    return " + ".join(terms).replace("+ -", "- ")


def _ranges(q_lower: np.ndarray, q_upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Middle and width of each joint range; a joint without finite limits gets width inf (no cost)."""
    lo, hi = np.asarray(q_lower, dtype=float), np.asarray(q_upper, dtype=float)
    bounded = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    mid = np.where(bounded, 0.5 * (lo + hi), 0.0)
    width = np.where(bounded, hi - lo, np.inf)
    return mid, width


def joint_limit_cost(q: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray) -> float:
    """Liegeois' (1977) joint-limit cost ``H(q) = 1/2 sum_i (2 (q_i - qbar_i) / (q_max,i - q_min,i))^2``.

    Each term is the squared joint position normalised to [-1, 1] over its range: 0 in the middle, 1 at a
    limit. Joints without finite limits cost nothing.
    """
    mid, width = _ranges(q_lower, q_upper)
    x = 2.0 * (np.asarray(q, dtype=float) - mid) / width
    return float(0.5 * np.sum(x**2))


def joint_limit_gradient(q: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray) -> np.ndarray:
    """``grad H(q)`` of :func:`joint_limit_cost`: ``4 (q_i - qbar_i) / (q_max,i - q_min,i)^2`` (1/rad)."""
    mid, width = _ranges(q_lower, q_upper)
    return 4.0 * (np.asarray(q, dtype=float) - mid) / width**2
