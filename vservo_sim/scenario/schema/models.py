"""The scenario file's tables (docs/scenarios.md): typed models that refuse unknown keys, down from
:class:`ScenarioFile`; and :data:`ROBOT_TABLE`, the robots a scenario may name, from which the ``robot`` key, each
robot's own table and the plants are derived."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal, Union

from pydantic import ConfigDict, Field, create_model, field_validator, model_validator
from pydantic_core import PydanticCustomError

from ...control.filters import abg_gains_problem
from ...geometry import DOF_NAMES
from ...values import (
    Direction,
    Flag,
    NonNegative,
    Positive,
    Section,
    Vec3,
    Vec6,
    _Axis,
    _integer,
    _number,
    _show,
    _vector,
)
from .targets import Target

#: The largest ``task.stop.max_iterations`` (and ``--max-iter``): the trace of a run is held in memory, about
#: 300 bytes a row for twelve features, so a million rows stay near 300 MB.
MAX_ITERATIONS = 1_000_000

# -- poses, the task --------------------------------------------------------------------------------------------


class Pose(Section):
    """A pose ``aMb`` as a translation and a theta-u rotation in degrees."""

    t: Vec3 = Field(description="translation (m)")
    thetau_deg: Vec3 = Field(default=[0.0, 0.0, 0.0], description="rotation as theta-u (degrees)")


class Start(Section):
    cMo: Pose = Field(description="the object's pose in the camera frame at the start")


class Desired(Section):
    """Exactly one of ``cMo`` (s_d = its projection) or ``s`` (s_d given; 3D terms at ``terms_cMo``)."""

    cMo: Pose | None = Field(default=None, description="the desired pose: s_d is its projection, L_d is L there")
    s: _vector(None) | None = Field(default=None, description="s_d itself, stacked like the features")
    terms_cMo: Pose | None = Field(
        default=None, description="with s: the pose whose 3D terms (depths, planes) L at s_d takes (default: start)"
    )

    @model_validator(mode="after")
    def _one_of(self) -> Desired:
        if (self.cMo is None) == (self.s is None):
            raise PydanticCustomError("vs_desired", "expected exactly one of {cMo = {...}} or {s = [...]}")
        if self.terms_cMo is not None and self.s is None:
            raise PydanticCustomError("vs_desired", "terms_cMo goes with s = [...], not with cMo")
        return self


class Stop(Section):
    """When a run stops: ``||s - s_d||^2 < error_sq_below`` (unless ``at_convergence`` is false), after
    ``max_iterations``, or when ``||s - s_d||`` exceeds ``diverge_above`` (status diverged)."""

    error_sq_below: NonNegative = Field(default=1e-9, description="convergence threshold on ||s - s_d||^2")
    max_iterations: _integer(1, MAX_ITERATIONS) = Field(default=2000, description="the most twists sent")
    at_convergence: Flag = Field(default=True, description="stop at convergence (false: run to max_iterations)")
    diverge_above: Positive = Field(default=1e3, description="||s - s_d|| above this ends the run diverged")


class PoseTolerance(Section):
    """How far outside the task's free motions (ker L at s_d) the final pose may be and still count as the
    desired one (``reached_desired_pose``; vservo_sim/linkage/pose_error.py)."""

    translation_m: NonNegative = Field(default=1e-2, description="of the pose error outside ker L (m)")
    rotation_deg: NonNegative = Field(default=0.5, description="of the pose error outside ker L (degrees)")


class TrajectorySecondary(Section):
    type: Literal["trajectory"]
    velocity: Vec6 = Field(description="V along the six camera axes (m/s, rad/s), Eqs. 52-53")
    beta: Literal["auto"] | _vector(6, "non-negative numbers", nonneg=True) = Field(
        default="auto", description='six weights, or "auto" (beta_i = 1 / (I - W+W)_ii where V_i != 0, Eq. 54)'
    )


class ScrewSecondary(Section):
    type: Literal["screw"]
    screw: Vec6 = Field(description="the screw (v, omega) to follow once e1 = 0")
    at: Vec3 = Field(default=[0.0, 0.0, 0.0], description="the point where the screw is given (camera frame, m)")
    speed: _number("a number", -1e3, 1e3) = Field(default=1.0, description="the speed along the screw")
    ramp: _number("a duration in [0, 100] s", 0.0, 100.0) = Field(
        default=0.0, description="the speed grows from 0 over this many seconds (a soft start)"
    )


class KernelSecondary(Section):
    type: Literal["kernel"]
    index: _integer(0, 5) = Field(default=0, description="a column of the orthonormal basis of Ker L at s_d")
    speed: _number("a number", -1e3, 1e3) = Field(default=1.0, description="the speed along it")
    ramp: _number("a duration in [0, 100] s", 0.0, 100.0) = Field(
        default=0.0, description="the speed grows from 0 over this many seconds (a soft start)"
    )
    sense: Direction | None = Field(
        default=None,
        description="orient the kernel screw so that its rotation axis (or, for a translation, its velocity) "
        "points along this object-frame direction",
    )


Secondary = Annotated[
    Union[TrajectorySecondary, ScrewSecondary, KernelSecondary],  # noqa: UP007
    Field(discriminator="type"),
]


class Limits(Section):
    mode: Literal["scale", "clip"] = Field(default="scale", description="scale the whole twist, or clip each part")
    max: _vector(6, "positive numbers", positive=True) = Field(description="|T_S_i| bound (m/s, rad/s)")


class Feedforward(Section):
    filter: Literal["none", "raw", "abg", "kalman"] = Field(description="the estimator of the target's ds/dt")
    alpha: _number("a number in [0, 1]", 0.0, 1.0) = Field(default=0.5, description="abg gain alpha")
    beta: _number("a number in [0, 2]", 0.0, 2.0) = Field(default=0.2, description="abg gain beta")
    gamma: _number("a number in [0, 2]", 0.0, 2.0) = Field(default=0.02, description="abg gain gamma")
    process_noise: Positive = Field(default=1.0, description="kalman: white-acceleration intensity")
    measurement_noise: Positive = Field(default=1e-6, description="kalman: variance of the measured displacement")

    @model_validator(mode="after")
    def _stable_gains(self) -> Feedforward:
        problem = abg_gains_problem(self.alpha, self.beta, self.gamma) if self.filter == "abg" else None
        if problem is not None:
            raise PydanticCustomError("vs_gains", "abg gains: {problem}", {"problem": problem})
        return self


Dof = Literal.__getitem__(DOF_NAMES)


class Task(Section):
    desired: Desired | None = Field(default=None, description="the desired value s_d (a scenario without phases)")
    lam: _number("a positive number (at most 1000)", 0.0, 1e3, lo_open=True) = Field(
        default=1.0, alias="lambda", description="gain of Eq. 44 (1/s)"
    )
    interaction: Literal["desired", "current", "mean"] = Field(
        default="desired", description="which L the control law uses: at s_d, at s, or their mean"
    )
    dt: _number("a period in (0, 10] s", 0.0, 10.0, lo_open=True) = Field(
        default=0.04, description="control period (s)"
    )
    stop: Stop = Field(default_factory=Stop, description="when the run stops")
    pose_tolerance: PoseTolerance = Field(
        default_factory=PoseTolerance, description="the verdict's bound on the final pose error outside ker L(s_d)"
    )
    fixed: Annotated[list[Dof], Field(max_length=5)] = Field(
        default_factory=list, description="camera DOFs that may not move (at most five)"
    )
    secondary: Secondary | None = Field(default=None, description="secondary task (Eq. 42)")
    limits: Limits | None = Field(default=None, description="velocity limits; every hit is counted")
    feedforward: Feedforward | None = Field(default=None, description="target-motion estimation (Eq. 47)")
    terms: Literal["ground_truth", "estimated"] = Field(
        default="ground_truth",
        description="where a current or mean L takes its 3D terms (depths; a cylinder's limb plane): the "
        "simulator, or estimated on-line from the measured s and the applied twist (Eq. 43)",
    )
    terms_guess: _number("a factor in [0.1, 10]", 0.1, 10.0) = Field(
        default=1.5,
        description="estimated terms: the initial guess, the true terms at the start with every distance times "
        "this factor (1.5: 50 % too far; the scaled scene has the same image)",
    )
    visibility_band_px: _number("a band in (0, 1000] px", 0.0, 1e3, lo_open=True) | None = Field(
        default=None,
        description="weight each feature in and out of the task over this band along the image border (3.2.5; "
        "ideal camera, [camera] needed)",
    )

    @model_validator(mode="after")
    def _terms_need_current_l(self) -> Task:
        if self.terms == "estimated" and self.interaction == "desired":
            raise PydanticCustomError(
                "vs_terms", "terms: 'estimated' 3D terms are for interaction = 'current' or 'mean' (L at s_d has none)"
            )
        return self

    @field_validator("fixed")
    @classmethod
    def _unique_fixed(cls, fixed: list[str]) -> list[str]:
        if len(set(fixed)) != len(fixed):
            raise PydanticCustomError("vs_fixed", "names a DOF twice: {got}", {"got": _show(fixed)})
        return fixed


# -- the world around the task ----------------------------------------------------------------------------------


# Every law moves the object frame from its pose at t = 0 (``wMo0``, the identity on the ideal camera, the
# target body's pose in a rendered scene): wMo(t) = wMo0 M(t), the twists and axes given in that start frame
# (vservo_sim.sim.motion).


class ConstantMotion(Section):
    law: Literal["constant"] = Field(description="the object frame moves at a constant twist")
    velocity: Vec6 = Field(description="its twist (m/s, rad/s) in its start frame: M(t) = exp(velocity t)")


class SinusoidMotion(Section):
    law: Literal["sinusoid"] = Field(description="the object frame oscillates about its start")
    amplitude: Vec6 = Field(description="M(t) = exp(amplitude sin(2 pi f t)) (m, rad; in its start frame)")
    frequency: _number("a frequency in (0, 1000] Hz", 0.0, 1e3, lo_open=True) = Field(description="f (Hz)")


class CircleMotion(Section):
    law: Literal["circle"] = Field(description="the object frame's origin runs round a circle, its axes kept")
    radius: _number("a radius in (0, 100] m", 0.0, 100.0, lo_open=True) = Field(description="the circle's radius (m)")
    frequency: _number("a frequency in (0, 1000] Hz", 0.0, 1e3, lo_open=True) = Field(
        description="turns per second (Hz); the origin starts on the circle and runs counter-clockwise about axis"
    )
    axis: Direction = Field(
        default=[0.0, 0.0, 1.0], description="the normal of the circle's plane, in the start frame"
    )


TargetMotion = Annotated[
    Union[ConstantMotion, SinusoidMotion, CircleMotion], Field(discriminator="law")  # noqa: UP007
]


class CameraSection(Section):
    """The image: the robot plants render it; the ideal camera checks the field of view against it."""

    width: _integer(1, 8192) | None = Field(default=None, description="image width (pixels)")
    height: _integer(1, 8192) | None = Field(default=None, description="image height (pixels)")
    fovy_deg: _number("a number in (0, 180)", 0.0, 179.999, lo_open=True) | None = Field(
        default=None, description="vertical field of view (degrees)"
    )
    check_fov: Flag = Field(default=True, description="ideal camera: a feature leaving the image is lost")

    @property
    def complete(self) -> bool:
        return self.width is not None and self.height is not None and self.fovy_deg is not None


class Perturbations(Section):
    """What the controller gets wrong, on every plant (docs/robustness.md); seeded by the scenario's seed."""

    noise_px: _number("a noise in [0, 100] pixels", 0.0, 100.0) = Field(
        default=0.0,
        description="Gaussian noise, sigma (pixels), on the features (rendered plants: added to the measured "
        "features, a noisier extractor, not noisier pixels)",
    )
    focal_scale: _number("a scale in [0.1, 10]", 0.1, 10.0) = Field(
        default=1.0, description="the controller believes the focal length is focal_scale * f"
    )
    principal_point_px: _vector(2, "numbers (pixels)") = Field(
        default=[0.0, 0.0], description="[du, dv]: the controller believes the principal point is (cx + du, cy + dv)"
    )
    latency_frames: _integer(0, 1000) = Field(default=0, description="features observed k periods late")

    @property
    def intrinsics_error(self) -> bool:
        """The controller's intrinsics differ from the camera's."""
        return self.focal_scale != 1.0 or any(x != 0.0 for x in self.principal_point_px)


