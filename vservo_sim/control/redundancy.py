"""What an arm's joints can do for a task: redundancy (n > 6) and restriction (n < 6) of the joint space.

The task of §4 prescribes the camera twist ``T_S = -lambda e`` (Eqs. 42, 46); an arm with ``n`` joints and
camera Jacobian ``J`` (6 x n) produces ``J qdot``. Two cases differ from the six-joint arm of §5:

- ``n > 6``: ``J qdot = T_S`` leaves ``n - 6`` joint velocities free. They serve a secondary joint-space
  task, the gradient projection of Liegeois (1977), ``qdot = J+ T_S + (I - J+ J) z`` with ``z = -k grad H(q)``,
  where ``H`` (:func:`joint_limit_cost`) measures how close the joints are to their limits (the joint-limit
  avoidance of Chaumette & Marchand 2001 uses the same projection); ``J (I - J+ J) = 0``, so the camera twist
  is unchanged. The middle of the ranges is itself singular on the 7-joint arms measured (the
  Panda's and the xArm7's joint 2 at 0 aligns joints 1 and 3), so ``z`` also climbs the gradient of the log of
  Yoshikawa's (1985) manipulability ``w = sqrt(det(J J^T))`` (:func:`manipulability_gradient`).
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
    "manipulability_gradient",
    "restriction_problem",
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


def restriction_problem(W: np.ndarray, J: np.ndarray, cond_stop: float) -> str | None:
    """Why the joints (``J``, 6 x n) cannot drive a task prescribing ``W T_S`` (:func:`task_rows`), or None.

    They cannot when ``W J`` is short of rank (a motion the task needs that no joint velocity gives) or when
    ``cond(W J) > cond_stop`` (one the joints give only at a near-singular cost); the message names that
    motion in the camera frame (:func:`unrealised_twist`, :func:`describe_twist`).
    """
    cond, t = unrealised_twist(W, J)
    if cond <= cond_stop:
        return None
    why = "no joint velocity gives it" if np.isinf(cond) else f"cond(W J) {cond:.3g} > {cond_stop:.3g}"
    return (
        f"the {J.shape[1]}-joint arm cannot realise the task's {describe_twist(t)} (camera frame): {why}; "
        f"the task needs {W.shape[0]} independent camera motions (a restricted configuration space, paper 3.2.7)"
    )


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
    """The joint-limit cost ``H(q) = sum_i [(q_max,i - q_min,i)^2 / (4 (q_max,i - q_i)(q_i - q_min,i)) - 1]``.

    Zghal, Dubey & Euler's (1990) joint-range criterion, as Chan & Dubey (1995) use it: 0 for a joint in the
    middle of its range, growing without bound at a limit (so that near a limit its gradient outweighs the
    manipulability term), in place of Liegeois' quadratic. Joints without finite limits cost nothing.
    """
    mid, width = _ranges(q_lower, q_upper)
    lo, hi = mid - 0.5 * width, mid + 0.5 * width
    q = np.asarray(q, dtype=float)
    with np.errstate(invalid="ignore"):
        h = np.where(np.isfinite(width), width**2 / (4.0 * (hi - q) * (q - lo)) - 1.0, 0.0)
    return float(np.sum(h))


def joint_limit_gradient(q: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray) -> np.ndarray:
    """``grad H(q)`` of :func:`joint_limit_cost`:
    ``(q_max - q_min)^2 (2 q - q_max - q_min) / (4 (q_max - q)^2 (q - q_min)^2)`` (1/rad)."""
    mid, width = _ranges(q_lower, q_upper)
    lo, hi = mid - 0.5 * width, mid + 0.5 * width
    q = np.asarray(q, dtype=float)
    with np.errstate(invalid="ignore"):
        g = width**2 * (2.0 * q - hi - lo) / (4.0 * (hi - q) ** 2 * (q - lo) ** 2)
    return np.where(np.isfinite(width), g, 0.0)


def manipulability_gradient(J: np.ndarray, dJ: np.ndarray) -> np.ndarray:
    """``grad log w(q)``, ``w = sqrt(det(J J^T))`` (Yoshikawa 1985): ``d log w / dq_i = tr(J+ dJ/dq_i)``.

    Args:
        J: the Jacobian (m x n, full row rank).
        dJ: its derivatives ``dJ/dq_i`` (n x m x n, ``dJ[i]`` the i-th).
    """
    return np.einsum("ab,iba->i", np.linalg.pinv(J), dJ)
