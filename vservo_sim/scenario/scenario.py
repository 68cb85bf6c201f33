"""Scenario files: a TOML description of a vision-based task, validated on load (docs/scenarios.md).

``load_scenario(name_or_path)`` reads ``scenarios/<name>.toml`` (or a path), :func:`scenario_from_dict` takes the
same tables as a Python dict; either validates it against the schema
(:mod:`vservo_sim.scenario.schema`: every key declared once, unknown keys refused) and builds the primitives, the
feature set with its desired value ``s_d`` and ``L`` at ``s_d``, and the start and desired poses. Any problem
raises :class:`ScenarioError`, whose message names the file and the key, e.g.
``cylinder.toml: task.lamda: unknown key (did you mean task.lambda?)``.

Changes are dotted keys (``{"task.lambda": 0.5}``, or the ``KEY=JSON`` strings of ``vservo-sim sweep --set``,
:func:`parse_overrides`), applied to the parsed tables before validation (:func:`apply_overrides`), in
:func:`load_scenario`, :func:`scenario_from_dict` and :meth:`Scenario.replace` alike. Finding and reading the
files, and the overrides, are :mod:`vservo_sim.scenario.source`'s (re-exported here).
"""

from __future__ import annotations

import copy
import dataclasses
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from ..control.terms import estimable
from ..features import Feature, FeatureSet, SelectedFeature
from ..features.target import TargetModel
from ..geometry import DOF_NAMES, pose
from ..resources import SCENARIO_DIR
from ..values import Section
from .schema import (
    ROBOT_TABLE,
    CameraSection,
    Feedforward,
    JointsPhase,
    Limits,
    Perturbations,
    ScenarioFile,
    Secondary,
    Stop,
    TargetMotion,
    VisualPhase,
    error_text,
)
from .source import (
    ScenarioError,
    apply_overrides,
    display_path,
    list_scenarios,
    parse_overrides,
    read_toml,
    scenario_path,
)

__all__ = [
    "ScenarioError",
    "Scenario",
    "Stop",
    "SelectedFeature",
    "SCENARIO_DIR",
    "DOF_NAMES",
    "load_scenario",
    "scenario_from_dict",
    "build_scenario",
    "parse_overrides",
    "apply_overrides",
    "scenario_path",
    "list_scenarios",
]

@dataclass(frozen=True)
class VisualPhaseSpec:
    """A visual phase, built: its features and, unless its desired value is ``"start"``, ``s_d`` and ``L_d``."""

    name: str
    spec: VisualPhase = field(repr=False)
    targets: list[Feature]
    features: FeatureSet
    desired_cMo: np.ndarray | None
    L_d: np.ndarray | None = field(repr=False)
    lam: float
    interaction: str
    fixed: tuple[str, ...]
    kind = "visual"

    @property
    def from_start(self) -> bool:
        """s_d is the phase's first image, L_d the interaction matrix at the pose where the phase starts."""
        return self.spec.desired == "start"

    @property
    def allowed(self) -> np.ndarray | None:
        return _allowed(self.fixed)


@dataclass(frozen=True)
class JointsPhaseSpec:
    """A joint-space move (the schema's :class:`~vservo_sim.scenario.schema.JointsPhase`)."""

    name: str
    spec: JointsPhase = field(repr=False)
    kind = "joints"