class ArmSection(Section):
    """``[arm]``, read by the arm plant (``robot = "arm"``, or ``"ur5"``: docs/robots.md)."""

    scene: Annotated[str, Field(min_length=1)] | None = Field(
        default=None,
        description="a scene in models/scenes/, or a path (.xml) from the scenario file's folder (default: from "
        "the first target's type)",
    )
    q0: _vector(None) | None = Field(
        default=None, description="the joint angles (rad), one per joint of the arm; default: IK of [start] cMo"
    )
    physics_dt: _number("a step in (0, 0.1] s", 0.0, 0.1, lo_open=True) | None = Field(
        default=None, description="physics step (s); default: the scene's timestep"
    )
    joint_margin: _number("a margin in [0, 1] rad", 0.0, 1.0) | None = Field(
        default=None, description="the run stops this close to a joint limit (rad)"
    )
    model: Annotated[str, Field(min_length=1)] | None = Field(
        default=None,
        description="the arm: a name of example-robot-data (vservo-sim list), or a .urdf or MJCF .xml file from "
        'the scenario file\'s folder (default: the shipped UR5; robot = "arm" needs one)',
    )
    camera_link: Annotated[str, Field(min_length=1)] | None = Field(
        default=None, description="the link carrying the camera (default: the named arm's, or the chain's last link)"
    )
    camera_mount: Pose | None = Field(
        default=None,
        description="the camera's (vision frame: z forward, y down) pose in camera_link's frame (default: the "
        "named arm's, or the link's frame)",
    )
    base: Pose | None = Field(default=None, description="the arm base's pose in the scene (default: its origin)")
    cond_stop: _number("a condition number in [10, 1e12]", 10.0, 1e12) | None = Field(
        default=None,
        description="the run stops (status singular) when cond(J) of the camera Jacobian passes this; default 1e3",
    )
    joint_limit_gain: _number("a gain in [0, 10] 1/s", 0.0, 10.0) | None = Field(
        default=None,
        description="arms of more than 6 joints: weight of the null-space task keeping the joints from their "
        "limits (0: off); default 0.5",
    )
    manipulability_gain: _number("a gain in [0, 10] rad/s", 0.0, 10.0) | None = Field(
        default=None,
        description="arms of more than 6 joints: weight of the null-space term away from singular "
        "configurations, the gradient of log manipulability (0: off); default 1",
    )


