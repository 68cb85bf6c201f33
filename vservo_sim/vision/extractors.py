"""How the image measures each feature type: one extractor per type, found by the feature's class.

An extractor measures the feature that the image sees (:meth:`vservo_sim.features.Feature.measured`: a
selection of components or a reduced sphere is measured as its full feature, then reduced), near a prediction
of it, in one frame, and says how far a measurement is from the exact one (:meth:`Extractor.errors`, for
``summary.json``). Each extractor names the feature classes it measures (``measures``); :func:`extractors`
finds every extractor class that a module of ``vision/`` defines and keys it by those classes, so a new feature
type adds its extractor (here or in a module of its own), and nothing else of the vision side changes.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from dataclasses import dataclass
from functools import cache
from typing import Any, ClassVar, Protocol

import numpy as np

from ..features import Circle, Cylinder, Feature, Line, Point, Segment, Sphere
from ..features.base import wrap_angle
from ..pinhole.intrinsics import Intrinsics, line_to_pixels
from .ellipses import ellipse_to_pixels, fit_ellipse, track_ellipse
from .lines import fit_line, snap_to_lsd, track_lines, visible_length
from .moving_edges import MovingEdges
from .points import fit_blob
from .segments import fit_segment, track_segment

__all__ = ["Extractor", "Measurement", "Search", "UnknownFeatureKind", "extractor_for", "extractors"]

#: Shortest visible length (px) of a predicted line for it to be searched for.
MIN_VISIBLE_PX = 10.0


class UnknownFeatureKind(ValueError):
    """A feature type the vision side cannot extract."""


@dataclass(frozen=True)
class Search:
    """Where and how one frame is searched: the frame (``image``, ``grey``, ``edges``, ``lsd``), the
    camera, the half-width of the band about the prediction, the moving-edge search (the same band), and
    whether the whole frame is searched (``whole``; ``snap``: lines first snapped to LSD)."""

    frame: Any
    K: Intrinsics
    band: float
    moving_edges: MovingEdges
    whole: bool
    snap: bool


#: One feature measured in one frame: ``(s or None, RMS residual px, support fraction, why lost)``.
Measurement = tuple[np.ndarray | None, float, float, str]


class Extractor(Protocol):
    """Measures one feature type near a prediction of its values."""

    #: The feature classes it measures (and their subclasses, unless one has its own extractor).
    measures: ClassVar[tuple[type[Feature], ...]]
    #: How messages name what was searched for ("line", "ellipse", ...).
    what: str
    #: Whether the tracker checks the measurement's support and residual against its limits.
    fit_checked: bool

    def measure(self, pred: np.ndarray, search: Search) -> Measurement:
        """The feature near ``pred``; its support and residual are checked by the tracker."""
        ...

    def plausible(self, pred: np.ndarray) -> bool:
        """Whether an extrapolated prediction is a valid value of the feature."""
        ...

    def errors(self, m: np.ndarray, e: np.ndarray, K: Intrinsics) -> dict[str, np.ndarray]:
        """Per-frame errors ``(T,)`` of measured ``m`` vs exact ``e`` ``(T, k)``, by parameter; names end in
        ``_px`` or ``_deg``, else relative."""
        ...


def _centre_px(a: np.ndarray, b: np.ndarray, K: Intrinsics) -> np.ndarray:
    return np.linalg.norm(K.to_pixels(a) - K.to_pixels(b), axis=-1)


class PointExtractor:
    """A bright blob's centre (:func:`vservo_sim.vision.points.fit_blob`) in a window about the prediction."""

    measures = (Point,)
    what = "point"
    fit_checked = False  # a blob's residual is its spread about the centroid, not an edge-fit error

    def measure(self, pred: np.ndarray, search: Search) -> Measurement:
        fit, why = fit_blob(search.frame.image, pred, search.K, half_window=max(int(round(search.band * 3)), 8))
        if fit is None:
            return None, np.nan, np.nan, why
        return fit.s, fit.residual, 1.0, ""

    def plausible(self, pred: np.ndarray) -> bool:
        return True

    def errors(self, m: np.ndarray, e: np.ndarray, K: Intrinsics) -> dict[str, np.ndarray]:
        return {"XY_px": _centre_px(m, e, K)}


