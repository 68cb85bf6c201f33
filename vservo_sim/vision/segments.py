"""Image segments ``(Xc, Yc, l, alpha)``, alpha the direction from end point 1 to end point 2.

A segment is measured as its supporting line (:func:`vservo_sim.vision.lines.fit_line`, restricted to a
window along the predicted segment) plus the extent of its edge points: the longest run of inliers, with
no gap over ``max_gap`` px, that overlaps the prediction. End points are ordered so that ``alpha`` is the
closest to the predicted one. The end points of a step edge are only as sharp as Canny's response at the
corners (about a pixel); the line itself is sub-pixel. :func:`fit_segment` takes the whole frame's Canny
points (initialisation), :func:`track_segment` moving edges along the predicted segment (tracking).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..features.base import wrap_angle
from ..pinhole.intrinsics import Intrinsics
from .lines import EdgeMap, LineFit, fit_line, track_line
from .moving_edges import GreyImage, MovingEdges

__all__ = ["SegmentFit", "fit_segment", "segment_end_points", "segment_from_end_points", "track_segment"]

#: The default search of :func:`track_segment`: sites every 2 px.
SEGMENT_MOVING_EDGES = MovingEdges(step=2.0)


def segment_end_points(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalized end points 1 and 2 of ``s = (Xc, Yc, l, alpha)``."""
    c = np.asarray(s[:2], dtype=float)
    d = 0.5 * float(s[2]) * np.array([np.cos(s[3]), np.sin(s[3])])
    return c - d, c + d


def segment_from_end_points(p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """``(Xc, Yc, l, alpha)`` of the segment from normalized ``p1`` to ``p2``."""
    d = np.asarray(p2, dtype=float) - np.asarray(p1, dtype=float)
    c = 0.5 * (np.asarray(p1, dtype=float) + np.asarray(p2, dtype=float))
    return np.array([c[0], c[1], np.hypot(*d), np.arctan2(d[1], d[0])])


@dataclass(frozen=True)
class SegmentFit:
    """A segment measured in one frame: ``s`` normalized, end points in pixels, line residual (px), and the
    support (edge points in the run) with what it is compared with (the predicted length in px for Canny
    points, in search sites for moving edges)."""

    s: np.ndarray
    end_points_px: tuple[np.ndarray, np.ndarray]
    residual: float
    support: int
    expected: float


def _refine_ends(
    grey: GreyImage, foot: np.ndarray, t_dir: np.ndarray, n: np.ndarray, t1: float, t2: float, offset: float = 1.5
) -> tuple[float, float]:
    """Sub-pixel end points: where the grey level ``offset`` px on either side of the line first departs from
    its median along the run by half the step across the line, searched within 6 px of the run's ends.

    Watching each side rather than the step alone finds the end where a junction starts: at a room's corner
    the vertical edge ends where the skirting boards begin, and the board on one side starts lower in the image
    than on the other, so the step across the line first grows before it falls (the step alone then puts the
    end a few px too far, by an amount that changes with the viewpoint)."""
    if t2 - t1 < 8.0:
        return t1, t2
    ts = np.arange(t1 - 6.0, t2 + 6.0, 0.25)
    pts = foot + ts[:, None] * t_dir
    a, b = grey.sample(pts + offset * n), grey.sample(pts - offset * n)
    inner = (ts > t1 + 3.0) & (ts < t2 - 3.0)
    ma, mb = np.median(a[inner]), np.median(b[inner])
    half = 0.5 * abs(ma - mb)
    dev = np.maximum(np.abs(a - ma), np.abs(b - mb))
    out = []
    for t_end, sgn in ((t1, -1.0), (t2, 1.0)):
        idx = np.flatnonzero((sgn * (ts - t_end) >= -3.0) & (sgn * (ts - t_end) <= 6.0))
        idx = idx if sgn > 0 else idx[::-1]
        off = np.flatnonzero(dev[idx] > half)
        if half <= 0.0 or off.size == 0 or off[0] == 0:
            out.append(t_end)
            continue
        j, i = idx[off[0]], idx[off[0] - 1]
        w = (half - dev[i]) / (dev[j] - dev[i])
        out.append(float(ts[i] + w * (ts[j] - ts[i])))
    return out[0], out[1]


def _predicted(
    s_pred: np.ndarray, K: Intrinsics
) -> tuple[np.ndarray, np.ndarray, float, float, float, tuple[np.ndarray, np.ndarray]] | str:
    """Pixel end points, length and the supporting line ``(rho, theta)`` of the predicted segment, and the
    window searched along it (the segment lengthened by a quarter, at least 8 px, at each end); or why it
    cannot be measured."""
    p1, p2 = (K.to_pixels(p) for p in segment_end_points(s_pred))
    l_px = float(np.linalg.norm(p2 - p1))
    if l_px < 3.0:
        return f"predicted segment {l_px:.1f} px long: too short to measure"
    if not (K.in_image(p1, margin=1.0) and K.in_image(p2, margin=1.0)):
        return "an end point of the predicted segment is outside the image"
    X1, X2 = segment_end_points(s_pred)
    d_n = (X2 - X1) / np.linalg.norm(X2 - X1)
    theta = float(np.arctan2(d_n[0], -d_n[1]))  # the normal (-dy, dx): X cos + Y sin = rho
    rho = float(np.array([np.cos(theta), np.sin(theta)]) @ X1)
    d_px = (p2 - p1) / l_px
    margin = max(8.0, 0.25 * l_px)
    return p1, p2, l_px, rho, theta, (p1 - margin * d_px, p2 + margin * d_px)


def _from_line(
    line: LineFit,
    grey: GreyImage,
    p1: np.ndarray,
    p2: np.ndarray,
    s_pred: np.ndarray,
    K: Intrinsics,
    max_gap: float,
    expected: float,
) -> tuple[SegmentFit | None, str]:
    """The segment on a fitted line: the run of inliers overlapping the prediction, ends refined."""
    d_px = (p2 - p1) / np.linalg.norm(p2 - p1)
    t_dir = np.array([-line.n[1], line.n[0]])
    if t_dir @ d_px < 0:
        t_dir = -t_dir
    t = np.sort(line.inliers @ t_dir)
    breaks = np.flatnonzero(np.diff(t) > max_gap)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(t) - 1]])
    t_lo, t_hi = sorted((float(p1 @ t_dir), float(p2 @ t_dir)))
    overlap = np.minimum(t[ends], t_hi) - np.maximum(t[starts], t_lo)
    k = int(np.argmax(overlap))
    if overlap[k] <= 0:
        return None, "no run of edge points overlaps the predicted segment"
    foot = line.n * line.r
    t1, t2 = _refine_ends(grey, foot, t_dir, line.n, float(t[starts[k]]), float(t[ends[k]]))
    q1, q2 = foot + t1 * t_dir, foot + t2 * t_dir
    s = segment_from_end_points(K.to_normalized(q1), K.to_normalized(q2))
    if abs(wrap_angle(s[3] - s_pred[3])) > np.pi / 2:
        q1, q2 = q2, q1
        s = segment_from_end_points(K.to_normalized(q1), K.to_normalized(q2))
    support = int(ends[k] - starts[k] + 1)
    return SegmentFit(s=s, end_points_px=(q1, q2), residual=line.residual, support=support, expected=expected), ""