class CartSection(Section):
    """``[cart]``, read by the cart plant (``robot = "cart"``)."""

    base: Literal["wheels", "kinematic"] = Field(
        default="wheels", description="on its wheels (physics, slip), or kinematic (an ideal nonholonomic base)"
    )
    scene: Annotated[str, Field(min_length=1)] = Field(
        default="cart_room", description="a scene in models/scenes/, or a path (.xml) from the scenario file's folder"
    )
    q0: _vector(6) | None = Field(default=None, description="[x, y, phi, q1, q2, q3]; default: the paper's arm")
    arm: Literal["driven", "locked"] = Field(
        default="driven",
        description="locked: the arm held at q0, the camera fixed on the base, moved by (v, omega) alone (5.3)",
    )
    features: Literal["rendered", "exact"] = Field(
        default="rendered", description="features from the rendered image, or exact (ground truth)"
    )
    physics_dt: _number("a step in (0, 0.1] s", 0.0, 0.1, lo_open=True) | None = Field(
        default=None, description="physics step (s)"
    )
    joint_margin: _number("a margin in [0, 1] rad", 0.0, 1.0) | None = Field(
        default=None, description="the run stops this close to a joint limit (rad)"
    )
    start_tol: _number("a tolerance in (0, 1]", 0.0, 1.0, lo_open=True) = Field(
        default=1e-4, description="how far [start] cMo may be from the pose q0 gives"
    )
    wheel_friction: _number("a friction coefficient in (0, 10]", 0.0, 10.0, lo_open=True) | None = Field(
        default=None, description="wheels only: the tyres' sliding friction (default: the model's)"
    )
    slip_stop: Positive = Field(default=0.05, description="a wheel slipping faster than this (m/s) stops the run")

    @model_validator(mode="after")
    def _wheels_only(self) -> CartSection:
        if self.wheel_friction is not None and self.base != "wheels":
            raise PydanticCustomError(
                "vs_wheels", "wheel_friction: only a cart on wheels has wheels (base = {base})",
                {"base": _show(self.base)},
            )
        return self


