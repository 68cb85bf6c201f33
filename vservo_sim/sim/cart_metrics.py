"""Ground-truth metrics of the §5.3 phases over a sequence of camera positions (from the simulator, labelled).

Pure functions of the camera's world positions ``p`` (n x 3), as :meth:`vservo_sim.sim.cart.CartPlant.ground_truth`
gives them each period. They measure how well a kernel motion (paper §5.3) did what it should:

- along the wall (Eqs. 58-59, a translation along the skirting board): the camera's distance to the wall and its
  height should not change, and it should travel along the wall;
- around the corner (Eq. 60, a rotation about the vertical edge): its distance to the edge should not change, and
  its bearing around the edge sweeps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["MetricsError", "wall_metrics", "corner_metrics", "ROOM_WALL_A", "ROOM_CORNER_EDGE"]

#: Wall A of ``models/scenes/cart_room*.xml``: a point on it, its unit normal (into the room), its direction.
ROOM_WALL_A = {"point": (0.0, 0.0, 0.0), "normal": (0.0, -1.0, 0.0), "direction": (1.0, 0.0, 0.0)}
#: The corner edge of the room: a point on it and its (vertical) direction.
ROOM_CORNER_EDGE = {"point": (0.0, 0.0, 0.0), "direction": (0.0, 0.0, 1.0)}


class MetricsError(ValueError):
    """The positions or the geometry cannot give the metric (too few positions, a zero vector, ...)."""


def _positions(p: Sequence) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 1 or not np.all(np.isfinite(p)):
        raise MetricsError(f"positions must be n >= 1 finite rows (x, y, z), got shape {p.shape}")
    return p


def _unit(v: Sequence, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    n = float(np.linalg.norm(v))
    if not n > 1e-12:
        raise MetricsError(f"{name} must be a non-zero 3-vector, got {v.tolist()}")
    return v / n


def wall_metrics(
    positions: Sequence,
    point: Sequence = ROOM_WALL_A["point"],
    normal: Sequence = ROOM_WALL_A["normal"],
    direction: Sequence = ROOM_WALL_A["direction"],
    up: Sequence = (0.0, 0.0, 1.0),
) -> dict[str, float]:
    """Camera positions against a wall (ground truth).

    Returns:
        ``wall_distance_m`` (first, last), ``wall_distance_range_m`` (max - min of the distance to the wall's
        plane), ``height_range_m`` (max - min along ``up``), ``travel_m`` (last minus first along the wall's
        ``direction``), ``path_length_m`` (summed step lengths).
    """
    p = _positions(positions)
    n, d, z = _unit(normal, "normal"), _unit(direction, "direction"), _unit(up, "up")
    rel = p - np.asarray(point, dtype=float).reshape(3)
    dist = rel @ n
    h = p @ z
    along = rel @ d
    return {
        "wall_distance_m": [float(dist[0]), float(dist[-1])],
        "wall_distance_range_m": float(dist.max() - dist.min()),
        "height_range_m": float(h.max() - h.min()),
        "travel_m": float(along[-1] - along[0]),
        "path_length_m": float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()),
    }


def corner_metrics(
    positions: Sequence,
    point: Sequence = ROOM_CORNER_EDGE["point"],
    direction: Sequence = ROOM_CORNER_EDGE["direction"],
) -> dict[str, float]:
    """Camera positions around an edge (the line through ``point`` along ``direction``; ground truth).

    The bearing is the angle of the camera's offset from the edge, in the plane normal to it, unwrapped along
    the sequence (counter-clockwise about ``direction`` positive).

    Returns:
        ``corner_distance_m`` (first, last), ``corner_distance_range_m`` (max - min of the distance to the
        edge), ``corner_bearing_deg`` (first, last), ``corner_bearing_sweep_deg`` (max - min of the unwrapped
        bearing), ``corner_turn_deg`` (last minus first, signed).
    """
    p = _positions(positions)
    a = _unit(direction, "direction")
    rel = p - np.asarray(point, dtype=float).reshape(3)
    radial = rel - np.outer(rel @ a, a)
    dist = np.linalg.norm(radial, axis=1)
    if np.any(dist < 1e-9):
        raise MetricsError("a camera position lies on the edge: its bearing is undefined")
    ref = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _unit(ref - (ref @ a) * a, "e1")  # bearing 0 along world x (for a vertical edge: atan2(y, x))
    e2 = np.cross(a, e1)
    bearing = np.unwrap(np.arctan2(radial @ e2, radial @ e1))
    deg = np.rad2deg(bearing - bearing[0])
    b0 = float(np.rad2deg(np.arctan2(radial[0] @ e2, radial[0] @ e1)))
    return {
        "corner_distance_m": [float(dist[0]), float(dist[-1])],
        "corner_distance_range_m": float(dist.max() - dist.min()),
        "corner_bearing_deg": [b0, b0 + float(deg[-1])],
        "corner_bearing_sweep_deg": float(deg.max() - deg.min()),
        "corner_turn_deg": float(deg[-1]),
    }
