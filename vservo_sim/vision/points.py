"""Image points (paper Eq. 4) as the centroids of small contrasting blobs (dots), near their predictions.

In a window around the predicted pixel the background level is the median of the window's border; the
blob is the connected region, nearest the prediction, whose contrast to the background exceeds half the
window's largest contrast (the mid-level), grown by one pixel to take in its anti-aliased rim. Its
centre is the contrast-weighted (background-subtracted grey-level) centroid. The centroid of a dot's
image is the centre of the imaged disc's ellipse, which differs from the projection of the dot's centre
by a term of the order of (dot radius / depth)^2: negligible for dots of a few pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..pinhole.intrinsics import Intrinsics
from .moving_edges import to_grey

__all__ = ["BlobFit", "fit_blob"]


@dataclass(frozen=True)
class BlobFit:
    """A blob measured in one frame.

    Attributes:
        s: ``(X, Y)`` normalized centroid.
        uv: the centroid in pixels.
        area: the blob's area (px) at the mid-level.
        residual: distance (px) from the prediction to the centroid.
    """

    s: np.ndarray
    uv: np.ndarray
    area: float
    residual: float


def fit_blob(
    image: np.ndarray, s_pred: np.ndarray, K: Intrinsics, *, half_window: int = 12, min_contrast: float = 20.0
) -> tuple[BlobFit | None, str]:
    """Measure the blob near the predicted point ``s_pred`` (normalized) in ``image``, grey ``(H, W)`` or
    RGB ``(H, W, 3)`` (only the search window is converted to grey levels).

    The window grows (up to 4 times) while the blob touches its border.

    Returns:
        ``(fit, "")``, or ``(None, reason)`` when the prediction is outside the image, the contrast is
        below ``min_contrast`` grey levels, or the blob touches the image border.
    """
    uv_p = K.to_pixels(np.asarray(s_pred, dtype=float)[:2])
    h, w = image.shape[:2]
    if not K.in_image(uv_p):
        return None, f"predicted at pixel ({uv_p[0]:.1f}, {uv_p[1]:.1f}), outside the image"
    hw = int(half_window)
    for _ in range(3):
        u0, v0 = int(round(uv_p[0])) - hw, int(round(uv_p[1])) - hw
        u1, v1 = u0 + 2 * hw + 1, v0 + 2 * hw + 1
        cu0, cv0, cu1, cv1 = max(u0, 0), max(v0, 0), min(u1, w), min(v1, h)
        win = to_grey(image[cv0:cv1, cu0:cu1])
        border = np.concatenate([win[0], win[-1], win[:, 0], win[:, -1]])
        contrast = np.abs(win - np.median(border))
        peak = float(contrast.max())
        if peak < min_contrast:
            return None, f"no blob: contrast {peak:.0f} < {min_contrast:.0f} grey levels near the prediction"
        mask = (contrast >= 0.5 * peak).astype(np.uint8)
        n, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
        pu, pv = uv_p[0] - cu0, uv_p[1] - cv0
        k = 1 + int(np.argmin(np.hypot(cents[1:, 0] - pu, cents[1:, 1] - pv)))
        x, y, bw, bh, area = stats[k]
        touches_window = x == 0 or y == 0 or x + bw == win.shape[1] or y + bh == win.shape[0]
        if not touches_window:
            break
        clipped = (cu0, cv0, cu1, cv1) != (u0, v0, u1, v1)
        if clipped:
            return None, "the blob touches the image border"
        hw *= 2
    else:
        return None, f"the blob is larger than the search window ({2 * hw + 1} px)"
    region = cv2.dilate((labels == k).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    wts = contrast * region
    vv, uu = np.mgrid[0 : win.shape[0], 0 : win.shape[1]]
    uv = np.array([(wts * uu).sum(), (wts * vv).sum()]) / wts.sum() + [cu0, cv0]
    return BlobFit(s=K.to_normalized(uv), uv=uv, area=float(area), residual=float(np.linalg.norm(uv - uv_p))), ""