@dataclass(frozen=True)
class Robot:
    """A robot a scenario may name: its plant, and the table of the scenario file that only it reads."""

    #: The ``robot = "..."`` of scenario files.
    name: str
    #: ``"module:function"`` building its plant from a scenario, imported when a scenario asks for the robot.
    plant: str
    #: Its table's key (``[arm]``) and model, or None: the plant reads it as ``sc.section(key)``.
    section: str | None = None
    model: type[Section] | None = None


#: Every robot, in the order messages list them: the one table that the ``robot`` key, the robots' tables of
#: :class:`ScenarioFile` and ``vservo_sim.scenario.plants.PLANT_FACTORIES`` are derived from.
ROBOT_TABLE: tuple[Robot, ...] = (
    Robot("ideal", "vservo_sim.sim.ideal:ideal_plant"),
    Robot("ur5", "vservo_sim.sim.arm_plant:arm_plant", "arm", ArmSection),
    Robot("arm", "vservo_sim.sim.arm_plant:arm_plant", "arm", ArmSection),
    Robot("cart", "vservo_sim.sim.cart:cart_plant", "cart", CartSection),
)
#: The robots a scenario may name.
ROBOTS: tuple[str, ...] = tuple(r.name for r in ROBOT_TABLE)
RobotName = Literal.__getitem__(ROBOTS)
#: A robot's table -> the robots that read it.
_ROBOT_SECTIONS: dict[str, tuple[str, ...]] = {
    r.section: tuple(o.name for o in ROBOT_TABLE if o.section == r.section) for r in ROBOT_TABLE if r.section
}


