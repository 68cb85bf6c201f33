"""The scenario file's schema: every table and key, declared once, in typed models that refuse unknown keys.

A scenario file (docs/scenarios.md) is validated against :class:`ScenarioFile` before anything is built:
pydantic v2 with ``extra="forbid"`` at every depth, finite numbers in stated ranges, and discriminated unions on
``type`` / ``law``. :func:`error_text` turns a validation error into one line that names the key path and, for an
unknown key, the closest valid one: ``task.lamda: unknown key (did you mean task.lambda?)``.

The robot plants read their sections (``[arm]``, ``[cart]``, ``[camera]``) from these validated objects.
``vservo-sim schema`` prints :func:`json_schema`, for editors that complete and check TOML as it is typed.
"""

from __future__ import annotations

import difflib
import json
import math
import types
import typing
from collections.abc import Sequence
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_core import PydanticCustomError

from ..geometry import DOF_NAMES

__all__ = [
    "MAX_ITERATIONS",
    "ROBOTS",
    "ScenarioFile",
    "ArmSection",
    "CartSection",
    "CameraSection",
    "error_text",
    "json_schema",
    "key_paths",
    "markdown_keys",
]

#: The largest ``task.stop.max_iterations`` (and ``--max-iter``): the trace of a run is held in memory, about
#: 300 bytes a row for twelve features, so a million rows stay near 300 MB.
MAX_ITERATIONS = 1_000_000
#: The robots a scenario may name (``vservo_sim.scenario.plants`` builds each); the sections each one reads.
ROBOTS = ("ideal", "ur5", "cart")
_ROBOT_SECTIONS = {"arm": "ur5", "cart": "cart"}


def _show(value: Any) -> str:
    try:
        return json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        return repr(value)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _number(kind: str, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False):
    """A finite float within [lo, hi] (``lo_open``: lo excluded); the error says ``expected <kind>, got <v>``."""

    def check(v: Any) -> float:
        ok = _is_number(v) and math.isfinite(v)
        if ok and lo is not None:
            ok = v > lo if lo_open else v >= lo
        if ok and hi is not None:
            ok = v <= hi
        if not ok:
            raise PydanticCustomError("vs_number", "expected {kind}, got {got}", {"kind": kind, "got": _show(v)})
        return float(v)

    bounds: dict[str, float] = {}
    if lo is not None:
        bounds["gt" if lo_open else "ge"] = lo
    if hi is not None:
        bounds["le"] = hi
    return Annotated[float, BeforeValidator(check), Field(**bounds)]


