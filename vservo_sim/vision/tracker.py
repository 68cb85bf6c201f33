"""Frame-to-frame tracking of a scenario's features in rendered images, with loss detection.

Each frame every feature is predicted (from the caller's ``s_pred``, else from the last two measurements
at constant velocity, else from the last one), searched for near the prediction only (a band around a
line or an ellipse, a window around a point) and checked. :meth:`FeatureTracker.init` works on the whole
frame (LSD segments, Canny edge points: a rough guess may be far off); :meth:`FeatureTracker.update`
searches only along the predicted primitives' normals (moving edges, :mod:`.moving_edges`), so that its
cost is that of the features' length, not of the image. Then the checks: enough edge support along the predicted
primitive, a small fit residual, inside the image. A feature that fails is reported ``"lost"`` with the
frame index and the reason, and stays lost until :meth:`FeatureTracker.init` is called again: the
tracker never returns a guess in place of a measurement.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import cv2
import numpy as np

from ..features.base import wrap_angle
from ..features.sphere import sphere_moments
from ..intrinsics import Intrinsics
from .ellipses import ellipse_to_pixels, fit_ellipse, reduced_sphere, track_ellipse
from .lines import EdgeMap, edge_map, fit_line, line_to_pixels, lsd_segments, snap_to_lsd, track_lines, visible_length
from .moving_edges import SOBEL_PER_GREY_LEVEL, GreyImage
from .points import fit_blob
from .segments import fit_segment, track_segment

__all__ = [
    "KIND_SIZES",
    "SEARCHES",
    "FeatureReport",
    "FeatureTracker",
    "TrackResult",
    "UnknownFeatureKind",
    "extraction_error",
    "parse_spec",
]

log = logging.getLogger(__name__)

#: Number of components of ``s`` per kind.
KIND_SIZES: dict[str, int] = {
    "point": 2,
    "segment": 4,
    "line": 2,
    "cylinder": 4,
    "circle": 5,
    "ellipse": 5,
    "sphere": 5,
    "sphere_reduced": 3,
}
#: Which components are angles, per kind.
KIND_ANGLES: dict[str, tuple[bool, ...]] = {
    "point": (False, False),
    "segment": (False, False, False, True),
    "line": (False, True),
    "cylinder": (False, True, False, True),
    "circle": (False,) * 5,
    "ellipse": (False,) * 5,
    "sphere": (False,) * 5,
    "sphere_reduced": (False,) * 3,
}
_ELLIPSES = ("circle", "ellipse", "sphere", "sphere_reduced")
#: The edge searches of :meth:`FeatureTracker.update`.
SEARCHES = ("moving_edges", "whole_image")


class UnknownFeatureKind(ValueError):
    """A feature kind the vision side cannot extract."""


def parse_spec(spec: Any) -> list[str]:
    """Kinds from a FeatureSet, a list of Feature objects or a list of kind names.

    A sphere feature with 3 components (``Sphere(..., reduced=True)``) is ``"sphere_reduced"``.
    """
    features = getattr(spec, "features", spec)
    kinds = []
    for f in features:
        kind = f if isinstance(f, str) else getattr(f, "kind", None)
        if kind == "sphere" and not isinstance(f, str) and len(f.labels) == 3:
            kind = "sphere_reduced"
        if kind not in KIND_SIZES:
            raise UnknownFeatureKind(f"cannot track feature kind {kind!r}: known kinds are {sorted(KIND_SIZES)}")
        kinds.append(kind)
    if not kinds:
        raise ValueError("nothing to track: the spec has no features")
    return kinds


@dataclass
class FeatureReport:
    """One feature in one frame: ``status`` ``"ok"`` or ``"lost"``, its ``s`` (``None`` if lost), the fit
    residual (px), the support (fraction of the predicted primitive's length backed by edge points) and
    why it was lost."""

    index: int
    kind: str
    status: str
    s: np.ndarray | None
    residual_px: float = float("nan")
    support: float = float("nan")
    message: str = ""


@dataclass
class TrackResult:
    """The features of one frame.

    Attributes:
        frame: the frame index (0 for :meth:`FeatureTracker.init`).
        s: the stacked features (normalized), or ``None`` if any feature is lost.
        ok: whether every feature was measured.
        message: empty when ok, else one line per lost feature naming it and the frame.
        features: the per-feature reports.
        time_ms: the extraction time of the frame.
    """

    frame: int
    s: np.ndarray | None
    ok: bool
    message: str
    features: list[FeatureReport] = field(default_factory=list)
    time_ms: float = 0.0

    @property
    def status(self) -> str:
        return "ok" if self.ok else "lost"

    @property
    def residuals(self) -> np.ndarray:
        """Per-feature fit residuals (px), NaN for lost features."""
        return np.array([f.residual_px for f in self.features])

    @property
    def lost(self) -> list[FeatureReport]:
        return [f for f in self.features if f.status == "lost"]


class FeatureTracker:
    """Extract and track features stacked as a scenario's FeatureSet, in RGB images.

    Args:
        spec: a FeatureSet, a list of Feature objects or a list of kinds (see :data:`KIND_SIZES`).
        intrinsics: the camera's intrinsics (normalized <-> pixels).
        band_px: half-width of the search band around each predicted line / ellipse while tracking.
        step_px: spacing of the moving-edge sites along a predicted line / outline while tracking.
        search: how :meth:`update` looks for edges: ``"moving_edges"`` (along the predictions' normals
            only) or ``"whole_image"`` (Canny on the whole frame, the initialisation's path: slower, kept
            for comparison).
        init_band_px: the same for :meth:`init`, whose guess may be rough.
        min_support: the smallest fraction of the predicted primitive (visible line length, ellipse
            perimeter, segment length) that edge points must cover.
        max_residual_px: the largest RMS fit residual accepted.
        use_velocity: predict at constant velocity from the last two frames when no ``s_pred`` is given.
        canny: Canny's hysteresis thresholds (L2 Sobel magnitude) of the initialisation; the high one,
            divided by 8 (grey levels per px), is the moving edges' contrast threshold.
        cv_threads: ``cv2.setNumThreads`` (process-wide) at construction; ``None`` leaves it alone. One
            thread by default: tracking makes only small OpenCV calls, which two threads do not speed up
            (benchmarks/bench_vision.py), and a single one leaves the other core to the renderer.
    """

    def __init__(
        self,
        spec: Any,
        intrinsics: Intrinsics,
        *,
        band_px: float = 4.0,
        step_px: float = 3.0,
        search: str = "moving_edges",
        init_band_px: float = 20.0,
        min_support: float = 0.6,
        max_residual_px: float = 0.75,
        use_velocity: bool = True,
        canny: tuple[float, float] = (20.0, 60.0),
        cv_threads: int | None = 1,
    ) -> None:
        self.kinds = parse_spec(spec)
        self.K = intrinsics
        self.band_px, self.init_band_px = float(band_px), float(init_band_px)
        if not (self.band_px > 0 and self.init_band_px > 0 and step_px > 0):
            raise ValueError(
                f"band_px, init_band_px and step_px must be positive, got {band_px}, {init_band_px}, {step_px}"
            )
        self.step_px = float(step_px)
        if search not in SEARCHES:
            raise ValueError(f"unknown edge search {search!r}: expected one of {SEARCHES}")
        self.search = search
        if cv_threads is not None:
            cv2.setNumThreads(int(cv_threads))
        self.min_support, self.max_residual_px = float(min_support), float(max_residual_px)
        self.use_velocity, self.canny = bool(use_velocity), canny
        self.slices: list[slice] = []
        i = 0
        for k in self.kinds:
            self.slices.append(slice(i, i + KIND_SIZES[k]))
            i += KIND_SIZES[k]
        self.size = i
        self.angle_mask = np.concatenate([KIND_ANGLES[k] for k in self.kinds])
        self._frame = -1
        self._state: list[np.ndarray | None] = []  # last measurement (full moments for reduced spheres)
        self._prev: list[np.ndarray | None] = []
        self._lost: list[str] = []

    @property
    def frame(self) -> int:
        """Index of the last processed frame (-1 before :meth:`init`)."""
        return self._frame

    def init(self, image: np.ndarray, s_guess: np.ndarray) -> TrackResult:
        """Start tracking (frame 0) from a guess ``s_guess`` of the stacked features (e.g. the projection
        of a rough pose, or the desired features near convergence). Lines are first snapped to the
        nearest LSD segment; every feature is searched for within ``init_band_px`` of its guess."""
        s_guess = self._check(s_guess)
        self._frame = 0
        n = len(self.kinds)
        self._state, self._prev, self._lost = [None] * n, [None] * n, [""] * n
        preds = [self._full(k, s_guess[sl]) for k, sl in zip(self.kinds, self.slices)]
        return self._measure(image, preds, self.init_band_px, snap=True)

    def update(self, image: np.ndarray, s_pred: np.ndarray | None = None) -> TrackResult:
        """Track in the next frame, from ``s_pred`` (stacked features predicted for this frame, e.g.
        ``s + L T_S dt``) or else from the tracker's own prediction."""
        if self._frame < 0:
            raise RuntimeError("FeatureTracker.update before init: call init(image, s_guess) first")
        self._frame += 1
        if s_pred is not None:
            s_pred = self._check(s_pred)
            preds = [self._full(k, s_pred[sl]) for k, sl in zip(self.kinds, self.slices)]
        else:
            preds = [self._predict(i) for i in range(len(self.kinds))]
        return self._measure(image, preds, self.band_px, snap=False)

    # -- internals ---------------------------------------------------------------------------------------

    def _check(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float).reshape(-1)
        if s.shape != (self.size,):
            raise ValueError(f"expected {self.size} stacked feature values for kinds {self.kinds}, got {s.size}")
        return s

    @staticmethod
    def _full(kind: str, s: np.ndarray) -> np.ndarray:
        return sphere_moments(*s) if kind == "sphere_reduced" else np.array(s, dtype=float)

    def _predict(self, i: int) -> np.ndarray | None:
        cur, prev = self._state[i], self._prev[i]
        if cur is None or not self.use_velocity or prev is None:
            return cur
        ang = np.array(KIND_ANGLES[self.kinds[i]]) if self.kinds[i] != "sphere_reduced" else np.zeros(5, bool)
        d = cur - prev
        d[ang] = wrap_angle(d[ang])
        p = cur + d
        p[ang] = wrap_angle(p[ang])
        if self.kinds[i] in _ELLIPSES and not (p[2] > 0 and p[4] > 0 and p[2] * p[4] > p[3] ** 2):
            return cur
        return p

    def _measure(self, image: np.ndarray, preds: list[np.ndarray | None], band: float, snap: bool) -> TrackResult:
        t0 = time.perf_counter()
        frame = _Frame(image, self.canny)
        reports = []
        for i, (kind, pred) in enumerate(zip(self.kinds, preds)):
            if self._lost[i]:
                reports.append(FeatureReport(i, kind, "lost", None, message=self._lost[i]))
                continue
            try:
                full, res, sup, why = self._measure_one(kind, pred, frame, band, snap)
            except (ValueError, np.linalg.LinAlgError) as exc:  # degenerate predictions: a loss, not a crash
                full, res, sup, why = None, np.nan, np.nan, f"degenerate prediction ({exc})"
            if full is None:
                msg = f"frame {self._frame}: feature {i} ({kind}) lost: {why}"
                self._lost[i] = msg
                log.info(msg)
                reports.append(FeatureReport(i, kind, "lost", None, res, sup, msg))
                continue
            self._prev[i], self._state[i] = self._state[i], full
            s = reduced_sphere(full) if kind == "sphere_reduced" else full
            reports.append(FeatureReport(i, kind, "ok", s, res, sup))
        ok = all(r.status == "ok" for r in reports)
        s = np.concatenate([r.s for r in reports]) if ok else None
        message = "; ".join(r.message for r in reports if r.status == "lost")
        return TrackResult(self._frame, s, ok, message, reports, 1e3 * (time.perf_counter() - t0))

    def _measure_one(self, kind: str, pred: np.ndarray | None, frame: _Frame, band: float, snap: bool):
        """One feature: ``(s_full or None, residual, support, why lost)``. ``snap``: the whole-frame path
        of :meth:`init` (LSD, Canny); otherwise moving edges along the prediction (or Canny again with
        ``search="whole_image"``)."""
        K = self.K
        whole = snap or self.search == "whole_image"
        if pred is None:
            return None, np.nan, np.nan, "no prediction"
        contrast = self.canny[1] / SOBEL_PER_GREY_LEVEL
        if kind == "point":
            fit, why = fit_blob(frame.image, pred, K, half_window=max(int(round(band * 3)), 8))
            if fit is None:
                return None, np.nan, np.nan, why
            return fit.s, fit.residual, 1.0, ""
        if kind == "segment":
            if whole:
                fit, why = fit_segment(frame.edges, pred, K, band=band)
            else:
                fit, why = track_segment(frame.grey, pred, K, band=band, step=self.step_px, min_contrast=contrast)
            if fit is None:
                return None, np.nan, np.nan, why
            sup = fit.support / fit.expected
            return self._accept(fit.s, fit.residual, sup, "segment")
        if kind in ("line", "cylinder"):
            lines = [(float(pred[j]), float(pred[j + 1])) for j in range(0, len(pred), 2)]
            for j, (rho, theta) in enumerate(lines):
                if visible_length(*line_to_pixels(rho, theta, K), K.width, K.height) < 10.0:
                    return None, np.nan, np.nan, f"line {j + 1} leaves the image"
            if whole:
                fits = []
                for rho, theta in lines:
                    snapped = (
                        snap_to_lsd(None, rho, theta, K, max_distance_px=band, segments=frame.lsd) if snap else None
                    )
                    fits.append(fit_line(frame.edges, *(snapped or (rho, theta)), K, band=band))
            else:
                fits = track_lines(frame.grey, lines, K, band=band, step=self.step_px, min_contrast=contrast)
            out, res, sups = [], [], []
            for j, fit in enumerate(fits):
                if fit is None:
                    return None, np.nan, np.nan, f"no edge points near line {j + 1}"
                out += [fit.rho, fit.theta]
                res.append(fit.residual)
                sups.append(fit.support / fit.expected)
            s = np.array(out)
            if kind == "cylinder":
                s = self._order_limbs(s, pred)
                if _same_line(s[:2], s[2:], K):
                    return None, np.nan, np.nan, "both limbs snapped to the same edge"
            return self._accept(s, max(res), min(sups), "line")
        if kind in _ELLIPSES:
            centre, mu_px = ellipse_to_pixels(pred, K)
            ext = np.sqrt(np.clip(np.diag(mu_px), 0.0, None))
            lo, hi = centre - ext, centre + ext
            if not (lo[0] >= 1.0 and lo[1] >= 1.0 and hi[0] <= K.width - 2.0 and hi[1] <= K.height - 2.0):
                return None, np.nan, np.nan, "the ellipse leaves the image"
            if whole:
                fit = fit_ellipse(frame.edges, pred, K, band=band)
            else:
                fit = track_ellipse(frame.grey, pred, K, band=band, step=self.step_px, min_contrast=contrast)
            if fit is None:
                return None, np.nan, np.nan, "no ellipse edge near the prediction"
            return self._accept(fit.s, fit.residual, fit.support / fit.expected, "ellipse")
        raise UnknownFeatureKind(kind)

    def _accept(self, s, residual, support, what):
        if support < self.min_support:
            return None, residual, support, f"{what} edge covers {100 * support:.0f} % of it (occluded or out of view)"
        if residual > self.max_residual_px:
            return None, residual, support, f"{what} fit residual {residual:.2f} px > {self.max_residual_px} px"
        return s, residual, support, ""

    @staticmethod
    def _order_limbs(s: np.ndarray, pred: np.ndarray) -> np.ndarray:
        """The limb order (and orientations) closest to the predicted pair."""

        def cost(a, b):
            return abs(a[0] - b[0]) + abs(wrap_angle(a[1] - b[1]))

        straight = cost(s[:2], pred[:2]) + cost(s[2:], pred[2:])
        swapped = cost(s[2:], pred[:2]) + cost(s[:2], pred[2:])
        return s if straight <= swapped else np.concatenate([s[2:], s[:2]])


class _Frame:
    """One image and what the features of the frame share, each computed on first use: the grey levels
    (moving edges), the Canny edge points and the LSD segments (initialisation)."""

    def __init__(self, image: np.ndarray, canny: tuple[float, float]) -> None:
        self.image = np.asarray(image)
        self.grey = GreyImage(self.image)
        self._canny = canny

    @cached_property
    def edges(self) -> EdgeMap:
        return edge_map(self.grey.grey, *self._canny)

    @cached_property
    def lsd(self) -> np.ndarray:
        return lsd_segments(self.grey.grey)


def _same_line(l1: np.ndarray, l2: np.ndarray, K: Intrinsics) -> bool:
    n1, r1 = line_to_pixels(l1[0], l1[1], K)
    n2, r2 = line_to_pixels(l2[0], l2[1], K)
    if n1 @ n2 < 0:
        n2, r2 = -n2, -r2
    c = np.array([K.cx, K.cy])
    return bool(abs((n1 @ c - r1) - (n2 @ c - r2)) < 1.5 and n1 @ n2 > np.cos(np.deg2rad(1.0)))


def extraction_error(spec: Any, s_measured: np.ndarray, s_exact: np.ndarray, K: Intrinsics) -> dict[str, Any]:
    """Per-kind extraction error between measured and exact stacked features, for ``summary.json``.

    Args:
        spec: as for :class:`FeatureTracker`.
        s_measured, s_exact: ``(n,)`` or ``(T, n)``; frames where ``s_measured`` has NaN (lost) are skipped.

    Returns:
        ``{kind: {parameter: {"median": .., "max": .., "unit": ..}}, "frames": T_used}``; lines' ``rho``
        in pixels (the normal shift), angles in degrees, centres and lengths in pixels, moments relative
        to ``(mu20 + mu02) / 2`` of the exact ellipse.
    """
    kinds = parse_spec(spec)
    sm = np.atleast_2d(np.asarray(s_measured, dtype=float))
    se = np.atleast_2d(np.asarray(s_exact, dtype=float))
    if sm.shape != se.shape:
        raise ValueError(f"measured and exact features differ in shape: {sm.shape} vs {se.shape}")
    good = np.isfinite(sm).all(axis=1) & np.isfinite(se).all(axis=1)
    sm, se = sm[good], se[good]
    if sm.shape[1] != sum(KIND_SIZES[k] for k in kinds):
        raise ValueError(
            f"features have {sm.shape[1]} components, the kinds {kinds} need {sum(KIND_SIZES[k] for k in kinds)}"
        )
    errs: dict[str, dict[str, list[np.ndarray]]] = {}
    i = 0
    for kind in kinds:
        m, e = sm[:, i : i + KIND_SIZES[kind]], se[:, i : i + KIND_SIZES[kind]]
        i += KIND_SIZES[kind]
        d = errs.setdefault(kind, {})
        for name, v in _errors(kind, m, e, K).items():
            d.setdefault(name, []).append(v)
    out: dict[str, Any] = {"frames": int(len(sm))}
    for kind, d in errs.items():
        out[kind] = {}
        for name, vals in d.items():
            v = np.concatenate(vals)
            unit = "deg" if name.endswith("_deg") else "px" if name.endswith("_px") else "relative"
            out[kind][name] = {
                "median": float(np.median(v)) if v.size else float("nan"),
                "max": float(np.max(v)) if v.size else float("nan"),
                "unit": unit,
            }
    return out


def _errors(kind: str, m: np.ndarray, e: np.ndarray, K: Intrinsics) -> dict[str, np.ndarray]:
    def centre_px(a, b):
        return np.linalg.norm(K.to_pixels(a) - K.to_pixels(b), axis=-1)

    if kind == "point":
        return {"XY_px": centre_px(m, e)}
    if kind in ("line", "cylinder"):
        rho, th = [], []
        for j in range(0, m.shape[1], 2):
            th_e = e[:, j + 1]
            scale = np.hypot(np.cos(th_e) / K.fx, np.sin(th_e) / K.fy)
            rho.append(np.abs(m[:, j] - e[:, j]) / scale)
            th.append(np.rad2deg(np.abs(wrap_angle(m[:, j + 1] - th_e))))
        return {"rho_px": np.concatenate(rho), "theta_deg": np.concatenate(th)}
    if kind == "segment":
        a = e[:, 3]
        return {
            "centre_px": centre_px(m[:, :2], e[:, :2]),
            "length_px": np.abs(m[:, 2] - e[:, 2]) * np.hypot(K.fx * np.cos(a), K.fy * np.sin(a)),
            "alpha_deg": np.rad2deg(np.abs(wrap_angle(m[:, 3] - a))),
        }
    if kind == "sphere_reduced":
        return {"centre_px": centre_px(m[:, :2], e[:, :2]), "mu_rel": np.abs(m[:, 2] - e[:, 2]) / e[:, 2]}
    scale = 0.5 * (e[:, 2] + e[:, 4])
    return {
        "centre_px": centre_px(m[:, :2], e[:, :2]),
        "mu20_rel": np.abs(m[:, 2] - e[:, 2]) / scale,
        "mu11_rel": np.abs(m[:, 3] - e[:, 3]) / scale,
        "mu02_rel": np.abs(m[:, 4] - e[:, 4]) / scale,
    }
