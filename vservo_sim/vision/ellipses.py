"""Ellipses ``(Xc, Yc, mu20, mu11, mu02)`` (paper Eq. 14) from sub-pixel edge points and ``cv2.fitEllipse``.

The moments are those of ``vservo_sim.features.ellipse``: with ``mu = [[mu20, mu11], [mu11, mu02]]`` the
ellipse is ``(X - Xc)^T mu^-1 (X - Xc) = 1``, so for semi-axes ``A, B`` at angle ``phi``,
``mu = R(phi) diag(A^2, B^2) R(phi)^T`` and a circle of normalized radius ``R`` has ``mu20 = mu02 = R^2``.
Fits are done in pixels and converted exactly, ``mu = D^-1 mu_px D^-1`` with ``D = diag(fx, fy)``.
The outline of a sphere is such an ellipse (its reduced features ``(Xc, Yc, mu)`` are derived by
:meth:`vservo_sim.features.Sphere.from_measured`). :func:`fit_ellipse` takes the whole frame's Canny points
(initialisation); :func:`track_ellipse` searches along the predicted outline's normals only (moving edges, tracking).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..pinhole.intrinsics import Intrinsics
from .lines import EdgeMap
from .moving_edges import MOVING_EDGES, EdgeSamples, GreyImage, MovingEdges, search_normals

__all__ = [
    "EllipseFit",
    "ellipse_to_normalized",
    "ellipse_to_pixels",
    "fit_ellipse",
    "perimeter_px",
    "radial_distance",
    "track_ellipse",
]


def ellipse_to_pixels(s: np.ndarray, K: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Normalized moments ``s`` -> pixel centre ``(2,)`` and pixel moment matrix ``mu_px`` (2x2)."""
    s = np.asarray(s, dtype=float)
    D = np.diag([K.fx, K.fy])
    mu = np.array([[s[2], s[3]], [s[3], s[4]]])
    return K.to_pixels(s[:2]), D @ mu @ D


def ellipse_to_normalized(centre_px: np.ndarray, mu_px: np.ndarray, K: Intrinsics) -> np.ndarray:
    """Pixel centre and moment matrix -> normalized ``(Xc, Yc, mu20, mu11, mu02)``."""
    Di = np.diag([1.0 / K.fx, 1.0 / K.fy])
    mu = Di @ mu_px @ Di
    c = K.to_normalized(np.asarray(centre_px, dtype=float))
    return np.array([c[0], c[1], mu[0, 0], mu[0, 1], mu[1, 1]])


def radial_distance(uv: np.ndarray, centre: np.ndarray, mu_px: np.ndarray) -> np.ndarray:
    """Signed distance (px, positive outside) of points to the ellipse along the ray from its centre."""
    dx, dy = uv[:, 0] - centre[0], uv[:, 1] - centre[1]
    m20, m11, m02 = mu_px[0, 0], mu_px[0, 1], mu_px[1, 1]
    q = (m02 * dx * dx - 2.0 * m11 * dx * dy + m20 * dy * dy) / (m20 * m02 - m11 * m11)  # d^T mu^-1 d
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(q > 0, np.hypot(dx, dy) * (1.0 - 1.0 / np.sqrt(q)), -np.inf)


def perimeter_px(mu_px: np.ndarray) -> float:
    """Ramanujan's approximation of the perimeter (px) of the ellipse with moment matrix ``mu_px``."""
    a, b = np.sqrt(np.maximum(np.linalg.eigvalsh(mu_px), 0.0))
    h = ((a - b) / (a + b)) ** 2 if a + b > 0 else 0.0
    return float(np.pi * (a + b) * (1.0 + 3.0 * h / (10.0 + np.sqrt(4.0 - 3.0 * h))))


@dataclass(frozen=True)
class EllipseFit:
    """An ellipse measured in one frame.

    Attributes:
        s: ``(Xc, Yc, mu20, mu11, mu02)`` normalized.
        centre_px, mu_px: the same in pixels.
        residual: RMS radial distance (px) of the inlier edge points.
        support: number of inlier edge points.
        expected: what ``support`` is compared with: the predicted perimeter (px) for :func:`fit_ellipse`,
            the number of search sites for :func:`track_ellipse`.
        inliers: ``(M, 2)`` inlier edge points (px).
    """

    s: np.ndarray
    centre_px: np.ndarray
    mu_px: np.ndarray
    residual: float
    support: int
    expected: float
    inliers: np.ndarray


