"""Paths of a moving target: a scenario's ``[target_motion]`` as ``t -> M(t)`` (paper §4, Eq. 47's moving target).

Each law moves the object frame from its pose at t = 0, ``wMo0``: ``wMo(t) = wMo0 M(t)``, with ``M(0) = I``,
its twists and axes expressed in that start frame. On the ideal camera the world is the object frame at
t = 0 (``wMo0 = I``); in a rendered scene ``wMo0`` is the target body's pose in the scene file.

- ``constant``: ``M(t) = exp(V t)``, a constant twist ``V = (v, omega)``;
- ``sinusoid``: ``M(t) = exp(A sin(2 pi f t))``, an oscillation about the start;
- ``circle``: the origin runs round a circle of radius ``r`` in the plane normal to ``axis`` through the start
  point, counter-clockwise about ``axis`` at ``f`` turns per second, the frame's axes kept:
  ``p(t) = r ((cos(w t) - 1) a + sin(w t) b)``, ``w = 2 pi f``, ``(a, b, axis)`` right-handed and orthonormal.

Numpy and Pinocchio only (no simulator): the ideal camera and the rendered scenes share it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

__all__ = ["target_motion_law", "circle_basis"]


def circle_basis(axis) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors ``a, b`` with ``(a, b, axis / |axis|)`` right-handed orthonormal (``a`` along x where it can)."""
    n = np.asarray(axis, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = ref - (ref @ n) * n
    a /= np.linalg.norm(a)
    return a, np.cross(n, a)


def target_motion_law(spec) -> Callable[[float], np.ndarray] | None:
    """``t -> M(t)`` (4 x 4) for a scenario's ``[target_motion]`` (``vservo_sim.scenario.schema.TargetMotion``):
    see the module; None when the target does not move."""
    if spec is None:
        return None
    if spec.law == "constant":
        V = np.asarray(spec.velocity, dtype=float)
        return lambda t: np.array(pin.exp6(V * t).homogeneous)
    if spec.law == "sinusoid":
        A, f = np.asarray(spec.amplitude, dtype=float), float(spec.frequency)
        return lambda t: np.array(pin.exp6(A * np.sin(2.0 * np.pi * f * t)).homogeneous)
    if spec.law == "circle":
        r, w = float(spec.radius), 2.0 * np.pi * float(spec.frequency)
        a, b = circle_basis(spec.axis)

        def circle(t: float) -> np.ndarray:
            M = np.eye(4)
            M[:3, 3] = r * ((np.cos(w * t) - 1.0) * a + np.sin(w * t) * b)
            return M

        return circle
    raise ValueError(f"unknown target motion law {spec.law!r}")
