"""Pinhole intrinsics: pixels <-> normalized coordinates (focal length 1, as in the paper's Eq. 4)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Intrinsics", "clip_line_to_image", "line_to_pixels", "pixel_line_span"]


@dataclass(frozen=True)
class Intrinsics:
    """``u = fx X + cx``, ``v = fy Y + cy`` for normalized ``(X, Y)``; pixel centres at integers."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_fovy(cls, fovy_deg: float, width: int, height: int) -> Intrinsics:
        """A MuJoCo ``fovy`` camera: ``fx = fy = (H/2)/tan(fovy/2)``, ``cx = (W-1)/2``, ``cy = (H-1)/2``
        (docs/design.md, "Conventions"; measured against rendered spheres)."""
        if not 0.0 < fovy_deg < 180.0:
            raise ValueError(f"fovy must be in (0, 180) degrees, got {fovy_deg}")
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        f = (height / 2.0) / math.tan(math.radians(fovy_deg) / 2.0)
        return cls(f, f, (width - 1) / 2.0, (height - 1) / 2.0, int(width), int(height))

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def to_pixels(self, XY: np.ndarray) -> np.ndarray:
        """Normalized ``(..., 2)`` -> pixels ``(..., 2)``."""
        XY = np.asarray(XY, dtype=float)
        return np.stack([self.fx * XY[..., 0] + self.cx, self.fy * XY[..., 1] + self.cy], axis=-1)

    def to_normalized(self, uv: np.ndarray) -> np.ndarray:
        """Pixels ``(..., 2)`` -> normalized ``(..., 2)``."""
        uv = np.asarray(uv, dtype=float)
        return np.stack([(uv[..., 0] - self.cx) / self.fx, (uv[..., 1] - self.cy) / self.fy], axis=-1)

    def scaled(self, kx: float, ky: float | None = None) -> Intrinsics:
        """The same camera with focal lengths scaled (an intrinsics error, for robustness studies)."""
        ky = kx if ky is None else ky
        return Intrinsics(self.fx * kx, self.fy * ky, self.cx, self.cy, self.width, self.height)

    def in_image(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        uv = np.asarray(uv, dtype=float)
        return (
            (uv[..., 0] >= -0.5 + margin)
            & (uv[..., 0] <= self.width - 0.5 - margin)
            & (uv[..., 1] >= -0.5 + margin)
            & (uv[..., 1] <= self.height - 0.5 - margin)
        )


def line_to_pixels(rho: float, theta: float, K: Intrinsics) -> tuple[np.ndarray, float]:
    """The normalized line ``X cos(theta) + Y sin(theta) = rho`` (Eq. 8) in pixels: unit normal ``n`` and ``r``
    with ``n . (u, v) = r``."""
    a, b = math.cos(theta) / K.fx, math.sin(theta) / K.fy
    r = rho + a * K.cx + b * K.cy
    s = math.hypot(a, b)
    return np.array([a / s, b / s]), r / s


def pixel_line_span(n: np.ndarray, r: float, width: int, height: int, margin: float = 0.0) -> tuple[float, float]:
    """Range ``(lo, hi)`` of the abscissa ``t`` along ``d = (-n_y, n_x)`` (from the foot ``n r``) of the
    pixel line ``n . uv = r`` inside the image (pixel edges at -0.5 and W - 0.5) shrunk by ``margin``
    (Liang-Barsky on the two slabs); ``lo >= hi`` when it misses it."""
    n0, n1 = float(n[0]), float(n[1])
    p0, d = (n0 * r, n1 * r), (-n1, n0)
    lo, hi = -math.inf, math.inf
    for k, (a, b) in enumerate(((-0.5 + margin, width - 0.5 - margin), (-0.5 + margin, height - 0.5 - margin))):
        if abs(d[k]) < 1e-12:
            if not a <= p0[k] <= b:
                return 0.0, 0.0
            continue
        t1, t2 = sorted(((a - p0[k]) / d[k], (b - p0[k]) / d[k]))
        lo, hi = max(lo, t1), min(hi, t2)
    return float(lo), float(hi)


def clip_line_to_image(rho: float, theta: float, K: Intrinsics) -> np.ndarray | None:
    """The part of the image line ``X cos(theta) + Y sin(theta) = rho`` (Eq. 8) inside the image, in pixels:
    a ``(2, 2)`` array of end points, or ``None`` when the line misses the image."""
    n, r = line_to_pixels(rho, theta, K)
    lo, hi = pixel_line_span(n, r, K.width, K.height)
    if not hi > lo:
        return None
    foot, d = n * r, np.array([-n[1], n[0]])
    return np.array([foot + lo * d, foot + hi * d])