class SegmentExtractor:
    """A step edge's supporting line and extent (:mod:`vservo_sim.vision.segments`)."""

    measures = (Segment,)
    what = "segment"
    fit_checked = True

    def measure(self, pred: np.ndarray, search: Search) -> Measurement:
        if search.whole:
            fit, why = fit_segment(search.frame.edges, pred, search.K, band=search.band)
        else:
            fit, why = track_segment(search.frame.grey, pred, search.K, search=search.moving_edges)
        if fit is None:
            return None, np.nan, np.nan, why
        return fit.s, fit.residual, fit.support / fit.expected, ""

    def plausible(self, pred: np.ndarray) -> bool:
        return bool(pred[2] > 0.0)

    def errors(self, m: np.ndarray, e: np.ndarray, K: Intrinsics) -> dict[str, np.ndarray]:
        a = e[:, 3]
        return {
            "centre_px": _centre_px(m[:, :2], e[:, :2], K),
            "length_px": np.abs(m[:, 2] - e[:, 2]) * np.hypot(K.fx * np.cos(a), K.fy * np.sin(a)),
            "alpha_deg": np.rad2deg(np.abs(wrap_angle(m[:, 3] - a))),
        }


class LinesExtractor:
    """Image lines ``(rho_1, theta_1, ...)`` (Eq. 8) fitted to edge points in a band about each prediction."""

    measures = (Line,)
    what = "line"
    fit_checked = True

    def measure(self, pred: np.ndarray, search: Search) -> Measurement:
        K, band = search.K, search.band
        flat = np.asarray(pred, dtype=float).tolist()
        lines = list(zip(flat[0::2], flat[1::2]))
        for j, (rho, theta) in enumerate(lines):
            if visible_length(*line_to_pixels(rho, theta, K), K.width, K.height) < MIN_VISIBLE_PX:
                return None, np.nan, np.nan, f"line {j + 1} leaves the image"
        if search.whole:
            fits = []
            for rho, theta in lines:
                snapped = (
                    snap_to_lsd(None, rho, theta, K, max_distance_px=band, segments=search.frame.lsd)
                    if search.snap
                    else None
                )
                fits.append(fit_line(search.frame.edges, *(snapped or (rho, theta)), K, band=band))
        else:
            fits = track_lines(search.frame.grey, lines, K, search=search.moving_edges)
        out, res, sups = [], [], []
        for j, fit in enumerate(fits):
            if fit is None:
                return None, np.nan, np.nan, f"no edge points near line {j + 1}"
            out += [fit.rho, fit.theta]
            res.append(fit.residual)
            sups.append(fit.support / fit.expected)
        return np.array(out), max(res), min(sups), ""

    def plausible(self, pred: np.ndarray) -> bool:
        return True

    def errors(self, m: np.ndarray, e: np.ndarray, K: Intrinsics) -> dict[str, np.ndarray]:
        """``rho`` as the normal shift in pixels, ``theta`` in degrees, all lines together."""
        rho, th = [], []
        for j in range(0, m.shape[1], 2):
            th_e = e[:, j + 1]
            scale = np.hypot(np.cos(th_e) / K.fx, np.sin(th_e) / K.fy)
            rho.append(np.abs(m[:, j] - e[:, j]) / scale)
            th.append(np.rad2deg(np.abs(wrap_angle(m[:, j + 1] - th_e))))
        return {"rho_px": np.concatenate(rho), "theta_deg": np.concatenate(th)}


class CylinderExtractor(LinesExtractor):
    """A cylinder's two limb lines, in the order closest to the prediction and checked to be two edges."""

    measures = (Cylinder,)

    def measure(self, pred: np.ndarray, search: Search) -> Measurement:
        s, res, sup, why = super().measure(pred, search)
        if s is None:
            return s, res, sup, why
        s = _order_limbs(s, pred)
        if _same_line(s[:2], s[2:], search.K):
            return None, np.nan, np.nan, "both limbs snapped to the same edge"
        return s, res, sup, ""


