"""Pinhole intrinsics: pixels <-> normalized coordinates (focal length 1, as in the paper's Eq. 4)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Intrinsics"]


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
        (STACK-NOTES.md; measured against rendered spheres)."""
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