def _integer(lo: int, hi: int):
    def check(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise PydanticCustomError(
                "vs_integer", "expected an integer in [{lo}, {hi}], got {got}", {"lo": lo, "hi": hi, "got": _show(v)}
            )
        return v

    return Annotated[int, BeforeValidator(check), Field(ge=lo, le=hi)]


def _vector(n: int | None, kind: str = "numbers", *, positive: bool = False, nonneg: bool = False, nonzero=False):
    """A list of ``n`` finite numbers (any length >= 1 when ``n`` is None)."""

    def check(v: Any) -> list[float]:
        ok = isinstance(v, list) and (len(v) == n if n is not None else len(v) >= 1)
        ok = ok and all(_is_number(x) and math.isfinite(x) for x in v)
        if ok and positive:
            ok = all(x > 0 for x in v)
        if ok and nonneg:
            ok = all(x >= 0 for x in v)
        if ok and nonzero:
            ok = math.fsum(x * x for x in v) > 1e-18
        if not ok:
            what = f"a list of {n} {kind}" if n is not None else f"a list of {kind}"
            raise PydanticCustomError("vs_vector", "expected {what}, got {got}", {"what": what, "got": _show(v)})
        return [float(x) for x in v]

    size = {} if n is None else {"min_length": n, "max_length": n}
    return Annotated[list[float], BeforeValidator(check), Field(**size)]


def _flag():
    def check(v: Any) -> bool:
        if not isinstance(v, bool):
            raise PydanticCustomError("vs_bool", "expected true or false, got {got}", {"got": _show(v)})
        return v

    return Annotated[bool, BeforeValidator(check)]


Vec3 = _vector(3)
Vec6 = _vector(6)
Direction = _vector(3, "numbers, not all zero", nonzero=True)
Positive = _number("a positive number", 0.0, lo_open=True)
NonNegative = _number("a non-negative number", 0.0)
Radius = _number("a radius in (0, 1000] m", 0.0, 1e3, lo_open=True)
Flag = _flag()


class Section(BaseModel):
    """A table of the file: unknown keys are refused, values are never coerced between types."""

    model_config = ConfigDict(extra="forbid", populate_by_name=False, frozen=True)


# -- targets -------------------------------------------------------------------------------------------------

Selection = Union[Literal["reduced", "length"], list[str]]  # noqa: UP007 (pydantic's union of a literal and a list)


class _Target(Section):
    features: Selection | None = Field(
        default=None, description='a selection: "reduced" (sphere), "length" (segment) or component names'
    )


class PointTarget(_Target):
    type: Literal["point"]
    point: Vec3 = Field(description="the point, in the object frame (m)")


class PointsTarget(_Target):
    type: Literal["points"]
    points: Annotated[list[Vec3], Field(min_length=1, max_length=1000)] = Field(
        description="one point feature per entry, [[x, y, z], ...] (m)"
    )


class SegmentTarget(_Target):
    type: Literal["segment"]
    p1: Vec3 = Field(description="end point 1 (m)")
    p2: Vec3 = Field(description="end point 2 (m); alpha is the direction from p1 to p2")


class _Axis(Section):
    """A straight line in space: a point on it and its direction (object frame)."""

    point: Vec3 = Field(description="a point on the line, axis or edge (object frame, m)")
    direction: Direction = Field(description="its direction")


class _Round(Section):
    """A sphere or a circle: its centre and radius (object frame)."""

    center: Vec3 = Field(description="the centre (object frame, m)")
    radius: Radius = Field(description="the radius (m)")


class LineTarget(_Target, _Axis):
    type: Literal["line"]


class CircleTarget(_Target, _Round):
    type: Literal["circle"]
    normal: Direction = Field(description="the normal of its plane")


class SphereTarget(_Target, _Round):
    type: Literal["sphere"]


class CylinderTarget(_Target, _Axis):
    type: Literal["cylinder"]
    radius: Radius = Field(description="the radius (m)")


Target = Annotated[
    Union[PointTarget, PointsTarget, SegmentTarget, LineTarget, CircleTarget, SphereTarget, CylinderTarget],  # noqa: UP007
    Field(discriminator="type"),
]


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
    fixed: Annotated[list[Dof], Field(max_length=5)] = Field(
        default_factory=list, description="camera DOFs that may not move (at most five)"
    )
    secondary: Secondary | None = Field(default=None, description="secondary task (Eq. 42)")
    limits: Limits | None = Field(default=None, description="velocity limits; every hit is counted")
    feedforward: Feedforward | None = Field(default=None, description="target-motion estimation (Eq. 47)")

    @field_validator("fixed")
    @classmethod
    def _unique_fixed(cls, fixed: list[str]) -> list[str]:
        if len(set(fixed)) != len(fixed):
            raise PydanticCustomError("vs_fixed", "names a DOF twice: {got}", {"got": _show(fixed)})
        return fixed


# -- the world around the task ----------------------------------------------------------------------------------


class ConstantMotion(Section):
    law: Literal["constant"] = Field(description="the object frame moves at a constant twist")
    velocity: Vec6 = Field(description="the object frame's twist in the world: wMo(t) = exp(velocity t)")


class SinusoidMotion(Section):
    law: Literal["sinusoid"] = Field(description="the object frame oscillates about its start")
    amplitude: Vec6 = Field(description="wMo(t) = exp(amplitude sin(2 pi f t))")
    frequency: _number("a frequency in (0, 1000] Hz", 0.0, 1e3, lo_open=True) = Field(description="f (Hz)")


TargetMotion = Annotated[Union[ConstantMotion, SinusoidMotion], Field(discriminator="law")]  # noqa: UP007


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
    """``[arm]``, read by the UR5 plant (``robot = "ur5"``)."""

    scene: Annotated[str, Field(min_length=1)] | None = Field(
        default=None, description="a scene in models/scenes/ or a path (default: from the first target's type)"
    )
    q0: _vector(6) | None = Field(default=None, description="six joint angles (rad); default: IK of [start] cMo")
    physics_dt: _number("a step in (0, 0.1] s", 0.0, 0.1, lo_open=True) | None = Field(
        default=None, description="physics step (s); default: the scene's timestep"
    )
    joint_margin: _number("a margin in [0, 1] rad", 0.0, 1.0) | None = Field(
        default=None, description="the run stops this close to a joint limit (rad)"
    )


class CartSection(Section):
    """``[cart]``, read by the cart plant (``robot = "cart"``)."""

    base: Literal["wheels", "kinematic"] = Field(
        default="wheels", description="on its wheels (physics, slip), or kinematic (an ideal nonholonomic base)"
    )
    scene: Annotated[str, Field(min_length=1)] = Field(default="cart_room", description="a scene in models/scenes/")
    q0: _vector(6) | None = Field(default=None, description="[x, y, phi, q1, q2, q3]; default: the paper's arm")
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


class ScenarioFile(Section):
    """A scenario file (docs/scenarios.md)."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, title="vservo-sim scenario", json_schema_extra={"$id": "vservo-sim-scenario"}
    )

    description: str = Field(default="", description="one line for `vservo-sim list`")
    robot: Literal["ideal", "ur5", "cart"] = Field(default="ideal", description="the plant the task runs on")
    seed: _integer(0, 2**63 - 1) = Field(default=0, description="seeds every perturbation")
    targets: Annotated[list[Target], Field(min_length=1)] | None = Field(
        default=None, description="primitives, in the object frame (a scenario without phases)"
    )
    start: Start = Field(description="where the camera starts")
    task: Task = Field(description="the task function and its control law (§4)")
    target_motion: TargetMotion | None = Field(default=None, description="the object frame moves (ideal camera)")
    camera: CameraSection | None = Field(default=None, description="the image")
    perturbations: Perturbations = Field(
        default_factory=Perturbations, description="noise, intrinsics errors, latency (every plant, seeded)"
    )
    arm: ArmSection | None = Field(default=None, description='read by robot = "ur5"')
    cart: CartSection | None = Field(default=None, description='read by robot = "cart"')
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
        return self

    @model_validator(mode="after")
    def _sections_are_read(self) -> ScenarioFile:
        for name, robot in _ROBOT_SECTIONS.items():  # robot = "ideal" may keep a robot's section (as --ideal)
            if getattr(self, name) is not None and self.robot not in (robot, "ideal"):
                raise PydanticCustomError(
                    "vs_unread",
                    "[{name}] is read only by robot = {robot}, and this scenario has robot = {mine}",
                    {"name": name, "robot": _show(robot), "mine": _show(self.robot)},
                )
        p = self.perturbations
        if (p.noise_px > 0 or p.intrinsics_error) and not (self.camera is not None and self.camera.complete):
            raise PydanticCustomError(
                "vs_camera", "perturbations: image noise and intrinsics errors need a [camera] with width, height, "
                "fovy_deg"
            )
        return self


# -- errors and the schema ---------------------------------------------------------------------------------------


def _loc_text(loc: Sequence[str | int]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _model_at(loc: Sequence[str | int], data: Any) -> type[BaseModel] | None:
    """The model class that validates the table at ``loc`` (following list items and tagged unions)."""
    annotation: Any = ScenarioFile
    node = data
    for part in loc:
        if isinstance(part, int):
            node = node[part] if isinstance(node, list) and part < len(node) else None
            inner = _strip_annotated(annotation)
            args = typing.get_args(inner)
            annotation = args[0] if typing.get_origin(inner) is list and args else None
            continue
        model = _resolve(annotation, node)
        if model is None:
            return None
        field = next((f for n, f in model.model_fields.items() if (f.alias or n) == part), None)
        if field is None:
            return None
        node = node.get(part) if isinstance(node, dict) else None
        annotation = field.annotation
    model = _resolve(annotation, node)
    return model if isinstance(model, type) and issubclass(model, BaseModel) else None


def _resolve(annotation: Any, node: Any) -> Any:
    """The BaseModel inside an annotation (list items, optional, a tagged union picked by the node's tag)."""
    args = typing.get_args(annotation)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if typing.get_origin(annotation) is Annotated:
        return _resolve(args[0], node)
    models = [m for m in (_resolve(a, node) for a in args) if m is not None]
    if not models:
        return None
    if len(models) == 1:
        return models[0]
    tag = next((k for k in ("type", "law") if k in models[0].model_fields), None)
    if tag and isinstance(node, dict):
        for m in models:
            lit = typing.get_args(m.model_fields[tag].annotation)
            if node.get(tag) in lit:
                return m
    return None


def _keys_of(model: type[BaseModel]) -> list[str]:
    return [f.alias or n for n, f in model.model_fields.items()]


def error_text(exc: ValidationError, data: Any) -> str:
    """One line for the first error: ``key.path: what is wrong`` (unknown keys name the closest valid key)."""
    errors = exc.errors(include_url=False)
    # an unknown key first: it often explains a missing one (``velocty`` for ``velocity``)
    errors.sort(key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    loc = [p for p in first["loc"] if not (isinstance(p, str) and p.startswith("function-"))]
    # drop the union member names pydantic adds to the location (e.g. "cylinder" under a discriminated union)
    loc = _strip_tags(loc, data)
    where = _loc_text(loc)
    kind = first["type"]
    more = f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""
    if kind == "extra_forbidden":
        model = _model_at(loc[:-1], data)
        valid = _keys_of(model) if model is not None else []
        lower = {v.lower(): v for v in valid}
        close = [lower[c] for c in difflib.get_close_matches(str(loc[-1]).lower(), list(lower), n=1, cutoff=0.6)]
        prefix = _loc_text(loc[:-1])
        if close:
            hint = f"did you mean {prefix + '.' if prefix else ''}{close[0]}?"
        else:
            hint = f"valid keys here: {', '.join(valid)}" if valid else "no keys are allowed here"
        return f"{where}: unknown key ({hint}){more}"
    if kind == "missing":
        return f"{where}: missing{more}"
    if kind in ("literal_error", "union_tag_invalid"):
        ctx = first.get("ctx", {})
        expected = ctx.get("expected") or ctx.get("expected_tags") or ""
        options = expected.replace("'", "").replace(" or ", ", ")
        got = first.get("input") if kind == "literal_error" else ctx.get("tag")
        if kind == "union_tag_invalid":
            where = _loc_text([*loc, ctx.get("discriminator", "type").strip("'")])
        return f"{where}: expected one of {options}, got {_show(got)}{more}"
    if kind == "union_tag_not_found":
        tag = first.get("ctx", {}).get("discriminator", "type").strip("'")
        node = first.get("input")
        keys = list(node) if isinstance(node, dict) else []
        close = difflib.get_close_matches(tag, [str(k) for k in keys], n=1, cutoff=0.5)
        hint = f" (the table has {close[0]!r}: did you mean {tag}?)" if close else ""
        return f"{_loc_text([*loc, tag])}: missing{hint}{more}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"{where}: expected a table, got {_show(first.get('input'))}{more}"
    if kind in ("list_type", "too_short", "too_long"):
        return f"{where}: {first['msg'].lower()}, got {_show(first.get('input'))}{more}"
    if kind == "string_type":
        return f"{where}: expected a string, got {_show(first.get('input'))}{more}"
    return f"{where}: {first['msg']}{more}" if where else f"{first['msg']}{more}"


#: Keys whose value is a tagged union (directly, or as list items): pydantic puts the tag in error locations.
_UNION_KEYS = {"targets", "secondary", "target_motion", "phases", "metrics"}


def _strip_tags(loc: list, data: Any) -> list:
    """Remove the tag pydantic inserts into locations under tagged unions (``targets.0.cylinder.radius``)."""
    out: list = []
    for i, part in enumerate(loc):
        prev = loc[i - 1] if i else None
        under_union = prev in _UNION_KEYS or (isinstance(prev, int) and i >= 2 and loc[i - 2] in _UNION_KEYS)
        if under_union and isinstance(part, str) and not (isinstance(prev, str) and prev == "targets"):
            continue
        out.append(part)
    return out


def json_schema() -> dict[str, Any]:
    """The JSON Schema of scenario files (keys by their TOML names)."""
    return ScenarioFile.model_json_schema(by_alias=True)


def key_paths(model: type[BaseModel] = ScenarioFile, prefix: str = "") -> list[tuple[str, str]]:
    """Every key path of the schema with its description, depth first (``task.stop.max_iterations``, ...).

    Under a tagged union (targets, secondary tasks, target motion) the tag comes first, listing its values,
    and each key says which members have it: ``targets[].radius`` "its radius (m) (type: circle, sphere,
    cylinder)"."""
    out: list[tuple[str, str]] = []
    for name, field in model.model_fields.items():
        key = f"{prefix}{field.alias or name}"
        out.append((key, field.description or ""))
        members = _members(field.annotation)
        sub = key + ("[]" if typing.get_origin(_strip_annotated(field.annotation)) is list else "")
        tag = next((k for k in ("type", "law") if members and k in members[0].model_fields), None)
        if tag is None:
            for m in members:
                out += key_paths(m, f"{sub}.")
            continue
        values = [typing.get_args(m.model_fields[tag].annotation)[0] for m in members]
        out.append((f"{sub}.{tag}", "one of " + ", ".join(_show(v) for v in values)))
        owners: dict[str, list[str]] = {}
        described: dict[str, str] = {}
        for m, value in zip(members, values, strict=True):
            for k, d in key_paths(m, f"{sub}."):
                if k == f"{sub}.{tag}":
                    continue
                owners.setdefault(k, []).append(str(value))
                described.setdefault(k, d)
        out += [(k, f"{described[k]} ({tag}: {', '.join(v)})".strip()) for k, v in owners.items()]
    return out


def markdown_keys() -> str:
    """The key reference of docs/scenarios.md, generated from the schema (a test holds the docs equal to it)."""
    rows = ["| key | meaning |", "|---|---|"]
    rows += [f"| `{k}` | {d.replace('|', chr(92) + '|')} |" for k, d in key_paths()]
    return "\n".join(rows) + "\n"


DOCS_BEGIN, DOCS_END = "<!-- schema:begin -->", "<!-- schema:end -->"


def update_docs(path) -> bool:
    """Rewrite the key table between the schema markers of ``path`` (docs/scenarios.md); True if it changed."""
    from pathlib import Path

    path = Path(path)
    text = path.read_text()
    if DOCS_BEGIN not in text or DOCS_END not in text:
        raise ValueError(f"no {DOCS_BEGIN} ... {DOCS_END} markers to write the key table between")
    a, b = text.index(DOCS_BEGIN) + len(DOCS_BEGIN), text.index(DOCS_END)
    new = text[:a] + "\n" + markdown_keys() + text[b:]
    if new != text:
        path.write_text(new)
    return new != text


def _strip_annotated(annotation: Any) -> Any:
    while typing.get_origin(annotation) is Annotated:
        annotation = typing.get_args(annotation)[0]
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) in (Union, types.UnionType) and len(args) == 1:
        return _strip_annotated(args[0])
    return annotation


def _members(annotation: Any) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    for a in typing.get_args(annotation):
        for m in _members(a):
            if m not in out:
                out.append(m)
    return out

