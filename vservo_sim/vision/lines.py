"""Sub-pixel edge points and straight lines ``X cos(theta) + Y sin(theta) = rho`` (paper Eq. 8) from images.

The edge points of a frame (:func:`edge_map`) are Canny's, moved to the maximum of the gradient magnitude
along the gradient (a parabola through three samples): on a rendered, anti-aliased step edge this is where
the intensity crosses the mid-level. Lines are fitted (``cv2.fitLine``, Huber) to the edge points in a band
around a predicted line whose gradient is normal to it, in pixels, and converted exactly to normalized
coordinates, so that anisotropic intrinsics (``fx != fy``) are handled. A rough guess is first snapped to
the nearest segment of OpenCV's line segment detector (:func:`snap_to_lsd`). That whole-image path is the
initialisation's; while tracking, :func:`track_line` searches the predicted line's normals only (moving
edges, :mod:`.moving_edges`) and fits the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from ..features.base import wrap_angle
from ..pinhole.intrinsics import Intrinsics, line_to_pixels, pixel_line_span
from .moving_edges import MOVING_EDGES, GreyImage, MovingEdges, search_normals, to_grey

__all__ = [
    "EdgeMap",
    "LineFit",
    "edge_map",
    "fit_line",
    "line_to_normalized",
    "line_to_pixels",
    "lsd_segments",
    "orient_line",
    "snap_to_lsd",
    "to_grey",
    "track_line",
    "track_lines",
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


def line_to_normalized(n: np.ndarray | tuple[float, float], r: float, K: Intrinsics) -> tuple[float, float]:
    """A pixel line ``n . (u, v) = r`` as normalized ``(rho, theta)`` (exact, also for ``fx != fy``)."""
    n0, n1 = float(n[0]), float(n[1])
    a, b = n0 * K.fx, n1 * K.fy
    s = math.hypot(a, b)
    return (float(r) - n0 * K.cx - n1 * K.cy) / s, math.atan2(b, a)


def orient_line(rho: float, theta: float, theta_ref: float) -> tuple[float, float]:
    """Of ``(rho, theta)`` and ``(-rho, theta + pi)``, the one whose theta is closest to ``theta_ref``;
    theta wrapped to (-pi, pi]."""
    if abs(wrap_angle(theta - theta_ref)) > np.pi / 2:
        rho, theta = -rho, theta + np.pi
    return float(rho), float(wrap_angle(theta))


def visible_length(n: np.ndarray, r: float, width: int, height: int, margin: float = 0.0) -> float:
    """Length (px) of the pixel line ``n . uv = r`` inside the image (shrunk by ``margin``)."""
    lo, hi = pixel_line_span(n, r, width, height, margin)
    return max(0.0, hi - lo)


@dataclass(frozen=True)
class LineFit:
    """A line measured in one frame.

    Attributes:
        rho, theta: normalized line (Eq. 8), oriented like the prediction.
        n, r: the same line in pixels, ``n . (u, v) = r``.
        residual: RMS distance (px) of the inlier edge points to the line.
        support: number of inlier edge points.
        expected: what ``support`` is compared with: the visible length (px) of the predicted line for
            :func:`fit_line` (about one Canny point per pixel), the number of search sites for :func:`track_line`.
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


def _fit_px(pts: np.ndarray, dist: int = cv2.DIST_HUBER) -> tuple[np.ndarray, float]:
    vx, vy, x0, y0 = cv2.fitLine(pts.astype(np.float32), dist, 0, 1e-3, 1e-5).ravel()
    n = np.array([-vy, vx], dtype=float)
    n /= np.linalg.norm(n)
    return n, float(n @ np.array([x0, y0], dtype=float))


def _median(y: np.ndarray) -> float:
    """``np.median(y)`` of finite values, bit for bit (the middle of the sorted values, or the mean of the two
    middle ones), without its general machinery: this runs per line and frame."""
    ys = np.sort(y)
    k = len(ys) // 2
    return float(ys[k]) if len(ys) % 2 else float((ys[k - 1] + ys[k]) / 2.0)


