"""Moving edges: sub-pixel edge points searched along the normals of a predicted primitive only.

As in ViSP's ``vpMe``: sites are placed along the predicted line or ellipse outline every few pixels;
at each site a 1D grey-level profile is sampled along the normal, within ``+-band`` px (bilinear,
``cv2.remap``, all sites at once), and the edge is the sub-pixel maximum of the profile's derivative
magnitude (a parabola through three samples): on a rendered, anti-aliased step edge, where the intensity
crosses the mid-level, the same estimator as the whole-image path (:func:`vservo_sim.vision.lines.edge_map`).
A point is kept when its contrast reaches the Canny high threshold's level and its gradient (the
tangential derivative is sampled too) is within ``max_angle_deg`` of the normal. The work is
proportional to the primitive's length times the band, not to the image: a few hundred microseconds
per line or ellipse at 640x480.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = [
    "MOVING_EDGES",
    "SOBEL_PER_GREY_LEVEL",
    "EdgeSamples",
    "GreyImage",
    "MovingEdges",
    "search_normals",
    "to_grey",
]

#: The L2 Sobel 3x3 magnitude (what Canny thresholds) of a unit grey-level-per-pixel ramp: 8 times the
#: central difference ``(I(x+1) - I(x-1)) / 2``. Divides the tracker's Canny thresholds into profile contrasts.
SOBEL_PER_GREY_LEVEL = 8.0


@dataclass(frozen=True)
class MovingEdges:
    """How a predicted primitive is searched for along its normals (what the line, ellipse and segment
    trackers share): sites about every ``step`` px along it, each searched within ``band`` px either side for
    an edge of at least ``min_contrast`` grey levels per px."""

    band: float = 4.0
    step: float = 3.0
    min_contrast: float = 60.0 / SOBEL_PER_GREY_LEVEL


#: The default search of the line and ellipse trackers.
MOVING_EDGES = MovingEdges()

#: ``cv2.COLOR_RGB2GRAY``'s weights (ITU-R BT.601), as a 1x3 matrix for ``cv2.transform``.
_GREY_WEIGHTS = np.array([[0.299, 0.587, 0.114]], dtype=np.float32)
_COLS = 1024  # cv2.remap wants maps under SHRT_MAX on each side: long sample lists are folded into rows


def _frame(image: np.ndarray) -> np.ndarray:
    """An RGB ``(H, W, 3)`` or grey ``(H, W)`` image, checked, laid out as cv2 takes it (rows at any positive
    stride, pixels contiguous): as given, or a contiguous copy."""
    image = np.asarray(image)
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise ValueError(f"expected an RGB (H, W, 3) or grey (H, W) image, got shape {image.shape}")
    pixel = (3 * image.itemsize, image.itemsize) if image.ndim == 3 else (image.itemsize,)
    return image if image.strides[0] > 0 and image.strides[1:] == pixel else np.ascontiguousarray(image)


def to_grey(image: np.ndarray) -> np.ndarray:
    """An RGB ``(H, W, 3)`` or grey ``(H, W)`` image as float32 grey levels (``cv2.COLOR_RGB2GRAY``)."""
    image = _frame(image)
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    return image.astype(np.float32, copy=False)


class GreyImage:
    """The grey levels of one frame, sampled at sub-pixel positions (bilinear, borders replicated).

    An RGB frame is sampled in colour (``cv2.remap``) and only the samples are weighted to grey levels (the
    weights of ``cv2.COLOR_RGB2GRAY``): tracking converts no part of the frame, and reads only the pixels
    around its samples. A grey frame is sampled directly. :attr:`grey`, the whole frame's grey levels (the
    initialisation's whole-image search), is converted on first use.

    Args:
        image: RGB ``(H, W, 3)`` or grey ``(H, W)``, uint8 (or uint16, float32).
    """

    def __init__(self, image: np.ndarray) -> None:
        image = _frame(image)
        self.image = image
        self._grey: np.ndarray | None = image.astype(np.float32, copy=False) if image.ndim == 2 else None

    @property
    def shape(self) -> tuple[int, int]:
        return self.image.shape[:2]

    @property
    def grey(self) -> np.ndarray:
        """The whole frame's grey levels (float32)."""
        if self._grey is None:
            self._grey = to_grey(self.image)
        return self._grey

    def sample(self, uv: np.ndarray) -> np.ndarray:
        """Grey levels at float pixel positions ``uv`` ``(..., 2)``."""
        uv = np.asarray(uv, dtype=np.float32)
        return self.sample_xy(uv[..., 0], uv[..., 1])

    def sample_xy(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Grey levels (float32) at pixel abscissae ``u`` and ordinates ``v`` (arrays of one shape)."""
        u, v = np.asarray(u, dtype=np.float32), np.asarray(v, dtype=np.float32)
        shape = u.shape
        if u.size == 0:
            return np.zeros(shape, dtype=np.float32)
        if u.ndim != 2 or max(shape) >= 32767:  # cv2.remap's maps: 2D, each side under SHRT_MAX
            n = u.size
            rows = -(-n // _COLS)
            mu, mv = np.full(rows * _COLS, u.flat[0], np.float32), np.full(rows * _COLS, v.flat[0], np.float32)
            mu[:n], mv[:n] = u.ravel(), v.ravel()
            return self.sample_xy(mu.reshape(rows, _COLS), mv.reshape(rows, _COLS)).ravel()[:n].reshape(shape)
        if self.image.ndim == 2:
            return cv2.remap(self.grey, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        rgb = cv2.remap(self.image, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return cv2.transform(rgb.astype(np.float32, copy=False), _GREY_WEIGHTS).reshape(shape)


@dataclass(frozen=True)
class EdgeSamples:
    """The edge points found along the normals of one primitive's sites.

    Attributes:
        uv: ``(N, 2)`` sub-pixel edge positions (px).
        normal: ``(N, 2)`` the search directions (unit) at those points.
        offset: ``(N,)`` signed distance (px) from the site to the edge along the normal.
        contrast: ``(N,)`` signed derivative along the normal at the edge (grey levels / px).
        site: ``(N,)`` index of the site each point was found from.
        sites: the number of sites searched (what the support is compared with).
    """

    uv: np.ndarray
    normal: np.ndarray
    offset: np.ndarray
    contrast: np.ndarray
    site: np.ndarray
    sites: int


def search_normals(
    grey: GreyImage,
    sites: np.ndarray,
    normals: np.ndarray,
    band: float,
    *,
    min_contrast: float,
    max_angle_deg: float,
) -> EdgeSamples:
    """The strongest edge within ``+-band`` px of each site along its normal, to sub-pixel precision.

    Args:
        grey: the frame.
        sites: ``(M, 2)`` pixel positions on the predicted primitive.
        normals: ``(M, 2)`` unit normals of the primitive there.
        band: half-length of the search (px).
        min_contrast: smallest derivative magnitude (grey levels / px) that counts as an edge.
        max_angle_deg: largest angle between the image gradient at the edge and the normal.
    """
    sites = np.asarray(sites, dtype=float).reshape(-1, 2)
    normals = np.asarray(normals, dtype=float)
    if normals.shape != sites.shape:
        normals = np.broadcast_to(normals, sites.shape)
    m = len(sites)
    if m == 0:
        e = np.zeros((0, 2))
        return EdgeSamples(e, e, np.zeros(0), np.zeros(0), np.zeros(0, dtype=int), 0)
    R = max(1, math.ceil(band))
    k = np.arange(-R - 2, R + 3, dtype=np.float32)  # profile offsets; derivatives at -R-1 .. R+1, peaks at -R .. R
    s32, n32 = sites.astype(np.float32), normals.astype(np.float32)  # the maps in remap's type directly
    prof = grey.sample_xy(s32[:, 0:1] + k * n32[:, 0:1], s32[:, 1:2] + k * n32[:, 1:2])
    D = prof[:, 2:] - prof[:, :-2]  # twice the central derivative
    absD = np.abs(D)
    j = np.argmax(absD[:, 1:-1], axis=1) + 1
    A = absD.ravel()
    at = np.arange(0, m * (2 * R + 3), 2 * R + 3) + j
    a0, a1, a2 = A[at - 1], A[at], A[at + 1]
    # a1 is the interior maximum: the parabola's curvature is <= 0, flat profiles give t = 0
    t = np.maximum(np.minimum(0.5 * (a0 - a2) / np.minimum(a0 - 2.0 * a1 + a2, -1e-9), 0.5), -0.5)
    off = (j - R - 1) + t
    uv_all = sites + off[:, None] * normals
    ux, uy, nx, ny = uv_all[:, 0], uv_all[:, 1], normals[:, 0], normals[:, 1]
    side = grey.sample_xy(np.array([ux - ny, ux + ny], np.float32), np.array([uy + nx, uy - nx], np.float32))
    d_t = side[0] - side[1]  # twice the tangential derivative
    ok = (a1 >= 2.0 * min_contrast) & (np.abs(d_t) <= math.tan(math.radians(max_angle_deg)) * a1)
    site = np.flatnonzero(ok)
    return EdgeSamples(
        uv=uv_all[site], normal=normals[site], offset=off[site], contrast=0.5 * D.ravel()[at[site]], site=site, sites=m
    )
