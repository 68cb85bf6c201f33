"""A plant whose features come from the rendered image through the vision tracker: the UR5's and the cart's.

Each control period (docs/design.md, "one control period") :meth:`VisionPlant.observe` takes the simulator's poses
(``cMo_true`` and the exact ``s_true`` of the same instant: ground truth, labelled, for the extraction error
and the recording), renders the eye-in-hand camera and measures ``s`` in the RGB image only: on the first
frame the tracker is initialised from the start pose's exact projection (as a user clicking the features on
the first image), then it follows the features. A plant built with ``rendered=False`` returns the exact
projection instead (the ground-truth mode). :meth:`VisionPlant._drive` maps ``T_S`` to the robot's inputs
(``robot.velocity``) and holds them for one period of physics, both timed.

The scenario's ``[perturbations]`` act here as on the ideal camera (docs/robustness.md), seeded by its seed:

- an intrinsics error (:class:`vservo_sim.pinhole.calibration.CameraBelief`): the tracker converts pixels with the
  intrinsics the controller believes, as the software of a miscalibrated camera does, so the measured ``s``
  carries the error through the image itself (an independent check of each feature class's
  ``shift_principal_point`` and ``dims``, which the ideal camera applies); it starts on the true pixels (a
  user clicking the features). The exact-feature mode reads the exact projection through the same belief;
- feature noise of ``noise_px`` pixels (``sigma / fx`` normalized, per component as each class's
  :meth:`~vservo_sim.features.Feature.noise_sigma` says) added to the measured features: a noisier extractor,
  not noisier pixel intensities;
- latency: the features (and their 3D terms) observed are those of ``latency_frames`` periods earlier; a lost
  feature is reported at once.

Subclasses (:class:`vservo_sim.sim.arm_plant.ArmPlant`, :class:`vservo_sim.sim.cart.CartPlant`) own the start,
``apply`` and ``summary``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..features.base import DegenerateGeometryError
from ..pinhole.calibration import CameraBelief
from ..scenario.schema import Perturbations
from .perception import Delay, noise_sigma
from .plant import Observation
from .scene import EyeInHandScene

__all__ = ["VisionPlant", "TIMED_STAGES"]

#: The stages of a control period whose durations ``timings`` keeps (s).
TIMED_STAGES = ("render", "extract", "control", "physics")


class VisionPlant:
    """The plumbing of a :class:`vservo_sim.sim.plant.Plant` seeing its features through a MuJoCo camera.

    Attributes set by :meth:`_setup`: ``world`` (an :class:`vservo_sim.sim.scene.EyeInHandScene`), ``features``
    (the scenario's FeatureSet), ``dt`` (the control period), ``rendered``, ``supply_terms``.
    """

    #: ``logging`` format of a lost-feature warning (one ``%s``: the message), logged as the subclass's module.
    _lost_log = "tracking lost: %s"
    #: How the stop warning names the robot.
    _robot_name = "robot"

    world: EyeInHandScene

    def _setup(
        self,
        world: EyeInHandScene,
        features,
        dt: float,
        tracker_factory: Callable[..., Any] | None,
        *,
        rendered: bool,
        supply_terms: bool,
        perturbations: Perturbations | None = None,
        seed: int = 0,
        target_law: Callable[[float], np.ndarray] | None = None,
    ) -> None:
        """Keep the world, the features and the perturbations (none by default); default tracker:
        :class:`vservo_sim.vision.FeatureTracker`. With ``target_law`` (``t -> M(t)``,
        :func:`vservo_sim.sim.motion.target_motion_law`) the target moves: at the end of each period it is put at
        ``wMo0 M(t)``, ``wMo0`` its pose in the scene (the world must be built with ``moving_target``)."""
        if target_law is not None and not world.moving_target:
            raise ValueError("a moving target needs a world built with moving_target=True")
        self.world, self.features, self.dt = world, features, float(dt)
        self._target_law = target_law
        self._wMo0 = None if target_law is None else world.wMo
        self.rendered, self.supply_terms = bool(rendered), bool(supply_terms)
        p = Perturbations() if perturbations is None else perturbations
        self.belief = CameraBelief.of(p)
        self.noise_px, self.latency_frames, self.seed = float(p.noise_px), int(p.latency_frames), int(seed)
        if tracker_factory is None and self.rendered:
            from ..vision import FeatureTracker

            tracker_factory = FeatureTracker
        self._make_tracker = tracker_factory

    # -- Plant protocol ----------------------------------------------------------------------------------

    @property
    def wMc(self) -> np.ndarray:
        return self.world.wMc

    @property
    def wMo(self) -> np.ndarray:
        return self.world.wMo

    @property
    def cMo_true(self) -> np.ndarray:
        """The simulator's pose of the object in the camera frame (ground truth: metrics and recording only)."""
        return self.world.cMo_true

    @property
    def intrinsics(self):
        """The camera's :class:`vservo_sim.pinhole.intrinsics.Intrinsics` (for the recorder)."""
        return self.world.camera.intrinsics

    def link_poses(self) -> dict[str, np.ndarray]:
        """World poses of the robot's links and camera now (for the recording's 3D view)."""
        return self.world.link_poses()

    @property
    def believed_intrinsics(self):
        """The intrinsics the controller converts pixels with (the camera's, unless ``[perturbations]`` says)."""
        return self.belief.believed(self.world.camera.intrinsics)

    def _reset_tracking(self) -> None:
        """A fresh tracker (rendered mode), noise generator and latency buffer, empty timings and extraction
        records, frame 0."""
        self.tracker = self._make_tracker(self.features, self.believed_intrinsics) if self.rendered else None
        self._rng = np.random.default_rng(self.seed)
        self._delay = Delay(self.latency_frames)
        self._tracker_fresh = True
        self.timings: dict[str, list[float]] = {k: [] for k in TIMED_STAGES}
        self._s_meas: list[np.ndarray] = []
        self._s_true: list[np.ndarray] = []
        self._estimates: list[tuple[np.ndarray, np.ndarray]] = []  # (s, s_true): features estimated from others
        self._frame = 0

    def set_features(self, features, *, supply_terms: bool | None = None) -> None:
        """Track other features from now on (a new phase): a fresh tracker, initialised on the next image as on
        the first one (from the exact projection, as a user clicking the new features), and empty extraction
        records (so :meth:`extraction_summary` is per feature set). The robot, the frame count and the timings
        go on."""
        self.features = features
        if supply_terms is not None:
            self.supply_terms = bool(supply_terms)
        self.tracker = self._make_tracker(features, self.believed_intrinsics) if self.rendered else None
        self._tracker_fresh = True
        self._s_meas, self._s_true, self._estimates = [], [], []
        self._delay.clear()

    def observe(self, on_frame: Callable[[], None] | None = None) -> Observation:
        """The features now: measured in the rendered image (or exact), with the ground truth beside them;
        ``on_frame()`` between the render and the extraction (first, without an image)."""
        cMo = self.world.cMo_true
        try:
            s_true = self.features.project(cMo)
        except DegenerateGeometryError:
            s_true = None
        frame = self._frame
        self._frame += 1
        image = None
        if self.rendered:
            t0 = time.perf_counter()
            image = self.world.render()
            t1 = time.perf_counter()
            if on_frame is not None:
                on_frame()  # its time is neither the render's nor the extraction's
            t2 = time.perf_counter()
            if self._tracker_fresh:
                # as a user clicking the features on the first image: the start pose's exact projection is the
                # guess the tracker refines (within its init band) on the image
                self._tracker_fresh = False
                res = self.tracker.init(image, cMo=cMo, seen=None if self.belief.exact else self._perceive)
            else:
                res = self.tracker.update(image)
            self.timings["render"].append(t1 - t0)
            self.timings["extract"].append(time.perf_counter() - t2)
            s, msg = (res.s if res.ok else None), res.message
        else:
            if on_frame is not None:
                on_frame()
            s, msg = s_true, "" if s_true is not None else f"frame {frame}: the exact projection degenerates"
            if s is not None and not self.belief.exact:
                s = self.belief.perceive_features(self.features, cMo, s_true, self.world.camera.intrinsics)
        if s is None:
            msg = msg or f"frame {frame}: feature lost"
            logging.getLogger(type(self).__module__).warning(self._lost_log, msg)
            return Observation(None, cMo, status="lost", message=msg, s_true=s_true, image=image)
        s = np.asarray(s, dtype=float)
        if self.rendered and s_true is not None:
            # the extraction error is that of what the image measured (a selection's full base), against the
            # exact projection read through the same intrinsics (a calibration error is not the extractor's)
            self._s_meas.append(res.s_measured)
            self._s_true.append(np.concatenate([
                self._perceive(m, s_true[sl] if m is f else m.project(cMo))  # a feature the image measures itself
                for m, f, sl in zip(self.tracker.measured, self.features.features, self.features.slices)
            ]))  # fmt: skip
            if any(f.estimated for f in self.features.features):
                self._estimates.append((s, s_true))
        terms = self.features.terms(cMo) if self.supply_terms else None
        if self.noise_px > 0:
            sigma = self.noise_px / self.world.camera.intrinsics.fx
            s = s + noise_sigma(self.features, s, sigma) * self._rng.standard_normal(s.size)
        s, terms = self._delay.push(s, terms)
        return Observation(
            s,
            cMo,
            terms=terms,
            terms_source="ground_truth" if terms is not None else "none",
            s_true=s_true,
            image=image,
        )

    def _perceive(self, feature, s: np.ndarray) -> np.ndarray:
        """True values ``s`` of ``feature`` as the controller's intrinsics read them."""
        return self.belief.perceive(feature, s, self.world.camera.intrinsics)

    def _drive(self, robot, T_S: np.ndarray, inputs: str):
        """``robot.velocity(q, T_S, dt)`` held for one period (``world.step(cmd.<inputs>, dt)``); the command.

        The control and physics durations go to ``timings``; a stop (status not ok) is logged.
        """
        t0 = time.perf_counter()
        cmd = robot.velocity(self.world.q, T_S, self.dt)
        t1 = time.perf_counter()
        self.world.step(getattr(cmd, inputs), self.dt)
        if self._target_law is not None:
            self.world.place_target(self._wMo0 @ self._target_law(self.world.time))
        t2 = time.perf_counter()
        self.timings["control"].append(t1 - t0)
        self.timings["physics"].append(t2 - t1)
        if cmd.status != "ok":
            logging.getLogger(type(self).__module__).warning(
                "%s stopped: %s: %s", self._robot_name, cmd.status, cmd.message
            )
        return cmd

    # -- reporting ---------------------------------------------------------------------------------------

    def extraction_summary(self) -> dict[str, Any]:
        """Median and max over the run of each parameter's extraction error, per feature type (px, deg,
        relative): :func:`vservo_sim.vision.extraction_error` of the measured vs. exact features the image
        measures (the tracker's ``measured``: a selection's base, a reduced sphere's full moments; rendered
        mode only)."""
        if not self._s_meas:
            return {}
        from ..vision import extraction_error

        out = extraction_error(
            self.tracker.measured, np.array(self._s_meas), np.array(self._s_true), self.believed_intrinsics
        )
        out.update(self.estimate_summary())
        return out

    def estimate_summary(self) -> dict[str, Any]:
        """The error against the ground truth of each feature estimated from the image (a pose: labelled
        ``"<kind> (estimate)"``), per component: median and max of ``|s - s_true|`` over the run, angles in
        degrees, the others in the feature's own units (m for a translation)."""
        if not self._estimates:
            return {}
        s = np.array([a for a, _ in self._estimates])
        s_true = np.array([b for _, b in self._estimates])
        out: dict[str, Any] = {}
        for k, (f, sl) in enumerate(zip(self.features.features, self.features.slices)):
            if not f.estimated:
                continue
            err = np.abs(s[:, sl] - s_true[:, sl])
            entry = {}
            for j, (label, angle) in enumerate(zip(f.labels, f.angles)):
                v = np.degrees(err[:, j]) if angle else err[:, j]
                entry[f"{label}_deg" if angle else label] = {
                    "median": float(np.median(v)), "max": float(np.max(v)), "unit": "deg" if angle else "s"
                }
            out[f"{f.kind}{k} (estimate)"] = entry
        return out

    def _mean_seconds(self) -> dict[str, float]:
        """Mean duration of each timed stage over the run (0 for a stage never run)."""
        return {k: float(np.mean(v)) if v else 0.0 for k, v in self.timings.items()}

    def close(self) -> None:
        self.world.close()