def _select(edges: EdgeMap, centre: np.ndarray, mu_px: np.ndarray, band: float, max_angle_deg: float) -> np.ndarray:
    dist = radial_distance(edges.uv, centre, mu_px)
    grad = (edges.uv - centre) @ np.linalg.inv(mu_px)
    gn = np.linalg.norm(grad, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cosang = np.abs(np.einsum("ni,ni->n", grad, edges.normal)) / gn
    return (np.abs(dist) <= band) & (cosang >= np.cos(np.deg2rad(max_angle_deg)))


def _fit_px(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    (uc, vc), (w, h), ang = cv2.fitEllipse(pts.astype(np.float32))
    if not (np.isfinite([uc, vc, w, h, ang]).all() and w > 0 and h > 0):
        return None
    c, s = np.cos(np.deg2rad(ang)), np.sin(np.deg2rad(ang))
    R = np.array([[c, -s], [s, c]])
    return np.array([uc, vc], dtype=float), R @ np.diag([(w / 2) ** 2, (h / 2) ** 2]) @ R.T


def fit_ellipse(
    edges: EdgeMap, s_pred: np.ndarray, K: Intrinsics, *, band: float = 4.0, max_angle_deg: float = 30.0
) -> EllipseFit | None:
    """Fit the ellipse near the prediction ``s_pred`` (normalized moments) to the frame's edge points.

    Edge points within ``band`` px (radially) of the predicted outline whose gradient is within
    ``max_angle_deg`` of its normal are fitted (``cv2.fitEllipse``), then those within 1.5 and 1 px of
    the fit, twice. Returns ``None`` with fewer than 6 supporting points or a degenerate fit.
    """
    centre, mu_px = ellipse_to_pixels(s_pred, K)
    if not np.all(np.linalg.eigvalsh(mu_px) > 0):
        return None
    expected = perimeter_px(mu_px)
    sel = _select(edges, centre, mu_px, band, max_angle_deg)
    for tol in (1.5, 1.0):
        if sel.sum() < 6:
            return None
        fit = _fit_px(edges.uv[sel])
        if fit is None:
            return None
        centre_f, mu_f = fit
        sel = _select(edges, centre_f, mu_f, tol, max_angle_deg)
    if sel.sum() < 6:
        return None
    pts = edges.uv[sel]
    fit = _fit_px(pts)
    if fit is None:
        return None
    centre_f, mu_f = fit
    return _result(pts, centre_f, mu_f, K, expected)


def _result(pts: np.ndarray, centre_f: np.ndarray, mu_f: np.ndarray, K: Intrinsics, expected: float) -> EllipseFit:
    """The fit's features in normalized coordinates, with its RMS radial residual over the inlier points ``pts``."""
    res = float(np.sqrt(np.mean(radial_distance(pts, centre_f, mu_f) ** 2)))
    return EllipseFit(
        s=ellipse_to_normalized(centre_f, mu_f, K),
        centre_px=centre_f,
        mu_px=mu_f,
        residual=res,
        support=int(len(pts)),
        expected=expected,
        inliers=pts,
    )


def track_ellipse(
    grey: GreyImage,
    s_pred: np.ndarray,
    K: Intrinsics,
    *,
    search: MovingEdges = MOVING_EDGES,
    max_angle_deg: float = 30.0,
    passes: int = 2,
) -> EllipseFit | None:
    """Measure the ellipse near the prediction ``s_pred`` (normalized moments) by moving edges.

    Sites about every ``search.step`` px around the predicted outline are searched along its normals within
    ``search.band`` px (:func:`.moving_edges.search_normals`); the edge points are fitted (``cv2.fitEllipse``),
    then those within 1.5 and 1 px (radially) of the fit, twice. When the fit lies over ``search.band / 2`` px
    from the prediction somewhere, the outline is searched again from the fit, up to ``passes`` searches
    in all. Returns ``None`` with fewer than 6 supporting points or a degenerate fit.
    """
    centre, mu_px = ellipse_to_pixels(s_pred, K)
    fit = None
    for _ in range(max(1, passes)):
        lam, V = np.linalg.eigh(mu_px)
        if not np.all(lam > 0):
            return None
        m = max(24, int(np.ceil(perimeter_px(mu_px) / search.step)))
        phi = np.arange(m) * (2.0 * np.pi / m)
        rel = (np.stack([np.cos(phi), np.sin(phi)], axis=1) * np.sqrt(lam)) @ V.T
        normals = rel @ np.linalg.inv(mu_px)
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        sites = centre + rel
        found = search_normals(
            grey, sites, normals, search.band, min_contrast=search.min_contrast, max_angle_deg=max_angle_deg
        )
        fit = _fit_found(found, K)
        if fit is None or np.max(np.abs(radial_distance(sites, fit.centre_px, fit.mu_px))) <= 0.5 * search.band:
            break
        centre, mu_px = fit.centre_px, fit.mu_px
    return fit


def _fit_found(found: EdgeSamples, K: Intrinsics) -> EllipseFit | None:
    """The ellipse through moving-edge points: fit all, then those within 1.5 and 1 px of the fit."""
    sel, prev = np.ones(len(found.uv), dtype=bool), None
    for tol in (1.5, 1.0, None):
        if sel.sum() < 6:
            return None
        if prev is None or not np.array_equal(sel, prev):  # the same points give the same fit
            fit = _fit_px(found.uv[sel])
            if fit is None:
                return None
            centre_f, mu_f = fit
        prev = sel
        if tol is not None:
            sel = np.abs(radial_distance(found.uv, centre_f, mu_f)) <= tol
    return _result(found.uv[sel], centre_f, mu_f, K, float(found.sites))
