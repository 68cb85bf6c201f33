"""The ideal free-flying camera: moves exactly as commanded and sees the exact projection (no image, no robot).

Each period ``wMc <- wMc exp(T_S dt)`` (Pinocchio's ``exp6``). The world is the object frame at t = 0; a
target may move with a known law (``wMo(t)``). Optional perturbations, all seeded by the scenario's seed:

- image noise: Gaussian, ``sigma`` pixels, i.e. ``sigma / f`` in normalized units, acting on each feature
  as its class says (:meth:`vservo_sim.features.Feature.noise_sigma`: to first order ``sigma / f`` on
  positions, radians on angles, ``2 R sigma / f`` on a second moment ``mu ~ R^2``);
- an intrinsics error: the controller believes the focal length is ``focal_scale * f`` and the principal
  point at ``(cx + du, cy + dv)`` (:class:`vservo_sim.pinhole.calibration.CameraBelief`). Normalized image
  coordinates then become ``(X - du/fx, Y - dv/fy) / focal_scale``: each feature first moves as its class
  says (:meth:`vservo_sim.features.Feature.shift_principal_point`, applied to the feature the image measures
  for it, so that a selection's components shift with their base), then a component of power ``dim`` of the
  normalized length (:attr:`vservo_sim.features.Feature.dims`: 1 for positions, 2 for second moments, 0 for
  angles) scales by ``focal_scale^-dim`` (exact for ``fx = fy``);
- latency: the features observed are those of ``latency_frames`` periods earlier.

All three are applied by :mod:`.perception`, as on the rendered plants and in the batch.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..features import DegenerateGeometryError, FeatureSet
from ..geometry import inverse
from ..pinhole.calibration import CameraBelief
from ..pinhole.intrinsics import Intrinsics
from ..pinhole.visibility import FieldOfView
from .motion import target_motion_law
from .perception import Delay, noise_sigma
from .plant import Observation, StepInfo

__all__ = ["IdealPlant", "ideal_plant"]

_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


class IdealPlant:
    """A camera that integrates ``T_S`` exactly and observes the exact features (a :class:`Plant`).

    Args:
        features: the scenario's feature set.
        start_cMo: the initial pose of the object in the camera frame.
        dt: control period (s).
        wMo_law: ``t -> wMo`` for a moving target (:func:`vservo_sim.sim.motion.target_motion_law`: the world
            is the object frame at t = 0), or None (``wMo = I``).
        intrinsics: the true camera (needed for noise, optional otherwise).
        noise_px: standard deviation of the image noise, pixels.
        focal_scale: the controller's focal length over the true one (1 = exact intrinsics).
        principal_point_px: ``(du, dv)``, where the controller believes the principal point is, relative to
            the true one (pixels).
        latency_frames: frames of delay between the projection and its observation.
        seed: seeds the noise.
        supply_terms: also return the ground-truth 3D terms (for a ``current`` or ``mean`` L).
        check_fov: with ``intrinsics``, a feature that leaves the image is lost (status ``lost``, named), as it
            would be on a real camera; without intrinsics only a feature behind the camera is.
        weight_band_px: with ``intrinsics``, weight each feature in and out of the task by how far inside the image
            it is, over a band of this many pixels along the border (§3.2.5, :meth:`FieldOfView.weights`, from the
            exact projection, as the field-of-view check): a feature may then leave the image, and the run is
            lost only when none is left in it.
    """

    def __init__(
        self,
        features: FeatureSet,
        start_cMo: np.ndarray,
        dt: float,
        *,
        wMo_law: Callable[[float], np.ndarray] | None = None,
        intrinsics: Intrinsics | None = None,
        noise_px: float = 0.0,
        focal_scale: float = 1.0,
        principal_point_px: tuple[float, float] = (0.0, 0.0),
        latency_frames: int = 0,
        seed: int = 0,
        supply_terms: bool = False,
        check_fov: bool = False,
        weight_band_px: float | None = None,
    ) -> None:
        self.belief = CameraBelief(float(focal_scale), (float(principal_point_px[0]), float(principal_point_px[1])))
        if (noise_px > 0 or self.belief.shifted) and intrinsics is None:
            raise ValueError("image noise and a principal-point error in pixels need the camera intrinsics")
        if not dt > 0 or latency_frames < 0 or not focal_scale > 0:
            raise ValueError(f"bad plant settings: dt={dt}, latency_frames={latency_frames}, focal_scale={focal_scale}")
        self.dt = float(dt)
        self.start_cMo = np.array(start_cMo, dtype=float)
        self.wMo_law, self.intrinsics = wMo_law, intrinsics
        self.noise_px, self.focal_scale, self.latency_frames = float(noise_px), float(focal_scale), int(latency_frames)
        self.seed, self.supply_terms = int(seed), supply_terms
        if weight_band_px is not None and intrinsics is None:
            raise ValueError("weighting the features by their place in the image needs the camera's intrinsics")
        self.weight_band_px = weight_band_px
        self._fov = FieldOfView(intrinsics) if (check_fov or weight_band_px) and intrinsics is not None else None
        self.noise_n = 0.0 if intrinsics is None else self.noise_px / intrinsics.fx
        self._perturbed = self.noise_px > 0 or focal_scale != 1.0 or self.belief.shifted
        self._bind(features)
        self.reset()

    @property
    def believed_intrinsics(self) -> Intrinsics | None:
        """The intrinsics the controller reads the image with (the camera's unless ``[perturbations]`` says)."""
        return None if self.intrinsics is None else self.belief.believed(self.intrinsics)

    def set_features(self, features: FeatureSet, *, supply_terms: bool | None = None) -> None:
        """Observe other features from now on (a new phase); the camera, the noise generator and time go on."""
        if supply_terms is not None:
            self.supply_terms = bool(supply_terms)
        self._bind(features)
        self._delay.clear()

    def _bind(self, features: FeatureSet) -> None:
        self.features = features
        self._scale = self.belief.scale_of(features)
        self._first = np.array([sl.start for sl in features.slices], dtype=int)  # one component per feature

    def reset(self) -> None:
        self.t = 0.0
        self.rng = np.random.default_rng(self.seed)
        wMo0 = np.eye(4) if self.wMo_law is None else self.wMo_law(0.0)
        self._wMo = wMo0
        self._wMc = wMo0 @ inverse(self.start_cMo)
        self._delay = Delay(self.latency_frames)
        self._in_view: list[int] = []  # with weighted features: how many had a weight > 0, per observation

    @property
    def wMc(self) -> np.ndarray:
        return self._wMc

    @property
    def wMo(self) -> np.ndarray:
        return self._wMo

    robot = "ideal"

    @property
    def cMo_true(self) -> np.ndarray:
        """The true pose of the object in the camera frame now (the Plant protocol's ground truth)."""
        return self.cMo()

    def link_poses(self) -> dict[str, np.ndarray]:
        """No robot links: the free-flying camera is only the camera."""
        return {}

    def summary(self) -> dict:
        """What the plant adds to the run summary's ``plant`` entry: with weighted features, how many were in the
        task (weight > 0) at the fewest and at the most, and how often that number changed."""
        if self.weight_band_px is None or not self._in_view:
            return {}
        n = np.array(self._in_view)
        return {
            "weighted_features": {
                "band_px": self.weight_band_px,
                "in_task_min": int(n.min()),
                "in_task_max": int(n.max()),
                "changes": int(np.count_nonzero(np.diff(n))),
            }
        }

    def close(self) -> None:
        """Nothing to release."""

    def cMo(self) -> np.ndarray:
        """The true pose of the object in the camera frame now."""
        M = self._wMc
        Rt = M[:3, :3].T
        cMo = np.empty((4, 4))
        cMo[:3, :3] = Rt
        cMo[:3, 3] = -Rt @ M[:3, 3]
        cMo[3] = _LAST_ROW
        return cMo if self.wMo_law is None else cMo @ self._wMo

    def observe(self, on_frame: Callable[[], None] | None = None) -> Observation:
        """The exact features now (the ideal camera takes no image: ``on_frame()`` is called first)."""
        if on_frame is not None:
            on_frame()
        cMo = self.cMo()
        try:
            s_true, terms = self.features.observe(cMo, self.supply_terms)
        except DegenerateGeometryError as exc:
            return Observation(s=None, cMo_true=cMo, status="lost", message=f"t={self.t:.3f}s: {exc}")
        weights = None
        if self.weight_band_px is not None:
            weights = self._fov.weights(self.features, s_true, cMo, self.weight_band_px)
            self._in_view.append(int(np.count_nonzero(weights[self._first])))
            if not weights.any():
                why = "no feature is left inside the image (weighted features, task.visibility_band_px)"
                return Observation(s=None, cMo_true=cMo, status="lost", message=f"t={self.t:.3f}s: {why}")
        elif self._fov is not None:
            why = self._fov.out_of_view(self.features, s_true, cMo)
            if why is not None:
                return Observation(s=None, cMo_true=cMo, status="lost", message=f"t={self.t:.3f}s: {why}")
        s = s_true
        if self._perturbed:
            s = self.belief.perceive_features(self.features, cMo, s_true, self.intrinsics, self._scale)
            if self.noise_n > 0:
                s = s + noise_sigma(self.features, s_true, self.noise_n) * self.rng.standard_normal(s.size)
        s, terms = self._delay.push(s, terms)
        return Observation(
            s=s,
            cMo_true=cMo,
            terms=terms,
            terms_source="ground_truth" if terms is not None else "none",
            s_true=s_true,
            weights=weights,
        )

    def apply(self, T_S: np.ndarray) -> StepInfo:
        self._wMc = self._wMc @ pin.exp6(T_S * self.dt).homogeneous
        self.t += self.dt
        if self.wMo_law is not None:
            self._wMo = self.wMo_law(self.t)
        return StepInfo(T_S_applied=T_S, wMc=self._wMc)


def ideal_plant(sc) -> IdealPlant:
    """The free-flying camera for a scenario, with its target motion and perturbations (``robot = "ideal"``,
    or any scenario run with ``--ideal``)."""
    cam = sc.camera
    K = None
    if cam is not None and cam.complete:
        K = Intrinsics.from_fovy(float(cam.fovy_deg), int(cam.width), int(cam.height))
    if sc.spec.task.visibility_band_px is not None and K is None:
        raise InputError(f"{sc.path}: task.visibility_band_px: needs the image: a [camera] with width, height, fovy")
    pt = sc.perturbations
    return IdealPlant(
        sc.plant_features,
        sc.start_cMo,
        sc.dt,
        wMo_law=target_motion_law(sc.target_motion),
        intrinsics=K,
        noise_px=pt.noise_px,
        focal_scale=pt.focal_scale,
        principal_point_px=tuple(pt.principal_point_px),
        latency_frames=pt.latency_frames,
        seed=sc.seed,
        supply_terms=sc.interaction != "desired",
        check_fov=True if cam is None else cam.check_fov,
        weight_band_px=sc.spec.task.visibility_band_px,
    )