def _fit_offsets(
    t: np.ndarray, y: np.ndarray, gates: tuple[float, ...] = (1.5, 1.0, 1.0)
) -> tuple[float, float, np.ndarray, float] | None:
    """Robust fit of ``y = a + b t``: the offsets ``y`` (px) of moving-edge points from their predicted
    line, along its normal, at abscissae ``t`` (px). From the median offset (``b = 0``), least squares on
    the points within each gate (px) of the previous fit in turn: points off the line (another edge in
    the band) are out, wherever they lie along it. A Huber fit (``cv2.fitLine(DIST_HUBER)``, also 0.4 ms
    for 200 points here) is tilted by outliers grouped at one end of the line; this is not. A gate that
    keeps the points of the fit before it gives that fit again, and is skipped.

    The offsets are measured along the predicted normal, so regressing ``y`` on ``t`` is the right model.

    Returns:
        ``(a, b, inliers, rms)`` (``rms`` the inliers' residual along the predicted normal), or ``None``
        when fewer than 5 points remain.
    """
    tm = float(t.mean())
    tc = t - tm
    a, b = _median(y), 0.0
    inl = None
    for gate in gates:
        kept = np.abs(y - a - b * tc) <= gate
        if inl is not None and np.array_equal(kept, inl):
            continue  # the points of the fit before: the same fit
        inl = kept
        w = inl.astype(float)
        wt = w * tc
        sw, swt, swtt, swy, swty = w.sum(), wt.sum(), wt @ tc, w @ y, wt @ y
        det = sw * swtt - swt * swt
        if sw < 5 or det <= 1e-9 * sw * sw:
            return None
        a, b = float((swtt * swy - swt * swty) / det), float((sw * swty - swt * swy) / det)
    rms = float(np.sqrt(np.mean((y[inl] - a - b * tc[inl]) ** 2)))
    return a - b * tm, b, inl, rms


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


def lsd_segments(image: np.ndarray) -> np.ndarray:
    """The segments ``(N, 4)`` (x1, y1, x2, y2, px) of OpenCV's line segment detector in an image."""
    g8 = np.clip(to_grey(image), 0, 255).astype(np.uint8)
    segs = cv2.createLineSegmentDetector().detect(g8)[0]
    return np.zeros((0, 4)) if segs is None else np.asarray(segs, dtype=float).reshape(-1, 4)


def snap_to_lsd(
    image: np.ndarray | None,
    rho: float,
    theta: float,
    K: Intrinsics,
    *,
    max_distance_px: float = 40.0,
    max_angle_deg: float = 15.0,
    min_length_px: float = 15.0,
    segments: np.ndarray | None = None,
) -> tuple[float, float] | None:
    """The line of the LSD segment (``cv2.createLineSegmentDetector``) nearest to a rough guess.

    The distance is that of the segment's end points to the guessed line (px), plus the angle between
    them scaled so that ``max_angle_deg`` counts like ``max_distance_px``. Returns ``(rho, theta)``
    oriented like the guess, or ``None`` when no segment is within both limits. ``segments``, the
    image's :func:`lsd_segments` when several lines are snapped in one frame, spares the detection.
    """
    segs = lsd_segments(image) if segments is None else np.asarray(segments, dtype=float).reshape(-1, 4)
    if len(segs) == 0:
        return None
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