def _allowed(fixed: tuple[str, ...]) -> np.ndarray | None:
    if not fixed:
        return None
    return np.eye(6)[:, [i for i, n in enumerate(DOF_NAMES) if n not in fixed]]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: the file's typed sections (``spec``) and what is built from them.

    A scenario with ``[[phases]]`` has them in ``phases``; then ``targets`` and ``features`` stack every visual
    phase's (for the trace and the recording, each component named after its phase: :meth:`FeatureSet.stack`),
    ``plant_features`` are the first visual phase's, and there is no single ``s_d`` / ``L_d``.

    A value: frozen (a field assigned raises ``dataclasses.FrozenInstanceError``), and a run does not write to it;
    :meth:`replace` makes a changed copy. ``raw`` keeps the tables it was built from (the file's, with any
    overrides), so that a copy with other keys is validated and built again as a file would be.
    """

    name: str
    path: Path
    spec: ScenarioFile = field(repr=False)
    targets: list[Feature]
    features: FeatureSet
    start_cMo: np.ndarray
    desired_cMo: np.ndarray | None
    L_d: np.ndarray | None = field(repr=False)
    phases: list[VisualPhaseSpec | JointsPhaseSpec] | None = None
    raw: dict[str, Any] | None = field(default=None, repr=False, compare=False)

    def replace(self, overrides: Mapping[str, Any] | Iterable[str] | None = None, /, **changes: Any) -> Scenario:
        """A copy of this scenario; this one is left as it was.

        Args:
            overrides: dotted scenario keys and their values, ``{"task.lambda": 0.5, "target_motion": None}``
                (None removes a key), or ``vservo-sim sweep --set`` strings ``["task.lambda=0.5"]``: the copy is
                validated and built again from :attr:`raw` with them (:func:`apply_overrides`).
            changes: fields of the built scenario (``start_cMo=...``, a 4 x 4 pose), set on the copy after the
                overrides, without validation.

        Raises:
            ScenarioError: an override the schema refuses (the message names the key), or overrides for a
                scenario built without its tables (``raw`` None).
        """
        sc = self
        if overrides:
            if self.raw is None:
                raise ScenarioError(f"{display_path(self.path)}: built without its tables: no dotted overrides")
            sc = build_scenario(apply_overrides(self.raw, overrides), self.path)
            sc = dataclasses.replace(sc, name=self.name)
        return dataclasses.replace(sc, **changes) if changes else sc

    @property
    def plant_features(self) -> FeatureSet:
        """The features a plant tracks first (the first visual phase's, in a scenario with phases)."""
        if self.phases is None:
            return self.features
        return next(p.features for p in self.phases if p.kind == "visual")

    # the sections, as the schema validated them
    @property
    def description(self) -> str:
        return self.spec.description

    @property
    def robot(self) -> str:
        return self.spec.robot

    @property
    def seed(self) -> int:
        return self.spec.seed

    @property
    def lam(self) -> float:
        return self.spec.task.lam

    @property
    def interaction(self) -> str:
        return self.spec.task.interaction

    @property
    def dt(self) -> float:
        return self.spec.task.dt

    @property
    def stop(self) -> Stop:
        return self.spec.task.stop

    @property
    def fixed(self) -> tuple[str, ...]:
        return tuple(self.spec.task.fixed)

    @property
    def secondary(self) -> Secondary | None:
        return self.spec.task.secondary

    @property
    def limits(self) -> Limits | None:
        return self.spec.task.limits

    @property
    def feedforward(self) -> Feedforward | None:
        return self.spec.task.feedforward

    @property
    def target_motion(self) -> TargetMotion | None:
        return self.spec.target_motion

    @property
    def perturbations(self) -> Perturbations:
        return self.spec.perturbations

    @property
    def camera(self) -> CameraSection | None:
        return self.spec.camera

    def section(self, key: str) -> Section:
        """A robot's table (``"arm"``, ``"cart"``: :data:`~vservo_sim.scenario.schema.ROBOT_TABLE`) as the schema
        validated it, or its defaults when the file has none.

        Raises:
            KeyError: no robot reads a table of that name.
        """
        robot = next((r for r in ROBOT_TABLE if r.section == key), None)
        if robot is None:
            tables = ", ".join(r.section for r in ROBOT_TABLE if r.section)
            raise KeyError(f"no robot reads a [{key}] table (the robots' tables: {tables})")
        return getattr(self.spec, key) or robot.model()

    @property
    def s_d(self) -> np.ndarray:
        return self.features.s_d  # type: ignore[return-value]

    def L_desired(self) -> np.ndarray:
        """The interaction matrix at ``s_d`` (k x 6): at the desired pose, or, when the desired value is given
        as ``s``, from ``s_d`` and the 3D terms at ``task.desired.terms_cMo`` (default: the start pose).

        Raises:
            ScenarioError: the scenario has phases (each visual phase has its own).
        """
        if self.L_d is None:
            raise ScenarioError(f"{self.path}: this scenario has [[phases]]: each visual phase has its own s_d and L")
        return self.L_d.copy()

    @property
    def allowed(self) -> np.ndarray | None:
        """6 x n basis of the camera motions left free by ``task.fixed`` (None when nothing is fixed)."""
        return _allowed(self.fixed)


def _pose(p) -> np.ndarray:
    return pose(np.asarray(p.t), np.asarray(p.thetau_deg), degrees=True)


def _features_of(entry: TargetModel, name: str, where: str) -> list[Feature]:
    """The features of one ``[[targets]]`` table: what its model builds (:meth:`TargetModel.build`), then its
    selection of components, if any."""
    try:
        feats = entry.build()
    except ValueError as exc:
        raise ScenarioError(f"{where}: {name}: {exc}") from exc
    try:
        labels = entry.selection()
        return feats if labels is None else [SelectedFeature(f, labels) for f in feats]
    except ValueError as exc:
        raise ScenarioError(f"{where}: {name}.features: {exc}") from exc


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario.

    Args:
        name_or_path: a file stem in ``scenarios/`` or a path to a TOML file.
        overrides: dotted keys set before validation, e.g. ``{"task.interaction": "current"}`` (None removes
            the key, e.g. ``{"target_motion": None}``).

    Raises:
        ScenarioError: the file is missing, unreadable or invalid (the message names the file and key).
    """
    path = scenario_path(name_or_path)
    where = display_path(path)
    if not os.path.lexists(path):
        names = ", ".join(n for n, _ in list_scenarios())
        shadow = ""
        if Path(str(name_or_path)).exists() and path.parent == SCENARIO_DIR:
            shadow = f"; ./{name_or_path} is not a scenario file"
        raise ScenarioError(f"{where}: no such scenario file (shipped: {names}){shadow}")
    return build_scenario(apply_overrides(read_toml(path, where), overrides), path, where)


def scenario_from_dict(
    data: Mapping[str, Any],
    name: str = "scenario",
    *,
    overrides: Mapping[str, Any] | Iterable[str] | None = None,
    base: str | Path | None = None,
) -> Scenario:
    """Validate and build a scenario from its tables as a dict (what ``tomllib`` gives for a scenario file).

    Args:
        data: the tables, e.g. ``{"targets": [...], "start": {...}, "task": {...}}`` (docs/scenarios.md).
        name: the scenario's name (``Scenario.name``, and the prefix of every error message: ``<name>: ...``).
        overrides: dotted keys set first, as :func:`load_scenario`'s.
        base: the folder that relative paths in the tables (a scene file) are read from; default the current one.

    Raises:
        ScenarioError: ``data`` is not a dict, or the schema refuses it (the message names the key).
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(f"<{name}>: expected the scenario's tables as a dict, got {type(data).__name__}")
    path = Path(base if base is not None else ".") / f"<{name}>"
    sc = build_scenario(apply_overrides(data, overrides), path, f"<{name}>")
    return dataclasses.replace(sc, name=name) if sc.name != name else sc


def build_scenario(raw: dict[str, Any], path: Path, where: str | None = None) -> Scenario:
    """Validate parsed TOML against the schema and build the scenario (see :func:`load_scenario`); ``path``
    names it (its stem) and is where relative paths are read from (:func:`scenario_from_dict` needs none)."""
    where = where or display_path(path)
    try:
        spec = ScenarioFile.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(f"{where}: {error_text(exc, raw)}") from None
    start_cMo = _pose(spec.start.cMo)
    if spec.phases is not None:
        return dataclasses.replace(_build_phases(spec, path, where, start_cMo), raw=copy.deepcopy(raw))
    targets: list[Feature] = []
    for i, entry in enumerate(spec.targets):
        targets += _features_of(entry, f"targets[{i}]", where)
    features = FeatureSet(targets)
    if spec.task.terms == "estimated":
        _check_estimable(spec, targets, where)
    desired_cMo, L_d = _desired(features, spec.task.desired, start_cMo, "task.desired", where)
    return Scenario(path.stem, path, spec, targets, features, start_cMo, desired_cMo, L_d, raw=copy.deepcopy(raw))


def _check_estimable(spec: ScenarioFile, targets: list[Feature], where: str) -> None:
    """``task.terms = "estimated"``: every feature's 3D terms must have an on-line estimator."""
    bad = [f for f in targets if not estimable(f)]
    if bad:
        raise ScenarioError(
            f"{where}: task.terms: 'estimated' estimates the 3D terms of points and cylinders, not of a "
            f"{bad[0].kind} ({bad[0].describe()})"
        )


def _sound_terms(features: FeatureSet, cMo: np.ndarray, terms) -> bool:
    """Whether the 3D terms taken at ``cMo`` give a finite L at the features seen from ``cMo``."""
    try:
        return bool(np.all(np.isfinite(features.interaction_from(features.project(cMo), terms))))
    except ValueError:
        return False


def _desired(features: FeatureSet, desired, start_cMo: np.ndarray, key0: str, where: str):
    """Set ``s_d`` of ``features`` from a ``Desired`` table; the desired pose (or None) and ``L`` at ``s_d``."""
    desired_cMo = None
    key = key0
    try:
        if desired.cMo is not None:
            desired_cMo = _pose(desired.cMo)
            key = f"{key0}.cMo"
            features.set_desired_pose(desired_cMo)
            L_d = features.interaction(desired_cMo)
        else:
            key = f"{key0}.s"
            if len(desired.s) != features.size:
                raise ScenarioError(
                    f"{where}: {key}: expected a list of {features.size} numbers (the features "
                    f"{', '.join(features.labels)}), got {len(desired.s)}"
                )
            features.set_desired(np.asarray(desired.s))
            key = f"{key0}.terms_cMo" if desired.terms_cMo is not None else "start.cMo"
            terms_cMo = start_cMo if desired.terms_cMo is None else _pose(desired.terms_cMo)
            terms = features.terms(terms_cMo)
            L_d = features.interaction_from(features.s_d, terms)
            if not np.all(np.isfinite(L_d)) and _sound_terms(features, terms_cMo, terms):
                key = f"{key0}.s"  # the terms give a finite L where they were taken: what fails is s_d
    except ScenarioError:
        raise
    except ValueError as exc:
        raise ScenarioError(f"{where}: {key}: {exc}") from exc
    if not np.all(np.isfinite(L_d)):
        raise ScenarioError(f"{where}: {key}: the interaction matrix at s_d is not finite (degenerate geometry)")
    return desired_cMo, L_d


def _build_phases(spec: ScenarioFile, path: Path, where: str, start_cMo: np.ndarray) -> Scenario:
    """A scenario with ``[[phases]]``: each visual phase built with its own features; gains from [task]."""
    task = spec.task
    phases: list[VisualPhaseSpec | JointsPhaseSpec] = []
    all_targets: list[Feature] = []
    for i, ph in enumerate(spec.phases):
        key = f"phases[{i}]"
        if ph.type == "joints":
            phases.append(JointsPhaseSpec(ph.name, ph))
            continue
        targets: list[Feature] = []
        for j, entry in enumerate(ph.targets):
            targets += _features_of(entry, f"{key}.targets[{j}]", where)
        features = FeatureSet(targets)
        desired_cMo = L_d = None
        if ph.desired != "start":
            desired_cMo, L_d = _desired(features, ph.desired, start_cMo, f"{key}.desired", where)
        phases.append(
            VisualPhaseSpec(
                name=ph.name, spec=ph, targets=targets, features=features, desired_cMo=desired_cMo, L_d=L_d,
                lam=task.lam if ph.lam is None else ph.lam,
                interaction=task.interaction if ph.interaction is None else ph.interaction,
                fixed=tuple(task.fixed if ph.fixed is None else ph.fixed),
            )
        )
        all_targets += targets
    visual = [(p.name, p.features) for p in phases if p.kind == "visual"]
    return Scenario(
        name=path.stem, path=path, spec=spec, targets=all_targets, features=FeatureSet.stack(visual),
        start_cMo=start_cMo, desired_cMo=None, L_d=None, phases=phases,
    )