# -- phases ----------------------------------------------------------------------------------------------------


class WallMetrics(_Axis):
    """A wall: a line of it along the floor (``point``, ``direction``: travel is measured along it), its normal."""

    type: Literal["wall"]
    normal: Direction = Field(description="the wall's normal, into the room")


class EdgeMetrics(_Axis):
    """An edge (a line): the camera's distance to it and its bearing around it."""

    type: Literal["edge"]


PhaseMetrics = Annotated[Union[WallMetrics, EdgeMetrics], Field(discriminator="type")]  # noqa: UP007


class PhaseStop(Section):
    """When a visual phase ends: after ``duration`` seconds, after ``max_iterations`` periods, or at convergence
    (``||s - s_d||^2 < error_sq_below``); ``||s - s_d|| >= diverge_above`` ends the run diverged."""

    duration: _number("a duration in (0, 36000] s", 0.0, 36000.0, lo_open=True) | None = Field(
        default=None, description="the phase's length (s)"
    )
    max_iterations: _integer(1, MAX_ITERATIONS) | None = Field(default=None, description="the most periods")
    error_sq_below: NonNegative | None = Field(default=None, description="end the phase when ||s - s_d||^2 is below")
    diverge_above: Positive = Field(default=1e3, description="||s - s_d|| above this ends the run diverged")

    @model_validator(mode="after")
    def _bounded(self) -> PhaseStop:
        if self.duration is None and self.max_iterations is None:
            raise PydanticCustomError("vs_stop", "a phase needs duration or max_iterations (or both)")
        return self


