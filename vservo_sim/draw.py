"""Features and primitives as drawable polylines: image features ``s`` in pixels, 3D targets in the world.

Pure numpy (no Rerun, no MuJoCo): :mod:`vservo_sim.record` turns the results into Rerun archetypes.

Image features are read by their component labels, so a wrapper that keeps only some components is drawn
from what it keeps (a reduced sphere ``(Xc, Yc, mu)`` as a circle of radius ``sqrt(mu)``) and skipped when
nothing drawable is left (a segment's length alone):

- a point ``(X, Y)`` (Eq. 4) -> a point;
- a line ``X cos(theta) + Y sin(theta) = rho`` (Eq. 8) -> a polyline clipped to the image rectangle;
  a cylinder's two limb lines ``(rho1, theta1, rho2, theta2)`` (Eq. 36) -> two of them;
- ellipse moments ``(Xc, Yc, mu20, mu11, mu02)`` (Eq. 14) -> the curve ``(X - c)^T mu^-1 (X - c) = 1``
  and its centre;
- a segment ``(Xc, Yc, l, alpha)`` -> its two end points ``c -+ (l/2)(cos alpha, sin alpha)`` joined.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .geometry import as_matrix
from .intrinsics import Intrinsics

__all__ = [
    "Drawing2D",
    "Drawing3D",
    "draw_feature",
    "draw_target",
    "ellipse_polyline",
    "clip_line_to_image",
    "image_border",
]

log = logging.getLogger(__name__)

#: Vertices of a closed curve (ellipse, circle).
CURVE_VERTICES = 64
#: Half length (m) of the piece of an infinite 3D line (or cylinder) drawn in the scene.
LINE_HALF_LENGTH = 1.0


@dataclass
class Drawing2D:
    """Polylines ``(n, 2)`` and points ``(m, 2)`` in pixels."""

    strips: list[np.ndarray] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)

    def extend(self, other: Drawing2D) -> None:
        self.strips += other.strips
        self.points += other.points


@dataclass
class Drawing3D:
    """Polylines ``(n, 3)`` and points ``(m, 3)`` in the world frame."""

    strips: list[np.ndarray] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)


def _key(label: str) -> str:
    return label.lower().replace("_", "")


def image_border(K: Intrinsics) -> np.ndarray:
    """The closed image rectangle (pixel edges at -0.5 and W - 0.5)."""
    x0, y0, x1, y1 = -0.5, -0.5, K.width - 0.5, K.height - 0.5
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])


def clip_line_to_image(rho: float, theta: float, K: Intrinsics) -> np.ndarray | None:
    """The part of the image line ``X cos(theta) + Y sin(theta) = rho`` (Eq. 8) inside the image, in pixels.

    Returns a ``(2, 2)`` array of end points, or ``None`` when the line misses the image.
    """
    n = np.array([np.cos(theta), np.sin(theta)])
    p0 = K.to_pixels(rho * n)
    d = K.to_pixels(rho * n + np.array([-n[1], n[0]])) - p0  # the pixel map is affine
    lo, hi = -np.inf, np.inf
    bounds = ((-0.5, K.width - 0.5), (-0.5, K.height - 0.5))
    for i, (a, b) in enumerate(bounds):  # Liang-Barsky on the two slabs
        if abs(d[i]) < 1e-12:
            if not a <= p0[i] <= b:
                return None
            continue
        t1, t2 = sorted(((a - p0[i]) / d[i], (b - p0[i]) / d[i]))
        lo, hi = max(lo, t1), min(hi, t2)
    if not hi > lo:
        return None
    return np.array([p0 + lo * d, p0 + hi * d])


def ellipse_polyline(center: Sequence[float], mu: np.ndarray, n: int = CURVE_VERTICES) -> np.ndarray | None:
    """Closed polyline of ``(X - c)^T mu^-1 (X - c) = 1`` for a 2x2 moment matrix ``mu`` (Eq. 14 convention).

    Returns ``None`` when ``mu`` is not positive definite (no ellipse to draw).
    """
    mu = np.asarray(mu, dtype=float)
    if not np.all(np.isfinite(mu)):
        return None
    w, V = np.linalg.eigh(0.5 * (mu + mu.T))
    if not w.min() > 0.0:
        return None
    t = np.linspace(0.0, 2.0 * np.pi, n + 1)
    unit = np.stack([np.cos(t), np.sin(t)])
    return (np.asarray(center, dtype=float)[:, None] + (V * np.sqrt(w)) @ unit).T


def _labelled(labels: Sequence[str], s: np.ndarray) -> dict[str, float]:
    return {_key(lab): float(v) for lab, v in zip(labels, s)}


def draw_feature(labels: Sequence[str], s: np.ndarray, K: Intrinsics) -> Drawing2D:
    """The image drawing (pixels) of one feature's values ``s`` named by its component ``labels``.

    Components that cannot be drawn are ignored; non-finite values draw nothing.
    """
    v = _labelled(labels, np.asarray(s, dtype=float).reshape(-1))
    out = Drawing2D()
    if not all(np.isfinite(x) for x in v.values()):
        return out
    centre = None
    if {"xc", "yc"} <= v.keys():
        centre = np.array([v["xc"], v["yc"]])
    elif {"x", "y"} <= v.keys():
        out.points.append(K.to_pixels(np.array([v["x"], v["y"]])))
    if centre is not None:
        curve = None
        if {"mu20", "mu11", "mu02"} <= v.keys():
            curve = ellipse_polyline(centre, np.array([[v["mu20"], v["mu11"]], [v["mu11"], v["mu02"]]]))
        elif "mu" in v:
            curve = ellipse_polyline(centre, v["mu"] * np.eye(2))
        elif {"l", "alpha"} <= v.keys():
            u = 0.5 * v["l"] * np.array([np.cos(v["alpha"]), np.sin(v["alpha"])])
            curve = np.array([centre - u, centre + u])
        if curve is not None:
            out.strips.append(K.to_pixels(curve))
        out.points.append(K.to_pixels(centre))
    for suffix in ("", "1", "2"):
        if f"rho{suffix}" in v and f"theta{suffix}" in v:
            seg = clip_line_to_image(v[f"rho{suffix}"], v[f"theta{suffix}"], K)
            if seg is not None:
                out.strips.append(seg)
    return out


# --- 3D targets -----------------------------------------------------------------------------------------


def _attr(obj: object, *names: str) -> np.ndarray | float | None:
    for n in names:
        if hasattr(obj, n):
            val = getattr(obj, n)
            if val is not None and not callable(val):
                return np.asarray(val, dtype=float)
    return None


def _circle3d(c: np.ndarray, normal: np.ndarray, r: float, n: int = CURVE_VERTICES) -> np.ndarray:
    normal = normal / np.linalg.norm(normal)
    a = np.cross(normal, [1.0, 0.0, 0.0])
    if np.linalg.norm(a) < 1e-6:
        a = np.cross(normal, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    t = np.linspace(0.0, 2.0 * np.pi, n + 1)[:, None]
    return c + r * (np.cos(t) * a + np.sin(t) * b)


def _line_piece(p: np.ndarray, u: np.ndarray, half: float = LINE_HALF_LENGTH) -> tuple[np.ndarray, np.ndarray]:
    """Centre of the drawn piece (the line's point closest to the object origin) and its unit direction."""
    u = u / np.linalg.norm(u)
    centre = p - np.dot(p, u) * u
    return centre, u * half


def draw_target(target: object, wMo: np.ndarray) -> Drawing3D:
    """The 3D drawing of a target primitive, in the world frame, by its ``kind``.

    A point as a point, a line as a long strip, a cylinder as its axis, four generating lines and three
    circles, a circle as a circle, a sphere as three great circles, a segment as its two end points joined.
    A primitive whose geometry cannot be read (unknown kind or attributes) draws nothing, with a warning.
    """
    kind = getattr(target, "kind", "")
    out = Drawing3D()
    try:
        if kind == "point":
            out.points.append(_attr(target, "xyz", "point", "p").reshape(3))
        elif kind == "segment":
            p1, p2 = _attr(target, "p1", "a", "end1", "start"), _attr(target, "p2", "b", "end2", "end")
            if p1 is None or p2 is None:
                ends = _attr(target, "ends", "endpoints", "points")
                p1, p2 = ends[0], ends[1]
            out.strips.append(np.array([p1, p2]))
        elif kind in ("line", "cylinder"):
            p = _attr(target, "point", "p", "p0", "origin", "center", "centre")
            u = _attr(target, "direction", "u", "axis", "dir")
            c, h = _line_piece(p.reshape(3), u.reshape(3))
            if kind == "line":
                out.strips.append(np.array([c - h, c + h]))
            else:
                r = float(_attr(target, "radius", "r"))
                out.strips.append(np.array([c - h, c + h]))
                rings = [_circle3d(c + k * h, h, r, n=CURVE_VERTICES) for k in (-1.0, 0.0, 1.0)]
                out.strips += rings
                for j in range(0, CURVE_VERTICES, CURVE_VERTICES // 4):
                    out.strips.append(np.array([rings[0][j], rings[2][j]]))
        elif kind == "circle":
            c = _attr(target, "center", "centre", "c", "point")
            nrm = _attr(target, "normal", "n", "axis")
            out.strips.append(_circle3d(c.reshape(3), nrm.reshape(3), float(_attr(target, "radius", "r"))))
        elif kind == "sphere":
            c, r = _attr(target, "center", "centre", "c", "point").reshape(3), float(_attr(target, "radius", "r"))
            out.strips += [_circle3d(c, np.eye(3)[i], r) for i in range(3)]
            out.points.append(c)
        else:
            log.warning("no 3D drawing for a target of kind %r", kind)
            return out
    except (AttributeError, TypeError, ValueError, IndexError) as exc:
        log.warning("cannot draw the %s target %r in 3D: %s", kind or "unknown", target, exc)
        return Drawing3D()
    M = as_matrix(wMo)
    R, t = M[:3, :3], M[:3, 3]
    out.strips = [np.asarray(s, dtype=float) @ R.T + t for s in out.strips]
    out.points = [R @ np.asarray(p, dtype=float) + t for p in out.points]
    return out
