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
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from ..features import Feature, FeatureSet
from ..features.base import wrap_angle
from ..geometry import as_matrix
from ..pinhole.intrinsics import Intrinsics
from .extractors import Extractor, Search, UnknownFeatureKind, extractor_for
from .lines import EdgeMap, edge_map, lsd_segments
from .moving_edges import SOBEL_PER_GREY_LEVEL, GreyImage, MovingEdges

__all__ = [
    "FeatureReport",
    "FeatureTracker",
    "TrackResult",
    "UnknownFeatureKind",
    "extraction_error",
    "parse_spec",
]

log = logging.getLogger(__name__)



def parse_spec(spec: Any) -> list[Feature]:
    """The features of a FeatureSet or a list of Feature objects, each checked to have an extractor.

    Raises:
        UnknownFeatureKind: a feature the vision side cannot extract (naming it and the known types).
    """
    features = list(getattr(spec, "features", spec))
    for f in features:
        if not isinstance(f, Feature):
            raise UnknownFeatureKind(f"cannot track {f!r}: not a Feature (pass a FeatureSet or Feature objects)")
        extractor_for(f)
    if not features:
        raise ValueError("nothing to track: the spec has no features")
    return features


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
        s_measured: the stacked values of the features the image measured
            (:attr:`FeatureTracker.measured`: a selection's full base), or ``None`` if any feature is lost.
    """

    frame: int
    s: np.ndarray | None
    ok: bool
    message: str
    features: list[FeatureReport] = field(default_factory=list)
    time_ms: float = 0.0
    s_measured: np.ndarray | None = None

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

    Each feature is measured as the feature the image sees for it (:meth:`vservo_sim.features.Feature.measured`,
    kept in :attr:`measured`), by the extractor of that feature's class (:func:`.extractors.extractor_for`), and
    then reduced to its own components: a selection of components is tracked wherever its base is.

    Args:
        spec: a FeatureSet or a list of Feature objects.
        intrinsics: the camera's intrinsics (normalized <-> pixels).
        band_px: half-width of the search band around each predicted line / ellipse while tracking.
        step_px: spacing of the moving-edge sites along a predicted line / outline while tracking.
        init_band_px: the same for :meth:`init`, whose guess may be rough.
        min_support: the smallest fraction of the predicted primitive (visible line length, ellipse
            perimeter, segment length) that edge points must cover.
        max_residual_px: the largest RMS fit residual accepted.
        use_velocity: predict at constant velocity from the last two frames when no ``s_pred`` is given.
        canny: Canny's hysteresis thresholds (L2 Sobel magnitude) of the initialisation; the high one,
            divided by 8 (grey levels per px), is the moving edges' contrast threshold.

    Raises:
        UnknownFeatureKind: a feature whose type has no extractor.
    """

    def __init__(
        self,
        spec: Any,
        intrinsics: Intrinsics,
        *,
        band_px: float = 4.0,
        step_px: float = 3.0,
        init_band_px: float = 20.0,
        min_support: float = 0.6,
        max_residual_px: float = 0.75,
        use_velocity: bool = True,
        canny: tuple[float, float] = (20.0, 60.0),
    ) -> None:
        self.features = parse_spec(spec)
        #: The features the image measures, one per feature (a selection's base, a reduced sphere's full one).
        self.measured: list[Feature] = [f.measured() for f in self.features]
        self._angles = [m.angles for m in self.measured]
        self._extractors: list[Extractor] = [extractor_for(f) for f in self.features]
        self.K = intrinsics
        self.band_px, self.init_band_px = float(band_px), float(init_band_px)
        if not (self.band_px > 0 and self.init_band_px > 0 and step_px > 0):
            raise ValueError(
                f"band_px, init_band_px and step_px must be positive, got {band_px}, {init_band_px}, {step_px}"
            )
        self.step_px = float(step_px)
        self.min_support, self.max_residual_px = float(min_support), float(max_residual_px)
        self.use_velocity, self.canny = bool(use_velocity), canny
        stacked = FeatureSet(self.features)
        self.slices: list[slice] = stacked.slices
        self.size: int = stacked.size
        self.angle_mask: np.ndarray = stacked.angle_mask
        self._searches: dict[float, MovingEdges] = {}  # by band: init's and update's
        self._frame = -1
        self._state: list[np.ndarray | None] = []  # last measurement of each measured feature
        self._prev: list[np.ndarray | None] = []
        self._lost: list[str] = []

    @property
    def frame(self) -> int:
        """Index of the last processed frame (-1 before :meth:`init`)."""
        return self._frame

    def init(
        self,
        image: np.ndarray,
        s_guess: np.ndarray | None = None,
        *,
        cMo: np.ndarray | None = None,
        seen: Callable[[Feature, np.ndarray], np.ndarray] | None = None,
    ) -> TrackResult:
        """Start tracking (frame 0) from a guess: the stacked features ``s_guess`` (e.g. the desired features
        near convergence), or a rough pose ``cMo`` whose projection of the measured features is the guess (what
        a selection of components needs: its components alone do not give its base). Lines are first snapped
        to the nearest LSD segment; every feature is searched for within ``init_band_px`` of its guess.
        ``seen(feature, s)`` maps the pose's projection of a measured feature into the tracker's coordinates
        when its intrinsics are not the camera's (:meth:`vservo_sim.pinhole.calibration.CameraBelief.perceive`): the
        guess then sits on the true pixels, where a user would click.

        Raises:
            ValueError: neither or both of ``s_guess`` and ``cMo``; a guess of the wrong size; a selection's
                components given without a pose (a :class:`DegenerateGeometryError`).
        """
        if (s_guess is None) == (cMo is None):
            raise ValueError("FeatureTracker.init: give one guess, s_guess or cMo")
        self._frame = 0
        n = len(self.features)
        self._state, self._prev, self._lost = [None] * n, [None] * n, [""] * n
        if cMo is not None:
            M = as_matrix(cMo)
            preds = [_or_none(m.project, M) for m in self.measured]
            if seen is not None:
                preds = [None if p is None else seen(m, p) for m, p in zip(self.measured, preds)]
        else:
            s_guess = self._check(s_guess)
            preds = [f.to_measured(s_guess[sl]) for f, sl in zip(self.features, self.slices)]
        return self._measure(image, preds, self.init_band_px, snap=True)

    def update(self, image: np.ndarray, s_pred: np.ndarray | None = None) -> TrackResult:
        """Track in the next frame, from ``s_pred`` (stacked features predicted for this frame, e.g.
        ``s + L T_S dt``; a selection's other components come from its last measurement) or else from the
        tracker's own prediction."""
        if self._frame < 0:
            raise RuntimeError("FeatureTracker.update before init: call init(image, s_guess) first")
        self._frame += 1
        if s_pred is not None:
            s_pred = self._check(s_pred)
            preds = [
                _or_none(f.to_measured, s_pred[sl], self._state[i])
                for i, (f, sl) in enumerate(zip(self.features, self.slices))
            ]
        else:
            preds = [self._predict(i) for i in range(len(self.features))]
        return self._measure(image, preds, self.band_px, snap=False)

    # -- internals ---------------------------------------------------------------------------------------

    def _check(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float).reshape(-1)
        if s.shape != (self.size,):
            names = [f.kind for f in self.features]
            raise ValueError(f"expected {self.size} stacked feature values for {names}, got {s.size}")
        return s

    def _predict(self, i: int) -> np.ndarray | None:
        cur, prev = self._state[i], self._prev[i]
        if cur is None or not self.use_velocity or prev is None:
            return cur
        # cur + (cur - prev), angles wrapped: in Python floats (a few values; the same bits as arrays)
        p = np.array([
            wrap_angle(c + wrap_angle(c - q)) if angle else c + (c - q)
            for c, q, angle in zip(cur.tolist(), prev.tolist(), self._angles[i])
        ])  # fmt: skip
        return p if self._extractors[i].plausible(p) else cur

    def _measure(self, image: np.ndarray, preds: list[np.ndarray | None], band: float, snap: bool) -> TrackResult:
        t0 = time.perf_counter()
        frame = _Frame(image, self.canny)
        whole = snap  # init searches the whole frame (Canny, LSD); update only along the moving edges
        moving = self._searches.get(band)
        if moving is None:
            moving = self._searches[band] = MovingEdges(band, self.step_px, self.canny[1] / SOBEL_PER_GREY_LEVEL)
        search = Search(frame, self.K, band, moving, whole, snap)
        reports = []
        for i, (f, pred) in enumerate(zip(self.features, preds)):
            if self._lost[i]:
                reports.append(FeatureReport(i, f.kind, "lost", None, message=self._lost[i]))
                continue
            ext = self._extractors[i]
            try:
                if pred is None:
                    full, res, sup, why = None, np.nan, np.nan, "no prediction"
                else:
                    full, res, sup, why = ext.measure(pred, search)
                    if ext.fit_checked:
                        full, res, sup, why = self._accept(full, res, sup, why, ext.what)
            except (ValueError, np.linalg.LinAlgError) as exc:  # degenerate predictions: a loss, not a crash
                full, res, sup, why = None, np.nan, np.nan, f"degenerate prediction ({exc})"
            if full is None:
                msg = f"frame {self._frame}: feature {i} ({f.kind}) lost: {why}"
                self._lost[i] = msg
                log.info(msg)
                reports.append(FeatureReport(i, f.kind, "lost", None, res, sup, msg))
                continue
            self._prev[i], self._state[i] = self._state[i], full
            reports.append(FeatureReport(i, f.kind, "ok", f.from_measured(full), res, sup))
        ok = all(r.status == "ok" for r in reports)
        s = np.concatenate([r.s for r in reports]) if ok else None
        s_m = np.concatenate(self._state) if ok else None
        message = "; ".join(r.message for r in reports if r.status == "lost")
        return TrackResult(self._frame, s, ok, message, reports, 1e3 * (time.perf_counter() - t0), s_m)

    def _accept(self, s, residual, support, why, what: str):
        if s is None:
            return s, residual, support, why
        if support < self.min_support:
            return None, residual, support, f"{what} edge covers {100 * support:.0f} % of it (occluded or out of view)"
        if residual > self.max_residual_px:
            return None, residual, support, f"{what} fit residual {residual:.2f} px > {self.max_residual_px} px"
        return s, residual, support, ""


def _or_none(fn, *args):
    """``fn(*args)``, or None where the geometry degenerates (the feature is then lost, named)."""
    try:
        return fn(*args)
    except ValueError:
        return None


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


def extraction_error(spec: Any, s_measured: np.ndarray, s_exact: np.ndarray, K: Intrinsics) -> dict[str, Any]:
    """Extraction error between measured and exact stacked features, per measured type, for ``summary.json``.

    Args:
        spec: as for :class:`FeatureTracker`: features that the image measures themselves (e.g.
            :attr:`FeatureTracker.measured`), or whose values give the measured ones (a reduced sphere).
        s_measured, s_exact: ``(n,)`` or ``(T, n)``; frames where ``s_measured`` has NaN (lost) are skipped.

    Returns:
        ``{kind: {parameter: {"median": .., "max": .., "unit": ..}}, "frames": T_used}``, by the kind of the
        measured feature and the parameters its extractor names (:meth:`.extractors.Extractor.errors`): lines'
        ``rho`` in pixels (the normal shift), angles in degrees, centres and lengths in pixels, moments relative
        to ``(mu20 + mu02) / 2`` of the exact ellipse.

    Raises:
        ValueError: shapes that differ or do not match the features; a selection of components (its values do
            not give its base: pass the measured features).
    """
    features = parse_spec(spec)
    sm = np.atleast_2d(np.asarray(s_measured, dtype=float))
    se = np.atleast_2d(np.asarray(s_exact, dtype=float))
    if sm.shape != se.shape:
        raise ValueError(f"measured and exact features differ in shape: {sm.shape} vs {se.shape}")
    good = np.isfinite(sm).all(axis=1) & np.isfinite(se).all(axis=1)
    sm, se = sm[good], se[good]
    size = sum(f.size for f in features)
    if sm.shape[1] != size:
        raise ValueError(f"features have {sm.shape[1]} components, {[f.kind for f in features]} need {size}")
    errs: dict[str, dict[str, list[np.ndarray]]] = {}
    i = 0
    for f in features:
        m, e = sm[:, i : i + f.size], se[:, i : i + f.size]
        i += f.size
        if f.measured() is not f:
            m = np.array([f.to_measured(row) for row in m]).reshape(len(m), -1)
            e = np.array([f.to_measured(row) for row in e]).reshape(len(e), -1)
        d = errs.setdefault(f.measured().kind, {})
        for name, v in extractor_for(f).errors(m, e, K).items():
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