class VisualPhase(Section):
    """A visual task: its own targets, desired value, secondary task and stop rule; gains from [task]."""

    name: Annotated[str, Field(min_length=1, max_length=64)] = Field(description="the phase's name")
    type: Literal["visual"]
    targets: Annotated[list[Target], Field(min_length=1)] = Field(description="the phase's primitives")
    desired: Literal["start"] | Desired = Field(
        default="start",
        description='"start": s_d is the phase\'s first image and L its interaction matrix at the simulator\'s '
        "pose then (ground truth, labelled); or {cMo = ...} / {s = [...]}",
    )
    lam: _number("a positive number (at most 1000)", 0.0, 1e3, lo_open=True) | None = Field(
        default=None, alias="lambda", description="gain (1/s); default: task.lambda"
    )
    interaction: Literal["desired", "current", "mean"] | None = Field(default=None, description="default: task's")
    fixed: Annotated[list[Dof], Field(max_length=5)] | None = Field(default=None, description="default: task.fixed")
    secondary: Secondary | None = Field(default=None, description="the phase's secondary task")
    limits: Limits | None = Field(default=None, description="the phase's velocity limits")
    stop: PhaseStop = Field(description="when the phase ends")
    metrics: PhaseMetrics | None = Field(default=None, description="ground-truth figures of the camera's path")


class JointsPhase(Section):
    """A joint-space move of the robot's arm, the base still, to ``target`` at a bounded speed."""

    name: Annotated[str, Field(min_length=1, max_length=64)] = Field(description="the phase's name")
    type: Literal["joints"]
    target: _vector(None) = Field(description="the arm's joint values at the end (rad)")
    relative: Annotated[list[Flag], Field(min_length=1)] | None = Field(
        default=None, description="per joint: the target is added to where the joint is at the phase's start"
    )
    max_speed: _number("a speed in (0, 10] rad/s", 0.0, 10.0, lo_open=True) = Field(
        default=1.0, description="the fastest joint's rate (rad/s); all joints arrive together"
    )
    tolerance: _number("a tolerance in (0, 0.1] rad", 0.0, 0.1, lo_open=True) = Field(
        default=2e-3, description="arrived when every joint is this close (rad)"
    )
    max_duration: _number("a duration in (0, 3600] s", 0.0, 3600.0, lo_open=True) = Field(
        default=10.0, description="the move ends with status timeout after this long (s)"
    )

    @model_validator(mode="after")
    def _same_length(self) -> JointsPhase:
        if self.relative is not None and len(self.relative) != len(self.target):
            raise PydanticCustomError(
                "vs_relative", "relative: one flag per joint of target ({n}), got {m}",
                {"n": len(self.target), "m": len(self.relative)},
            )
        return self


Phase = Annotated[Union[VisualPhase, JointsPhase], Field(discriminator="type")]  # noqa: UP007


