"""Scenario files: a TOML description of a vision-based task, validated on load (docs/scenarios.md).

``load_scenario(name_or_path)`` reads ``scenarios/<name>.toml`` (or a path), :func:`scenario_from_dict` takes the
same tables as a Python dict; either validates it against the schema
(:mod:`vservo_sim.scenario.schema`: every key declared once, unknown keys refused) and builds the primitives, the
feature set with its desired value ``s_d`` and ``L`` at ``s_d``, and the start and desired poses. Any problem
raises :class:`ScenarioError`, whose message names the file and the key, e.g.
``cylinder.toml: task.lamda: unknown key (did you mean task.lambda?)``.

Changes are dotted keys (``{"task.lambda": 0.5}``, or the ``KEY=JSON`` strings of ``vservo-sim sweep --set``,
:func:`parse_overrides`), applied to the parsed tables before validation (:func:`apply_overrides`), in
:func:`load_scenario`, :func:`scenario_from_dict` and :meth:`Scenario.replace` alike.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import stat
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from ..control.terms import estimable
from ..errors import InputError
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

#: The largest scenario file read (a TOML file of a few kB; anything this large is not a scenario).
MAX_FILE_BYTES = 1 << 20
#: The deepest nesting of tables and arrays read (a scenario nests five or six levels).
MAX_DEPTH = 32


class ScenarioError(InputError):
    """A scenario file is missing, unreadable or invalid; the message names the file and the key."""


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
                raise ScenarioError(f"{_display(self.path)}: built without its tables: no dotted overrides")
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


def scenario_path(name_or_path: str | Path) -> Path:
    """A shipped scenario's file for a bare name (even when the current folder holds something of that name),
    else the given path. A name with a ``.toml`` suffix is always a path; so is one with a folder part, unless it
    names a shipped scenario of a subfolder (``robots/panda_cylinder``: ``scenarios/robots/panda_cylinder.toml``)."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or str(name_or_path).startswith(".") or p.is_absolute():
        return p
    if len(p.parts) > 1:
        shipped = SCENARIO_DIR / p.parent / f"{p.name}.toml"
        return shipped if shipped.is_file() else p
    shipped = SCENARIO_DIR / f"{name_or_path}.toml"
    if shipped.is_file() or not p.is_file():
        return shipped
    return p


def list_scenarios(folder: str | None = None) -> list[tuple[str, str]]:
    """``(name, description)`` of each shipped scenario, sorted by name; with ``folder``, those of that subfolder of
    ``scenarios/``, named ``folder/stem`` (``robots/panda_cylinder``, as :func:`load_scenario` takes them)."""
    out = []
    for p in sorted((SCENARIO_DIR if folder is None else SCENARIO_DIR / folder).glob("*.toml")):
        try:
            desc = str(read_toml(p, p.name).get("description", ""))
        except ScenarioError as exc:
            desc = f"(unreadable: {exc})"
        out.append((p.stem if folder is None else f"{folder}/{p.stem}", desc))
    return out


def parse_overrides(items: Iterable[str], what: str = "--set") -> dict[str, Any]:
    """``KEY=JSON`` strings (``vservo-sim sweep --set``) as dotted overrides: ``"task.lambda=0.5"`` gives
    ``{"task.lambda": 0.5}``; a value that is not JSON is a string (``task.interaction=mean``).

    Raises:
        InputError: an item without ``=``, or with an empty key (the message names ``what`` and the item).
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, val = str(item).partition("=")
        if not sep or not key.strip():
            raise InputError(f"{what}: expected KEY=JSON, got {item!r}")
        try:
            out[key.strip()] = json.loads(val)
        except json.JSONDecodeError:
            out[key.strip()] = val
    return out


def _plain(value: Any) -> Any:
    """A numpy array or scalar as the list or number a TOML file would give (the schema reads those)."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


def apply_overrides(raw: Mapping[str, Any], overrides: Mapping[str, Any] | Iterable[str] | None) -> dict[str, Any]:
    """A deep copy of the scenario tables ``raw`` with ``overrides`` set: dotted keys to values (None removes the
    key), or ``KEY=JSON`` strings (:func:`parse_overrides`); numpy values, in either, become lists and numbers.

    Raises:
        ScenarioError: an override through a key that is not a table.
        InputError: a ``KEY=JSON`` string without ``=``.
    """
    out = copy.deepcopy(_plain(raw))
    if overrides is None:
        return out
    if not isinstance(overrides, Mapping):
        if isinstance(overrides, str):
            overrides = [overrides]
        overrides = parse_overrides(overrides, "overrides")
    for k, v in overrides.items():
        _set_dotted(out, str(k), _plain(v))
    return out


def _set_dotted(d: dict, key: str, value: Any) -> None:
    """Set ``d["a"]["b"] = value`` for ``key = "a.b"``; ``value = None`` removes the key."""
    parts = key.split(".")
    for p in parts[:-1]:
        nxt = d.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ScenarioError(f"override {key}: {p} is not a table")
        d = nxt
    if value is None:
        d.pop(parts[-1], None)
    else:
        d[parts[-1]] = value


def _display(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except (ValueError, OSError, RuntimeError):  # RuntimeError: a symlink loop (Python < 3.13)
        try:
            return str(Path("scenarios") / path.resolve().relative_to(SCENARIO_DIR))
        except (ValueError, OSError, RuntimeError):
            return str(path)


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device")):  # fmt: skip
        if test(mode):
            return name
    return "not a regular file"


def read_bytes(path: Path, where: str, limit: int = MAX_FILE_BYTES) -> bytes:
    """The first ``limit + 1`` bytes of a regular file; anything else is refused before it is read.

    A FIFO, a device or a socket is refused from its ``stat`` (never opened, so nothing blocks); the file is
    then opened without blocking and checked again (``fstat``), so a swap between the two is refused too. A
    missing file, a symlink loop or a denied read is one line naming the reason.
    """
    try:
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            raise ScenarioError(f"{where}: is {_kind(mode)}, not a scenario file")
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read: {exc.strerror or exc}") from exc
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise ScenarioError(f"{where}: is {_kind(mode)}, not a scenario file")
        with os.fdopen(fd, "rb") as fh:
            fd = -1
            return fh.read(limit + 1)
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read: {exc.strerror or exc}") from exc
    finally:
        if fd >= 0:
            os.close(fd)


def _depth(doc: Any) -> int:
    """How deeply tables and arrays nest in a parsed document (without recursion)."""
    deepest, stack = 0, [(doc, 0)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        if d <= MAX_DEPTH:
            items = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
            stack += [(v, d + 1) for v in items if isinstance(v, dict | list)]
    return deepest


def read_toml(path: Path, where: str) -> dict[str, Any]:
    """The parsed file; anything but a regular file, binary, non-UTF-8 and invalid TOML files, and tables or
    arrays nested deeper than :data:`MAX_DEPTH`, are one-line ScenarioErrors."""
    data = read_bytes(path, where)
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{where}: larger than {MAX_FILE_BYTES} bytes: not a scenario file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{where}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}): not a scenario file"
        ) from exc
    if "\x00" in text:
        raise ScenarioError(f"{where}: holds NUL bytes: a binary file, not a scenario file")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML: {exc}") from exc
    except RecursionError:
        raise ScenarioError(f"{where}: tables or arrays nested too deeply: not a scenario file") from None
    if _depth(doc) > MAX_DEPTH:
        raise ScenarioError(f"{where}: tables or arrays nested deeper than {MAX_DEPTH} levels: not a scenario file")
    return doc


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
    where = _display(path)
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
    where = where or _display(path)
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
