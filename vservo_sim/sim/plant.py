"""What the control loop needs from a simulated system (the ideal camera, the UR5, the cart).

The loop (``vservo_sim.loop.runner``) drives any :class:`Plant`: each control period it calls ``observe()``
(features measured now), computes ``T_S`` and calls ``apply(T_S)`` (advance one period). Everything else the
loop and the ``run`` command use is declared here too, so that nothing probes a plant with ``hasattr``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np

from ..pinhole.intrinsics import Intrinsics

__all__ = ["Observation", "StepInfo", "Plant", "JointPlant"]


@dataclass
class Observation:
    """What the camera gives at one control instant.

    Attributes:
        s: the measured features (stacked like the scenario's FeatureSet), or ``None`` when ``status`` is
            ``"lost"``.
        status: ``"ok"`` or ``"lost"``.
        message: why it was lost (names the feature and the frame), empty when ok.
        terms: 3D terms for the *current* interaction matrix, one dict per feature (see ``Feature.terms``), or
            ``None`` if the plant cannot supply them; ``terms_source`` is then ``"ground_truth"`` (simulator
            poses, labelled as such) or ``"none"``.
        cMo_true: the simulator's true pose of the target in the camera frame (ground truth: for metrics and
            recording only, never for control outside the ideal mode).
        s_true: the exact projection at the same instant (ground truth), for extraction error.
        image: the rendered RGB image (H, W, 3) uint8, if any: a new array at each observation, which the plant
            never writes to again (the runner hands it to the recorder without a copy).
        weights: one weight per component of ``s`` in [0, 1], where the scenario weights its features in and out
            of the task by how far inside the image they are (``task.visibility_band_px``, §3.2.5); else None.
    """

    s: np.ndarray | None
    cMo_true: np.ndarray
    status: Literal["ok", "lost"] = "ok"
    message: str = ""
    terms: list[dict[str, Any]] | None = None
    terms_source: Literal["ground_truth", "none"] = "none"
    s_true: np.ndarray | None = None
    image: np.ndarray | None = None
    weights: np.ndarray | None = None


@dataclass
class StepInfo:
    """What happened when a twist was applied.

    Attributes:
        T_S_applied: the camera twist actually produced (after robot limits), 6-vector.
        wMc: the camera pose in the world after the period.
        q: joint positions after the period (robots only).
        qdot: joint velocities commanded (robots only).
        cond: condition number of the camera Jacobian (robots only).
        limited: True when a velocity limit scaled the command (recorded, never silent).
        status: ``"ok"`` or a stop reason such as ``"joint_limit"`` or ``"singular"``.
        message: human-readable reason when status is not ok.
        scalars: per-period figures of the robot (e.g. ``wheel_slip_m_s``), plotted by the recording as
            ``plots/extra/<name>``.
    """

    T_S_applied: np.ndarray
    wMc: np.ndarray
    q: np.ndarray | None = None
    qdot: np.ndarray | None = None
    cond: float | None = None
    limited: bool = False
    status: str = "ok"
    message: str = ""
    scalars: dict[str, float] = field(default_factory=dict)


class Plant(Protocol):
    """A camera-carrying system advanced one control period at a time."""

    #: The control period (s).
    dt: float
    #: The robot's name as scenarios give it (``"ideal"``, ``"ur5"``, ``"cart"``).
    robot: str

    def reset(self) -> None:
        """Go back to the scenario's initial state (deterministic for a given seed)."""

    def observe(self, on_frame: Callable[[], None] | None = None) -> Observation:
        """Measure the features now; ``on_frame()``, if given, is called once the frame is taken and before
        the features are extracted from it (the runner hands its recorder's batch over then, when the
        extraction leaves a core idle; a plant without an image calls it first)."""

    def apply(self, T_S: np.ndarray) -> StepInfo:
        """Command the camera twist ``T_S`` (camera frame, (v, omega)) for one control period."""

    @property
    def wMc(self) -> np.ndarray:
        """Camera pose in the world (vision frame)."""

    @property
    def wMo(self) -> np.ndarray:
        """Target (object frame) pose in the world."""

    @property
    def cMo_true(self) -> np.ndarray:
        """The true pose of the target in the camera frame now (ground truth: metrics only)."""

    @property
    def intrinsics(self) -> Intrinsics | None:
        """The camera's intrinsics, or None when the plant has no image (the ideal camera without [camera])."""

    @property
    def believed_intrinsics(self) -> Intrinsics | None:
        """The intrinsics the controller reads the image with: the camera's, unless ``[perturbations]`` gives a
        focal-length or principal-point error; None without a camera. The features ``s`` are in these."""

    def link_poses(self) -> dict[str, np.ndarray]:
        """World poses of the robot's links now (for the recording's 3D view); empty without a robot."""

    def summary(self) -> dict[str, Any]:
        """What the plant adds to the run summary's ``plant`` entry (JSON-ready)."""

    def close(self) -> None:
        """Release the simulator (renderer, model); safe to call twice."""

    def set_features(self, features, *, supply_terms: bool | None = None) -> None:
        """Observe other features from the next observation on (a new phase); the robot and time go on."""


@runtime_checkable
class JointPlant(Plant, Protocol):
    """A plant whose arm can also be moved in joint space (a joint-space phase)."""

    @property
    def q(self) -> np.ndarray:
        """The arm's joint values (encoders, rad)."""

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The arm's joint limits ``(lower, upper)`` (rad)."""

    def apply_joint_velocity(self, qdot_arm: np.ndarray) -> StepInfo:
        """Turn the arm's joints at ``qdot_arm`` (rad/s) for one period, the base (if any) still."""