class EllipseExtractor:
    """An ellipse's moments ``(Xc, Yc, mu20, mu11, mu02)`` (Eq. 14) fitted to edge points about the prediction."""

    measures = (Circle, Sphere)
    what = "ellipse"
    fit_checked = True

    def measure(self, pred: np.ndarray, search: Search) -> Measurement:
        K = search.K
        centre, mu_px = ellipse_to_pixels(pred, K)
        ext = np.sqrt(np.clip(np.diag(mu_px), 0.0, None))
        lo, hi = centre - ext, centre + ext
        if not (lo[0] >= 1.0 and lo[1] >= 1.0 and hi[0] <= K.width - 2.0 and hi[1] <= K.height - 2.0):
            return None, np.nan, np.nan, "the ellipse leaves the image"
        if search.whole:
            fit = fit_ellipse(search.frame.edges, pred, K, band=search.band)
        else:
            fit = track_ellipse(search.frame.grey, pred, K, search=search.moving_edges)
        if fit is None:
            return None, np.nan, np.nan, "no ellipse edge near the prediction"
        return fit.s, fit.residual, fit.support / fit.expected, ""

    def plausible(self, pred: np.ndarray) -> bool:
        return bool(pred[2] > 0 and pred[4] > 0 and pred[2] * pred[4] > pred[3] ** 2)

    def errors(self, m: np.ndarray, e: np.ndarray, K: Intrinsics) -> dict[str, np.ndarray]:
        """The centre in pixels; moments relative to ``(mu20 + mu02) / 2`` of the exact ellipse."""
        scale = 0.5 * (e[:, 2] + e[:, 4])
        return {
            "centre_px": _centre_px(m[:, :2], e[:, :2], K),
            "mu20_rel": np.abs(m[:, 2] - e[:, 2]) / scale,
            "mu11_rel": np.abs(m[:, 3] - e[:, 3]) / scale,
            "mu02_rel": np.abs(m[:, 4] - e[:, 4]) / scale,
        }


@cache
def extractors() -> dict[type[Feature], Extractor]:
    """The extractor of each feature class the image measures: one instance of every class with a ``measures``
    that a module of this package defines (found by walking the package, not kept by hand).

    Raises:
        TypeError: two extractors measure the same class.
    """
    package = importlib.import_module(__package__)
    table: dict[type[Feature], Extractor] = {}
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__package__}.{info.name}")
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ != module.__name__ or "measures" not in vars(cls):
                continue
            ext = cls()
            for feature in cls.measures:
                if feature in table:
                    raise TypeError(
                        f"{feature.__name__} has two extractors: {type(table[feature]).__name__} and {cls.__name__}"
                    )
                table[feature] = ext
    return table


def extractor_for(feature: Feature) -> Extractor:
    """The extractor of the feature the image measures for ``feature`` (:meth:`Feature.measured`).

    Raises:
        UnknownFeatureKind: no extractor for that class (nor for a class it derives from).
    """
    measured = feature.measured()
    table = extractors()
    for cls in type(measured).__mro__:
        if cls in table:
            return table[cls]
    known = sorted(c.__name__ for c in table)
    raise UnknownFeatureKind(
        f"cannot track {feature.describe()}: no extractor for {type(measured).__name__} (known: {known})"
    )


def _order_limbs(s: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """The limb order (and orientations) closest to the predicted pair."""

    def cost(rho: float, theta: float, rho_p: float, theta_p: float) -> float:
        return abs(rho - rho_p) + abs(wrap_angle(theta - theta_p))

    (r1, t1, r2, t2), (p1, q1, p2, q2) = s.tolist(), np.asarray(pred, dtype=float).tolist()
    straight = cost(r1, t1, p1, q1) + cost(r2, t2, p2, q2)
    swapped = cost(r2, t2, p1, q1) + cost(r1, t1, p2, q2)
    return s if straight <= swapped else np.concatenate([s[2:], s[:2]])


def _same_line(l1: np.ndarray, l2: np.ndarray, K: Intrinsics) -> bool:
    n1, r1 = line_to_pixels(l1[0], l1[1], K)
    n2, r2 = line_to_pixels(l2[0], l2[1], K)
    if n1 @ n2 < 0:
        n2, r2 = -n2, -r2
    c = np.array([K.cx, K.cy])
    return bool(abs((n1 @ c - r1) - (n2 @ c - r2)) < 1.5 and n1 @ n2 > np.cos(np.deg2rad(1.0)))