class _ScenarioHead(Section):
    """The tables of a scenario file before the robots' own (:class:`ScenarioFile` adds them)."""

    description: str = Field(default="", description="one line for `vservo-sim list`")
    robot: RobotName = Field(default="ideal", description="the plant the task runs on")
    seed: _integer(0, 2**63 - 1) = Field(default=0, description="seeds every perturbation")
    targets: Annotated[list[Target], Field(min_length=1)] | None = Field(
        default=None, description="primitives, in the object frame (a scenario without phases)"
    )
    start: Start = Field(description="where the camera starts")
    task: Task = Field(description="the task function and its control law (§4)")
    target_motion: TargetMotion | None = Field(
        default=None, description="the object frame moves (the ideal camera and the arm's scenes)"
    )
    camera: CameraSection | None = Field(default=None, description="the image")
    perturbations: Perturbations = Field(
        default_factory=Perturbations, description="noise, intrinsics errors, latency (every plant, seeded)"
    )


#: Each robot's table, after the common ones: ``[arm]``, read by robot = "ur5", ...
_RobotSections = create_model(
    "_RobotSections",
    __base__=_ScenarioHead,
    **{
        section: (
            next(r.model for r in ROBOT_TABLE if r.section == section) | None,
            Field(default=None, description="read by robot = " + " or ".join(f'"{n}"' for n in robots)),
        )
        for section, robots in _ROBOT_SECTIONS.items()
    },
)


class ScenarioFile(_RobotSections):
    """A scenario file (docs/scenarios.md)."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, title="vservo-sim scenario", json_schema_extra={"$id": "vservo-sim-scenario"}
    )

    phases: Annotated[list[Phase], Field(min_length=1, max_length=100)] | None = Field(
        default=None, description="tasks run in sequence (then targets and task.desired belong to each phase)"
    )

    @model_validator(mode="after")
    def _targets_or_phases(self) -> ScenarioFile:
        if self.phases is None:
            for key, value in (("targets", self.targets), ("task.desired", self.task.desired)):
                if value is None:
                    raise PydanticCustomError("vs_missing", "{key}: missing", {"key": key})
            return self
        for key, value in (("targets", self.targets), ("task.desired", self.task.desired)):
            if value is not None:
                raise PydanticCustomError(
                    "vs_phases", "{key}: with [[phases]], each visual phase has its own (remove {key})", {"key": key}
                )
        names = [p.name for p in self.phases]
        if len(set(names)) != len(names):
            raise PydanticCustomError("vs_phases", "phases: two phases share a name: {names}", {"names": _show(names)})
        if not any(p.type == "visual" for p in self.phases):
            raise PydanticCustomError("vs_phases", "phases: no visual phase (a phase with features)")
        if self.task.terms == "estimated":
            raise PydanticCustomError("vs_terms", "task.terms: 'estimated' is not supported with [[phases]]")
        return self

    @model_validator(mode="after")
    def _sections_are_read(self) -> ScenarioFile:
        for name, robots in _ROBOT_SECTIONS.items():  # robot = "ideal" may keep a robot's section (as --ideal)
            if getattr(self, name) is not None and self.robot not in (*robots, "ideal"):
                raise PydanticCustomError(
                    "vs_unread",
                    "[{name}] is read only by robot = {robot}, and this scenario has robot = {mine}",
                    {"name": name, "robot": " or ".join(_show(r) for r in robots), "mine": _show(self.robot)},
                )
        if self.task.terms == "estimated" and self.target_motion is not None:
            raise PydanticCustomError(
                "vs_terms", "task.terms: 'estimated' assumes a static target (s_dot = L T_S); remove [target_motion]"
            )
        if self.task.terms == "estimated" and self.perturbations.latency_frames > 0:
            raise PydanticCustomError(
                "vs_terms",
                "task.terms: 'estimated' pairs each image with the twist of its own period; with "
                "perturbations.latency_frames > 0 the image is older and the estimate biased: refused",
            )
        p = self.perturbations
        if (p.noise_px > 0 or p.intrinsics_error) and not (self.camera is not None and self.camera.complete):
            raise PydanticCustomError(
                "vs_camera", "perturbations: image noise and intrinsics errors need a [camera] with width, height, "
                "fovy_deg"
            )
        return self