def track_lines(
    grey: GreyImage,
    lines: list[tuple[float, float]],
    K: Intrinsics,
    *,
    search: MovingEdges = MOVING_EDGES,
    max_angle_deg: float = 20.0,
    extent: tuple[np.ndarray, np.ndarray] | None = None,
    passes: int = 2,
) -> list[LineFit | None]:
    """Measure lines near their predictions ``(rho, theta)`` (normalized) by moving edges.

    Sites every ``search.step`` px along each predicted line inside the image (or between the two pixel
    points of ``extent``) are searched along its normal within ``search.band`` px, all lines' sites at once
    (:func:`.moving_edges.search_normals`). Each line's edge points are fitted robustly (least squares on
    those within 1.5 then 1 px of the median offset and of the previous fit: :func:`_fit_offsets`). A
    line whose fit lies over ``search.band / 2`` px from its prediction somewhere in the image (a rotation:
    only part of it was within the band) is searched again from the fit, up to ``passes`` searches in all. A
    line gets ``None`` when fewer than 5 edge points support it.
    """
    fits: list[LineFit | None] = [None] * len(lines)
    todo = list(range(len(lines)))
    preds = list(lines)
    step, off_limit = search.step, 0.5 * search.band  # a fit farther from its prediction is searched again
    for _ in range(max(1, passes)):
        frames, sites, counts, abscissae = [], [], [], []
        for i in todo:
            n, r = line_to_pixels(*preds[i], K)
            d = np.array([-n[1], n[0]])
            lo, hi = pixel_line_span(n, r, K.width, K.height, margin=0.5)
            if extent is not None:
                t1, t2 = sorted((float(extent[0] @ d), float(extent[1] @ d)))
                lo, hi = max(lo, t1), min(hi, t2)
            t = np.arange(lo + 0.5 * ((hi - lo) % step), hi, step) if hi - lo >= step else np.zeros(0)
            frames.append((n, r, d))
            sites.append(n * r + t[:, None] * d)
            counts.append(len(t))
            abscissae.append(t)
        found = search_normals(
            grey,
            np.concatenate(sites),
            np.repeat(np.array([f[0] for f in frames]), counts, axis=0),  # each line's normal at its sites
            search.band,
            min_contrast=search.min_contrast,
            max_angle_deg=max_angle_deg,
        )
        bounds = np.searchsorted(found.site, np.cumsum([0] + counts)).tolist()
        t_found = np.concatenate(abscissae)[found.site]
        again = []
        for m, i in enumerate(todo):
            part = slice(bounds[m], bounds[m + 1])
            fit = _fit_found(found.uv[part], t_found[part], found.offset[part], *frames[m], lines[i][1], counts[m], K)
            fits[i] = fit
            if fit is not None and counts[m] and _off_by(sites[m], fit) > off_limit:
                again.append(i)
                preds[i] = (fit.rho, fit.theta)
        if not again:
            break
        todo = again
    return fits


def _off_by(sites: np.ndarray, fit: LineFit) -> float:
    """How far (px) the fitted line lies from the first and the last of a predicted line's sites."""
    (u0, v0), (u1, v1) = sites[0].tolist(), sites[-1].tolist()
    n0, n1 = fit.n.tolist()
    return max(abs(u0 * n0 + v0 * n1 - fit.r), abs(u1 * n0 + v1 * n1 - fit.r))


def _fit_found(
    uv: np.ndarray,
    t: np.ndarray,
    y: np.ndarray,
    n: np.ndarray,
    r: float,
    d: np.ndarray,
    theta_ref: float,
    sites: int,
    K: Intrinsics,
) -> LineFit | None:
    """The line through moving-edge points ``uv``, found at abscissae ``t`` and offsets ``y`` from the
    predicted pixel line ``n . uv = r`` (direction ``d``)."""
    if len(uv) < 5:
        return None
    fit = _fit_offsets(t, y)
    if fit is None:
        return None
    a, b, inl, rms = fit
    k = float(np.hypot(1.0, b))
    (n0, n1), (d0, d1) = n.tolist(), d.tolist()
    rho_m, theta_m = orient_line(*line_to_normalized(((n0 - b * d0) / k, (n1 - b * d1) / k), (r + a) / k, K), theta_ref)
    n_out, r_out = line_to_pixels(rho_m, theta_m, K)
    pts = uv[inl]
    return LineFit(
        rho=rho_m,
        theta=theta_m,
        n=n_out,
        r=r_out,
        residual=rms / k,
        support=int(len(pts)),
        expected=float(sites),
        inliers=pts,
    )


def track_line(grey: GreyImage, rho: float, theta: float, K: Intrinsics, **kw: Any) -> LineFit | None:
    """:func:`track_lines` of one line (same keywords)."""
    return track_lines(grey, [(rho, theta)], K, **kw)[0]
