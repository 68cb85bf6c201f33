"""Every camera pose that gives three points their image (P3P, paper §3.3: up to four poses share an image).

OpenCV's P3P solver (``cv2.solveP3P``, Gao et al.'s and Ke and Roumeliotis' forms) on normalised coordinates
(focal length 1, the paper's camera), each solution checked by projecting the points through it: a pose that
does not give the image back to ``tol``, or puts a point behind the camera, is dropped, and the solutions of
both solvers are merged (a double root that one solver returns twice or misses counts once).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..geometry import pose

__all__ = ["p3p_poses", "project", "P3PError"]


class P3PError(ValueError):
    """The points or the image are not three finite points (or the points are collinear)."""


def project(cMo: np.ndarray, points_o: np.ndarray) -> np.ndarray:
    """``(X, Y) = (x/z, y/z)`` (n x 2) of the object points ``points_o`` (n x 3) seen from ``cMo``."""
    pc = np.asarray(points_o, dtype=float) @ cMo[:3, :3].T + cMo[:3, 3]
    return pc[:, :2] / pc[:, 2:3]


def p3p_poses(points_o: np.ndarray, xy: np.ndarray, tol: float = 1e-9) -> list[np.ndarray]:
    """The poses ``cMo`` (4 x 4 each; at most four) from which ``points_o`` (3 x 3, object frame, m) project to
    ``xy`` (3 x 2, normalised), every point in front of the camera, within ``tol`` of ``xy``; the smallest
    rotation first (then by translation), so that the order is stable."""
    P = np.asarray(points_o, dtype=float)
    x = np.asarray(xy, dtype=float)
    if P.shape != (3, 3) or x.shape != (3, 2) or not (np.isfinite(P).all() and np.isfinite(x).all()):
        raise P3PError(f"P3P needs three finite 3D points and their three images, got {P.shape} and {x.shape}")
    if np.linalg.norm(np.cross(P[1] - P[0], P[2] - P[0])) < 1e-12:
        raise P3PError("P3P needs three points that are not collinear")
    found: list[np.ndarray] = []
    for flag in (cv2.SOLVEPNP_P3P, cv2.SOLVEPNP_AP3P):
        _, rvecs, tvecs = cv2.solveP3P(P.reshape(3, 1, 3), x.reshape(3, 1, 2), np.eye(3), None, flags=flag)
        for r, t in zip(rvecs, tvecs):
            M = pose(np.asarray(t, dtype=float).ravel(), np.asarray(r, dtype=float).ravel())
            depth = P @ M[:3, :3].T[:, 2] + M[2, 3]
            if (depth <= 0).any() or np.abs(project(M, P) - x).max() > tol:
                continue
            if not any(np.abs(M - F).max() < 1e-6 for F in found):
                found.append(M)
    return sorted(found, key=_order)


def _order(M: np.ndarray) -> tuple:
    """Smallest rotation first, then by translation (rounded: a stable order of distinct poses)."""
    angle = float(np.arccos(np.clip((np.trace(M[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)))
    return (round(angle, 9), *np.round(M[:3, 3], 9).tolist())
