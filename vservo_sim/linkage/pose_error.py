"""The final pose error of a run, split along and outside the task's free motions (the kernel of L at s_d, §3).

A camera whose image converged (``s = s_d``) stands at the desired pose only up to the motions the features
leave free: the kernel of ``L(s_d)`` (the virtual linkage, §3.1), which the task leaves free by design, and,
when the image has more than one pose for ``s_d``, another pose altogether (three points: up to four poses
with the same image, §3.3). The split below tells the two apart.

Definition. Let ``cdMc = cdMo cMo^-1`` be the pose of the final camera frame ``c`` in the desired camera
frame ``c_d``, and ``xi = log(cdMc) = (v, omega)`` (Pinocchio's SE(3) log) its twist: the constant camera twist,
in ``c_d`` at its optical centre, that carries the camera from the desired pose to the final one in unit time
(``wMc = wMc_d exp(xi)``, the convention of ``IdealPlant``). ``L(s_d)`` maps exactly such twists to ``ds/dt``.
With ``K`` an orthonormal basis (6 x N) of ``ker L(s_d)`` in R^6 (over all six camera motions, whatever
``task.fixed`` holds still: a motion that leaves the image unchanged is one the image cannot tell, whether
the robot may make it or not) and ``P = K K^T``:

- ``along = P xi``: the part the image cannot see (zero when the linkage is rigid, N = 0);
- ``outside = xi - P xi = L+ L xi``: the part in the row space of L, the least twist with the same
  first-order image change ``L outside = L xi``. It vanishes exactly when ``xi`` is a free motion.

Each part is reported as the norm of its linear part (m) and of its angular part (degrees). The projection is
orthogonal for the inner product ``v1.v2 + omega1.omega2`` on twists at the desired optical centre, i.e. one
metre counts as one radian: whether ``outside`` vanishes does not depend on that choice, its size does (the
shipped scenes stand about 1 m from their targets). The total error is the distance between the optical
centres (m) and the rotation angle between the frames (degrees); with a rotation, ``|v|`` of the twist is
not that distance (a turn about an axis away from the optical centre moves it along an arc).
``reached_desired_pose``: both norms of ``outside`` within :class:`PoseTolerance` (``task.pose_tolerance``).

Why the log: the poses with the desired image that the task can slide along form the orbit of the linkage's
motions, a subgroup of SE(3) whose Lie algebra is ``ker L(s_d)`` for the shipped linkages (prismatic,
revolute, cylindrical, planar, spherical, rigid); the log of a subgroup's element lies in its algebra (rotations below
pi), so a pose reached by a free motion, however large, has ``outside = 0`` up to rounding, without
linearisation (``tests/test_pose_verdict.py`` checks it for 30 degrees and 0.5 in twist norm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import inverse, log_pose
from .kernel import analyse

__all__ = ["PoseTolerance", "kernel_basis", "pose_error_twists", "split", "pose_verdicts", "NO_DESIRED_POSE"]

#: What a summary says when the desired value is given as ``s`` alone.
NO_DESIRED_POSE = "no desired pose to compare with: the desired is given as s alone"


@dataclass(frozen=True)
class PoseTolerance:
    """How far outside ``ker L(s_d)`` a final pose may be and still count as the desired pose (both bounds).

    The defaults sit between what a converged run leaves and another pose with the same image: the shipped
    rendered runs end 0.4-3.7 mm and below 0.06 deg outside the kernel (the extraction's bias), the ideal ones
    below 2e-6 m; three points' other poses are 0.28 m and 16 deg away (docs/studies/p3p.md)."""

    translation_m: float = 1e-2
    rotation_deg: float = 0.5


def kernel_basis(L_d: np.ndarray) -> np.ndarray:
    """An orthonormal basis (6 x N) of ``ker L(s_d)`` over all six camera motions (:func:`analyse`'s rank
    decision; its readable basis re-orthonormalised, since its columns mix translations and screws)."""
    K = analyse(L_d).kernel
    if K.shape[1] == 0:
        return np.zeros((6, 0))
    U, _, _ = np.linalg.svd(K, full_matrices=False)
    return U


def pose_error_twists(desired_cMo: np.ndarray, cMo: np.ndarray) -> np.ndarray:
    """``xi = log(cdMo cMo^-1)`` (N x 6, linear part first) for N final poses ``cMo`` (N x 4 x 4)."""
    cMo = np.asarray(cMo, dtype=float).reshape(-1, 4, 4)
    cdMo = np.asarray(desired_cMo, dtype=float)
    return np.array([log_pose(cdMo @ inverse(M)) for M in cMo]).reshape(-1, 6)


def split(xi: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(P xi, xi - P xi)`` for twists ``xi`` (N x 6) and an orthonormal kernel basis ``K`` (6 x N_k)."""
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    along = xi @ K @ K.T
    return along, xi - along


def _part(tw: np.ndarray) -> dict[str, Any]:
    return {
        "translation_m": float(np.linalg.norm(tw[:3])),
        "rotation_deg": math.degrees(float(np.linalg.norm(tw[3:]))),
        "twist": [float(x) for x in tw],
    }


def pose_verdicts(
    final_cMo: np.ndarray,
    desired_cMo: np.ndarray | None,
    L_d: np.ndarray | None,
    tol: PoseTolerance = PoseTolerance(),
    why_none: str = NO_DESIRED_POSE,
) -> list[dict[str, Any]]:
    """The verdict of N runs (``final_cMo``: N x 4 x 4, or one 4 x 4), one dict each, summary-ready:

    - ``pose_error``: ``{translation_m, rotation_deg, along_kernel: {translation_m, rotation_deg, twist},
      outside_kernel: {...}, kernel_dim}`` (module docstring), or None without a desired pose;
    - ``reached_desired_pose``: the outside part within ``tol`` (both bounds), or None without a desired pose;
    - ``pose_verdict``: one sentence saying which.

    ``desired_cMo`` None (the desired given as ``s``): every run gets ``why_none``.
    """
    poses = np.asarray(final_cMo, dtype=float).reshape(-1, 4, 4)
    if desired_cMo is None or L_d is None:
        return [{"pose_error": None, "reached_desired_pose": None, "pose_verdict": why_none} for _ in poses]
    K = kernel_basis(L_d)
    out = []
    finite = np.isfinite(poses).all(axis=(1, 2))
    xi = np.full((len(poses), 6), np.nan)
    if finite.any():
        xi[finite] = pose_error_twists(desired_cMo, poses[finite])
    along, outside = split(xi, K)
    cdMo = np.asarray(desired_cMo, dtype=float)
    for M, ok, a, o in zip(poses, finite, along, outside):
        if not ok:
            out.append({"pose_error": None, "reached_desired_pose": False,
                        "pose_verdict": "the final pose is not finite: no pose error"})
            continue
        cdMc = cdMo @ inverse(M)
        err = {
            "translation_m": float(np.linalg.norm(cdMc[:3, 3])),
            "rotation_deg": math.degrees(float(np.linalg.norm(log_pose(cdMc)[3:]))),
            "along_kernel": _part(a),
            "outside_kernel": _part(o),
            "kernel_dim": int(K.shape[1]),
        }
        ot, orot = err["outside_kernel"]["translation_m"], err["outside_kernel"]["rotation_deg"]
        reached = ot <= tol.translation_m and orot <= tol.rotation_deg
        dist = f"{ot:.3g} m and {orot:.3g} deg outside ker L(s_d)"
        if reached:
            free = err["along_kernel"]
            verdict = f"reached the desired pose ({dist}" + (
                f"; {free['translation_m']:.3g} m and {free['rotation_deg']:.3g} deg along the free motions)"
                if K.shape[1] else ")"
            )
        else:
            verdict = f"not at the desired pose: {dist} (tolerance {tol.translation_m:g} m, {tol.rotation_deg:g} deg)"
        out.append({"pose_error": err, "reached_desired_pose": bool(reached), "pose_verdict": verdict})
    return out