def fit_segment(
    edges: EdgeMap, s_pred: np.ndarray, K: Intrinsics, *, band: float = 4.0, max_gap: float = 4.0
) -> tuple[SegmentFit | None, str]:
    """Measure the segment near ``s_pred`` from the frame's Canny points; returns ``(fit, "")`` or
    ``(None, reason)``."""

    def line_near(rho: float, theta: float, ext) -> LineFit | None:
        return fit_line(edges, rho, theta, K, band=band, extent=ext)

    return _segment_near(s_pred, K, line_near, lambda: GreyImage(edges.grey), max_gap, 1.0)


def track_segment(
    grey: GreyImage, s_pred: np.ndarray, K: Intrinsics, *, search: MovingEdges = SEGMENT_MOVING_EDGES, max_gap=4.0
) -> tuple[SegmentFit | None, str]:
    """Measure the segment near ``s_pred`` by moving edges (:func:`.lines.track_line` on a window along
    the predicted segment); ``max_gap`` is at least 1.5 ``search.step``. Returns ``(fit, "")`` or
    ``(None, reason)``."""

    def line_near(rho: float, theta: float, ext) -> LineFit | None:
        return track_line(grey, rho, theta, K, search=search, extent=ext)

    return _segment_near(s_pred, K, line_near, lambda: grey, max(max_gap, 1.5 * search.step), 1.0 / search.step)


def _segment_near(
    s_pred: np.ndarray,
    K: Intrinsics,
    line_near: Callable[[float, float, tuple[np.ndarray, np.ndarray]], LineFit | None],
    grey: Callable[[], GreyImage],
    max_gap: float,
    sites_per_px: float,
) -> tuple[SegmentFit | None, str]:
    """The segment near ``s_pred``: its supporting line measured by ``line_near(rho, theta, window)``, then
    its extent along that line (:func:`_from_line`, on the image ``grey()``); ``sites_per_px`` converts the
    predicted length into the support expected."""
    pred = _predicted(s_pred, K)
    if isinstance(pred, str):
        return None, pred
    p1, p2, l_px, rho, theta, ext = pred
    line = line_near(rho, theta, ext)
    if line is None:
        return None, "no edge points along the predicted segment"
    return _from_line(line, grey(), p1, p2, s_pred, K, max_gap, l_px * sites_per_px)
