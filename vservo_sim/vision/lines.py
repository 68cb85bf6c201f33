"""Sub-pixel edge points and straight lines ``X cos(theta) + Y sin(theta) = rho`` (paper Eq. 8) from images.

The edge points of a frame (:func:`edge_map`) are Canny's, moved to the maximum of the gradient magnitude
along the gradient (a parabola through three samples): on a rendered, anti-aliased step edge this is where
the intensity crosses the mid-level. Lines are fitted (``cv2.fitLine``, Huber) to the edge points in a band
around a predicted line whose gradient is normal to it, in pixels, and converted exactly to normalized
coordinates, so that anisotropic intrinsics (``fx != fy``) are handled. A rough guess is first snapped to
the nearest segment of OpenCV's line segment detector (:func:`snap_to_lsd`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..features.base import wrap_angle
from ..intrinsics import Intrinsics

__all__ = [
    "EdgeMap",
    "LineFit",
    "edge_map",
    "fit_line",
    "line_to_normalized",
    "line_to_pixels",
    "orient_line",
    "snap_to_lsd",
    "visible_length",
]


@dataclass(frozen=True)
class EdgeMap:
    """The sub-pixel edge points of one frame.

    Attributes:
        uv: ``(N, 2)`` edge positions (pixels, float).
        normal: ``(N, 2)`` unit gradient directions (towards brighter).
        strength: ``(N,)`` gradient magnitude (Sobel 3x3 units).
        grey: the grey-level image the edges come from (float32).
    """

    uv: np.ndarray
    normal: np.ndarray
    strength: np.ndarray
    grey: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.grey.shape[:2]


def to_grey(image: np.ndarray) -> np.ndarray:
    """An RGB ``(H, W, 3)`` or grey ``(H, W)`` image as float32 grey levels."""
    image = np.asarray(image)
    if image.ndim == 3:
        if image.shape[2] != 3:
            raise ValueError(f"expected an RGB image (H, W, 3), got shape {image.shape}")
        image = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
    elif image.ndim != 2:
        raise ValueError(f"expected an RGB (H, W, 3) or grey (H, W) image, got shape {image.shape}")
    return image.astype(np.float32)


def _bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """``img`` sampled at float positions ``uv`` (clamped to the image)."""
    h, w = img.shape
    u = np.clip(uv[:, 0], 0.0, w - 1.001)
    v = np.clip(uv[:, 1], 0.0, h - 1.001)
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    du, dv = u - u0, v - v0
    return (
        img[v0, u0] * (1 - du) * (1 - dv)
        + img[v0, u0 + 1] * du * (1 - dv)
        + img[v0 + 1, u0] * (1 - du) * dv
        + img[v0 + 1, u0 + 1] * du * dv
    )


def edge_map(image: np.ndarray, low: float = 20.0, high: float = 60.0) -> EdgeMap:
    """Canny edge points of an image, refined to sub-pixel positions.

    Args:
        image: RGB ``(H, W, 3)`` uint8 or grey ``(H, W)``.
        low, high: Canny hysteresis thresholds on the L2 Sobel magnitude (grey levels x 4).
    """
    g = to_grey(image)
    g8 = np.clip(g, 0, 255).astype(np.uint8)
    dx = cv2.Sobel(g8, cv2.CV_16S, 1, 0, ksize=3)
    dy = cv2.Sobel(g8, cv2.CV_16S, 0, 1, ksize=3)
    edges = cv2.Canny(dx, dy, low, high, L2gradient=True)
    v, u = np.nonzero(edges)
    gx = dx[v, u].astype(float)
    gy = dy[v, u].astype(float)
    mag_img = np.hypot(dx.astype(np.float32), dy.astype(np.float32))
    m0 = mag_img[v, u].astype(float)
    keep = m0 > 0
    u, v, gx, gy, m0 = u[keep], v[keep], gx[keep], gy[keep], m0[keep]
    n = np.stack([gx, gy], axis=1) / m0[:, None]
    p = np.stack([u, v], axis=1).astype(float)
    m_plus = _bilinear(mag_img, p + n)
    m_minus = _bilinear(mag_img, p - n)
    denom = m_minus - 2.0 * m0 + m_plus
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(denom < 0, 0.5 * (m_minus - m_plus) / denom, 0.0)
    t = np.clip(t, -0.5, 0.5)
    return EdgeMap(uv=p + t[:, None] * n, normal=n, strength=m0, grey=g)


def line_to_pixels(rho: float, theta: float, K: Intrinsics) -> tuple[np.ndarray, float]:
    """The normalized line ``X cos(theta) + Y sin(theta) = rho`` in pixels: unit normal ``n`` and ``r``
    with ``n . (u, v) = r``."""
    a, b = np.cos(theta) / K.fx, np.sin(theta) / K.fy
    r = rho + a * K.cx + b * K.cy
    s = np.hypot(a, b)
    return np.array([a, b]) / s, r / s


def line_to_normalized(n: np.ndarray, r: float, K: Intrinsics) -> tuple[float, float]:
    """A pixel line ``n . (u, v) = r`` as normalized ``(rho, theta)`` (exact, also for ``fx != fy``)."""
    a, b = n[0] * K.fx, n[1] * K.fy
    c = r - n[0] * K.cx - n[1] * K.cy
    s = np.hypot(a, b)
    return float(c / s), float(np.arctan2(b, a))


def orient_line(rho: float, theta: float, theta_ref: float) -> tuple[float, float]:
    """Of ``(rho, theta)`` and ``(-rho, theta + pi)``, the one whose theta is closest to ``theta_ref``;
    theta wrapped to (-pi, pi]."""
    if abs(wrap_angle(theta - theta_ref)) > np.pi / 2:
        rho, theta = -rho, theta + np.pi
    return float(rho), float(wrap_angle(theta))


def visible_length(n: np.ndarray, r: float, width: int, height: int, margin: float = 0.0) -> float:
    """Length (px) of the pixel line ``n . uv = r`` inside the image (shrunk by ``margin``)."""
    p0 = n * r
    d = np.array([-n[1], n[0]])
    lo, hi = -np.inf, np.inf
    for k, (a, b) in enumerate(((-0.5 + margin, width - 0.5 - margin), (-0.5 + margin, height - 0.5 - margin))):
        if abs(d[k]) < 1e-12:
            if not a <= p0[k] <= b:
                return 0.0
            continue
        t1, t2 = sorted(((a - p0[k]) / d[k], (b - p0[k]) / d[k]))
        lo, hi = max(lo, t1), min(hi, t2)
    return float(max(0.0, hi - lo))


@dataclass(frozen=True)
class LineFit:
    """A line measured in one frame.

    Attributes:
        rho, theta: normalized line (Eq. 8), oriented like the prediction.
        n, r: the same line in pixels, ``n . (u, v) = r``.
        residual: RMS distance (px) of the inlier edge points to the line.
        support: number of inlier edge points.
        expected: visible length (px) of the predicted line, what ``support`` is compared with.
        inliers: ``(M, 2)`` the inlier edge points (px).
    """

    rho: float
    theta: float
    n: np.ndarray
    r: float
    residual: float
    support: int
    expected: float
    inliers: np.ndarray


def _band(edges: EdgeMap, n: np.ndarray, r: float, band: float, max_angle_deg: float) -> np.ndarray:
    dist = edges.uv @ n - r
    aligned = np.abs(edges.normal @ n) >= np.cos(np.deg2rad(max_angle_deg))
    return (np.abs(dist) <= band) & aligned


def _fit_px(pts: np.ndarray) -> tuple[np.ndarray, float]:
    vx, vy, x0, y0 = cv2.fitLine(pts.astype(np.float32), cv2.DIST_HUBER, 0, 1e-3, 1e-5).ravel()
    n = np.array([-vy, vx], dtype=float)
    n /= np.linalg.norm(n)
    return n, float(n @ np.array([x0, y0], dtype=float))


def fit_line(
    edges: EdgeMap,
    rho: float,
    theta: float,
    K: Intrinsics,
    *,
    band: float = 4.0,
    max_angle_deg: float = 20.0,
    extent: tuple[np.ndarray, np.ndarray] | None = None,
) -> LineFit | None:
    """Fit the line near the prediction ``(rho, theta)`` (normalized) to the frame's edge points.

    Two passes: edge points within ``band`` px of the prediction whose gradient is within
    ``max_angle_deg`` of its normal, then those within 1.5 px of the first fit.

    Args:
        extent: optionally two pixel points; only edge points whose projection on the line lies between
            them are used (a segment's search window).

    Returns:
        The fit, or ``None`` when fewer than 5 edge points support it.
    """
    n, r = line_to_pixels(rho, theta, K)
    window = np.ones(len(edges.uv), dtype=bool)
    if extent is not None:
        d = np.array([-n[1], n[0]])
        t = edges.uv @ d
        t1, t2 = sorted((float(extent[0] @ d), float(extent[1] @ d)))
        window = (t >= t1) & (t <= t2)
    sel = window & _band(edges, n, r, band, max_angle_deg)
    if sel.sum() < 5:
        return None
    n_fit, r_fit = _fit_px(edges.uv[sel])
    for tol in (1.5, 1.0):
        sel = window & _band(edges, n_fit, r_fit, tol, max_angle_deg)
        if sel.sum() < 5:
            return None
        n_fit, r_fit = _fit_px(edges.uv[sel])
    pts = edges.uv[sel]
    rho_m, theta_m = line_to_normalized(n_fit, r_fit, K)
    rho_m, theta_m = orient_line(rho_m, theta_m, theta)
    n_out, r_out = line_to_pixels(rho_m, theta_m, K)
    res = float(np.sqrt(np.mean((pts @ n_out - r_out) ** 2)))
    return LineFit(
        rho=rho_m,
        theta=theta_m,
        n=n_out,
        r=r_out,
        residual=res,
        support=int(len(pts)),
        expected=visible_length(n, r, K.width, K.height),
        inliers=pts,
    )


def snap_to_lsd(
    image: np.ndarray,
    rho: float,
    theta: float,
    K: Intrinsics,
    *,
    max_distance_px: float = 40.0,
    max_angle_deg: float = 15.0,
    min_length_px: float = 15.0,
) -> tuple[float, float] | None:
    """The line of the LSD segment (``cv2.createLineSegmentDetector``) nearest to a rough guess.

    The distance is that of the segment's end points to the guessed line (px), plus the angle between
    them scaled so that ``max_angle_deg`` counts like ``max_distance_px``. Returns ``(rho, theta)``
    oriented like the guess, or ``None`` when no segment is within both limits.
    """
    g8 = np.clip(to_grey(image), 0, 255).astype(np.uint8)
    segs = cv2.createLineSegmentDetector().detect(g8)[0]
    if segs is None:
        return None
    segs = np.asarray(segs, dtype=float).reshape(-1, 4)
    n, r = line_to_pixels(rho, theta, K)
    d = segs[:, 2:] - segs[:, :2]
    length = np.linalg.norm(d, axis=1)
    ok = length >= min_length_px
    if not ok.any():
        return None
    segs, d, length = segs[ok], d[ok], length[ok]
    dist = np.maximum(np.abs(segs[:, :2] @ n - r), np.abs(segs[:, 2:] @ n - r))
    ang = np.rad2deg(np.arcsin(np.clip(np.abs(d @ n) / length, 0.0, 1.0)))
    good = (dist <= max_distance_px) & (ang <= max_angle_deg)
    if not good.any():
        return None
    score = dist / max_distance_px + ang / max_angle_deg - 1e-3 * length / max(K.width, K.height)
    score[~good] = np.inf
    k = int(np.argmin(score))
    p1, p2 = segs[k, :2], segs[k, 2:]
    dd = (p2 - p1) / length[k]
    n_s = np.array([-dd[1], dd[0]])
    rho_s, theta_s = line_to_normalized(n_s, float(n_s @ p1), K)
    return orient_line(rho_s, theta_s, theta)
