"""Scenario files: a TOML description of a vision-based task, validated on load (docs/scenarios.md).

``load_scenario(name_or_path)`` reads ``scenarios/<name>.toml`` (or a path), checks every key it knows and
builds the primitives, the feature set with its desired value ``s_d``, the start and desired poses and the
control settings. Any problem raises :class:`ScenarioError`, whose message names the file and the key, e.g.
``scenarios/x.toml: task.lambda: expected a positive number, got "fast"``.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .features import Circle, Cylinder, Feature, FeatureSet, Line, Point, Segment, SelectedFeature, Sphere
from .geometry import pose

__all__ = [
    "ScenarioError",
    "Scenario",
    "Stop",
    "SelectedFeature",
    "SCENARIO_DIR",
    "DOF_NAMES",
    "load_scenario",
    "scenario_path",
    "list_scenarios",
]

#: Where the shipped scenarios live (``scenarios/`` at the repository root).
SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
#: Names of the six components of a camera twist, in order (v, omega).
DOF_NAMES = ("vx", "vy", "vz", "wx", "wy", "wz")
ROBOTS_KNOWN = ("ideal", "ur5", "cart")
INTERACTION_MODES = ("desired", "current", "mean")


class ScenarioError(ValueError):
    """A scenario file is missing, unreadable or invalid; the message names the file and the key."""


def _show(value: Any) -> str:
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)


@dataclass(frozen=True)
class Stop:
    """When a run stops: ``||s - s_d||^2 < error_sq_below`` (unless ``at_convergence`` is false), or after
    ``max_iterations``, or when ``||s - s_d||`` exceeds ``diverge_above`` (status diverged)."""

    error_sq_below: float = 1e-9
    max_iterations: int = 2000
    at_convergence: bool = True
    diverge_above: float = 1e3


@dataclass
class Scenario:
    """A validated scenario. ``raw`` is the parsed TOML (robot plants read their own sections from it)."""

    name: str
    path: Path
    description: str
    robot: str
    seed: int
    targets: list[Feature]
    features: FeatureSet
    start_cMo: np.ndarray
    desired_cMo: np.ndarray | None
    lam: float
    interaction: str
    dt: float
    stop: Stop
    fixed: tuple[str, ...]
    secondary: dict[str, Any] | None
    limits: dict[str, Any] | None
    target_motion: dict[str, Any] | None
    feedforward: dict[str, Any] | None
    perturbations: dict[str, Any]
    camera: dict[str, Any] | None
    raw: dict[str, Any] = field(repr=False)
    _terms_cMo: np.ndarray = field(repr=False, default=None)  # type: ignore[assignment]

    @property
    def s_d(self) -> np.ndarray:
        return self.features.s_d  # type: ignore[return-value]

    def L_desired(self) -> np.ndarray:
        """The interaction matrix at ``s_d`` (k x 6): at the desired pose, or, when the desired value is given
        as ``s``, from ``s_d`` and the 3D terms at ``task.desired.terms_cMo`` (default: the start pose)."""
        if self.desired_cMo is not None:
            return self.features.interaction(self.desired_cMo)
        return self.features.interaction_from(self.s_d, self.features.terms(self._terms_cMo))

    @property
    def allowed(self) -> np.ndarray | None:
        """6 x n basis of the camera motions left free by ``task.fixed`` (None when nothing is fixed)."""
        if not self.fixed:
            return None
        return np.eye(6)[:, [i for i, n in enumerate(DOF_NAMES) if n not in self.fixed]]


class _Reader:
    """Typed access to the parsed TOML, raising ScenarioError that names the file and the dotted key."""

    def __init__(self, where: str) -> None:
        self.where = where

    def fail(self, key: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{self.where}: {key}: {msg}")

    def table(self, d: Mapping, key: str, name: str, required: bool = False) -> dict | None:
        if key not in d:
            if required:
                raise self.fail(name, "missing table")
            return None
        v = d[key]
        if not isinstance(v, Mapping):
            raise self.fail(name, f"expected a table, got {_show(v)}")
        return dict(v)

    def required_table(self, d: Mapping, key: str, name: str) -> dict:
        """The table ``d[key]``; a missing one is an error naming ``name``."""
        t = self.table(d, key, name, required=True)
        if t is None:  # table() raises first; this keeps the type exact
            raise self.fail(name, "missing table")
        return t

    def number(self, d: Mapping, key: str, name: str, default: Any = ..., *, positive=False, nonneg=False):
        if key not in d:
            if default is ...:
                raise self.fail(name, "missing")
            return default
        v = d[key]
        kind = "a positive number" if positive else "a non-negative number" if nonneg else "a number"
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(name, f"expected {kind}, got {_show(v)}")
        if (positive and not v > 0) or (nonneg and v < 0):
            raise self.fail(name, f"expected {kind}, got {_show(v)}")
        return float(v)

    def integer(self, d: Mapping, key: str, name: str, default: Any = ..., *, minimum: int = 0) -> int:
        if key not in d:
            if default is ...:
                raise self.fail(name, "missing")
            return default
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
            raise self.fail(name, f"expected an integer >= {minimum}, got {_show(v)}")
        return int(v)

    def choice(self, d: Mapping, key: str, name: str, options: tuple[str, ...], default: Any = ...) -> str:
        if key not in d:
            if default is ...:
                raise self.fail(name, "missing")
            return default
        v = d[key]
        if v not in options:
            raise self.fail(name, f"expected one of {', '.join(options)}, got {_show(v)}")
        return str(v)

    def vector(self, d: Mapping, key: str, name: str, n: int | None = 3, default: Any = ...) -> np.ndarray:
        if key not in d:
            if default is ...:
                raise self.fail(name, "missing")
            return default
        v = d[key]
        ok = isinstance(v, list) and all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in v
        )
        if not ok or (n is not None and len(v) != n):
            what = f"a list of {n} numbers" if n is not None else "a list of numbers"
            raise self.fail(name, f"expected {what}, got {_show(v)}")
        return np.asarray(v, dtype=float)

    def pose(self, d: Mapping, key: str, name: str) -> np.ndarray:
        p = self.required_table(d, key, name)
        unknown = set(p) - {"t", "thetau_deg"}
        if unknown:
            raise self.fail(name, f"unknown key(s) {sorted(unknown)}: a pose is {{t = [...], thetau_deg = [...]}}")
        t = self.vector(p, "t", f"{name}.t")
        tu = self.vector(p, "thetau_deg", f"{name}.thetau_deg", default=np.zeros(3))
        return pose(t, tu, degrees=True)


#: Target type -> feature class (``points`` builds several :class:`Point`).
_FEATURE_CLASSES: dict[str, type[Feature]] = {
    "point": Point,
    "segment": Segment,
    "line": Line,
    "circle": Circle,
    "sphere": Sphere,
    "cylinder": Cylinder,
}


TARGET_KEYS = {
    "point": ("point",),
    "points": ("points",),
    "segment": ("p1", "p2"),
    "line": ("point", "direction"),
    "circle": ("center", "normal", "radius"),
    "sphere": ("center", "radius"),
    "cylinder": ("point", "direction", "radius"),
}


def _targets(rd: _Reader, entry: Mapping, name: str) -> list[Feature]:
    kind = rd.choice(entry, "type", f"{name}.type", tuple(TARGET_KEYS))
    unknown = set(entry) - {"type", "features", *TARGET_KEYS[kind]}
    if unknown:
        raise rd.fail(name, f"unknown key(s) {sorted(unknown)} for a {kind} (expects {list(TARGET_KEYS[kind])})")
    sel = entry.get("features")
    sel_ok = isinstance(sel, str) or (isinstance(sel, list) and all(isinstance(x, str) for x in sel))
    if sel is not None and not sel_ok:
        raise rd.fail(f"{name}.features", f"expected a preset name or a list of component names, got {_show(sel)}")
    cls = _FEATURE_CLASSES["point" if kind == "points" else kind]
    try:
        if kind == "points":
            pts = entry.get("points")
            if not isinstance(pts, list) or not pts:
                raise rd.fail(f"{name}.points", f"expected a list of [x, y, z], got {_show(pts)}")
            feats: list[Feature] = [
                Point(rd.vector({"p": p}, "p", f"{name}.points[{i}]")) for i, p in enumerate(pts)
            ]
        elif kind == "point":
            feats = [Point(rd.vector(entry, "point", f"{name}.point"))]
        elif kind == "segment":
            feats = [cls(rd.vector(entry, "p1", f"{name}.p1"), rd.vector(entry, "p2", f"{name}.p2"))]
        elif kind == "line":
            p0 = rd.vector(entry, "point", f"{name}.point")
            feats = [cls(p0, rd.vector(entry, "direction", f"{name}.direction"))]
        elif kind == "circle":
            feats = [
                cls(
                    rd.vector(entry, "center", f"{name}.center"),
                    rd.vector(entry, "normal", f"{name}.normal"),
                    rd.number(entry, "radius", f"{name}.radius", positive=True),
                )
            ]
        elif kind == "sphere":
            reduced = sel == "reduced"
            c = rd.vector(entry, "center", f"{name}.center")
            r = rd.number(entry, "radius", f"{name}.radius", positive=True)
            feats = [cls(c, r, reduced=reduced)]
            if reduced:
                sel = None
        else:  # cylinder
            feats = [
                cls(
                    rd.vector(entry, "point", f"{name}.point"),
                    rd.vector(entry, "direction", f"{name}.direction"),
                    rd.number(entry, "radius", f"{name}.radius", positive=True),
                )
            ]
    except ScenarioError:
        raise
    except ValueError as exc:
        raise rd.fail(name, str(exc)) from exc
    if sel is None:
        return feats
    labels = {"length": ["l"]}.get(sel, sel) if isinstance(sel, str) else list(sel)
    if isinstance(labels, str):
        raise rd.fail(f"{name}.features", f"unknown preset {_show(sel)} for a {kind} (presets: reduced, length)")
    try:
        return [SelectedFeature(f, labels) for f in feats]
    except ValueError as exc:
        raise rd.fail(f"{name}.features", str(exc)) from exc


def scenario_path(name_or_path: str | Path) -> Path:
    """A shipped scenario's file (by stem), or the given path."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists() or len(p.parts) > 1:
        return p
    return SCENARIO_DIR / f"{name_or_path}.toml"


def list_scenarios() -> list[tuple[str, str]]:
    """``(name, description)`` of each shipped scenario, sorted by name."""
    out = []
    for p in sorted(SCENARIO_DIR.glob("*.toml")):
        try:
            with p.open("rb") as fh:
                desc = str(tomllib.load(fh).get("description", ""))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            desc = f"(unreadable: {exc})"
        out.append((p.stem, desc))
    return out


def _set_dotted(d: dict, key: str, value: Any) -> None:
    """Set ``d["a"]["b"] = value`` for ``key = "a.b"``; ``value = None`` removes the key."""
    parts = key.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
    if value is None:
        d.pop(parts[-1], None)
    else:
        d[parts[-1]] = value


def _display(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        try:
            return str(Path("scenarios") / path.resolve().relative_to(SCENARIO_DIR))
        except ValueError:
            return str(path)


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
    if not path.is_file():
        names = ", ".join(n for n, _ in list_scenarios())
        raise ScenarioError(f"{where}: no such scenario file (shipped: {names})")
    try:
        with path.open("rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML: {exc}") from exc
    raw = copy.deepcopy(raw)
    for k, v in (overrides or {}).items():
        _set_dotted(raw, k, v)
    return _build(raw, path, where)


def _build(raw: dict, path: Path, where: str) -> Scenario:
    rd = _Reader(where)
    known = {"description", "robot", "seed", "targets", "start", "task", "target_motion", "perturbations", "camera"}
    known |= {"arm", "cart", "scene", "vision", "render", "record"}  # sections owned by robot plants / vision
    unknown = set(raw) - known
    if unknown:
        raise rd.fail(sorted(unknown)[0], f"unknown top-level key (known: {', '.join(sorted(known))})")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise rd.fail("description", f"expected a string, got {_show(description)}")
    robot = raw.get("robot", "ideal")
    if not isinstance(robot, str) or not robot:
        raise rd.fail("robot", f"expected a robot name ({', '.join(ROBOTS_KNOWN)}), got {_show(robot)}")
    seed = rd.integer(raw, "seed", "seed", default=0)

    entries = raw.get("targets")
    if not isinstance(entries, list) or not entries or not all(isinstance(e, Mapping) for e in entries):
        raise rd.fail("targets", f"expected one or more [[targets]] tables, got {_show(entries)}")
    targets: list[Feature] = []
    for i, e in enumerate(entries):
        targets += _targets(rd, e, f"targets[{i}]")
    features = FeatureSet(targets)

    start = rd.table(raw, "start", "start", required=True)
    start_cMo = rd.pose(start, "cMo", "start.cMo")

    task = rd.required_table(raw, "task", "task")
    desired = rd.required_table(task, "desired", "task.desired")
    desired_cMo = None
    terms_cMo = start_cMo
    if ("cMo" in desired) == ("s" in desired):
        raise rd.fail("task.desired", "expected exactly one of {cMo = {...}} or {s = [...]}")
    try:
        if "cMo" in desired:
            desired_cMo = rd.pose(desired, "cMo", "task.desired.cMo")
            features.set_desired_pose(desired_cMo)
        else:
            features.set_desired(rd.vector(desired, "s", "task.desired.s", n=features.size))
            if "terms_cMo" in desired:
                terms_cMo = rd.pose(desired, "terms_cMo", "task.desired.terms_cMo")
    except ValueError as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise rd.fail("task.desired", str(exc)) from exc

    lam = rd.number(task, "lambda", "task.lambda", default=1.0, positive=True)
    interaction = rd.choice(task, "interaction", "task.interaction", INTERACTION_MODES, default="desired")
    dt = rd.number(task, "dt", "task.dt", default=0.04, positive=True)
    st = rd.table(task, "stop", "task.stop") or {}
    stop = Stop(
        error_sq_below=rd.number(st, "error_sq_below", "task.stop.error_sq_below", default=1e-9, nonneg=True),
        max_iterations=rd.integer(st, "max_iterations", "task.stop.max_iterations", default=2000, minimum=1),
        at_convergence=bool(st.get("at_convergence", True)),
        diverge_above=rd.number(st, "diverge_above", "task.stop.diverge_above", default=1e3, positive=True),
    )
    if not isinstance(st.get("at_convergence", True), bool):
        raise rd.fail("task.stop.at_convergence", f"expected true or false, got {_show(st['at_convergence'])}")

    fixed = task.get("fixed", [])
    if not isinstance(fixed, list) or any(f not in DOF_NAMES for f in fixed) or len(set(fixed)) == 6:
        raise rd.fail("task.fixed", f"expected a list of DOF names among {', '.join(DOF_NAMES)}, got {_show(fixed)}")

    secondary = _secondary(rd, task)
    limits = _limits(rd, task)
    feedforward = _feedforward(rd, task)
    target_motion = _target_motion(rd, raw)
    camera = _camera(rd, raw)
    perturbations = _perturbations(rd, raw, camera)

    return Scenario(
        name=path.stem,
        path=path,
        description=description,
        robot=robot,
        seed=seed,
        targets=targets,
        features=features,
        start_cMo=start_cMo,
        desired_cMo=desired_cMo,
        lam=lam,
        interaction=interaction,
        dt=dt,
        stop=stop,
        fixed=tuple(fixed),
        secondary=secondary,
        limits=limits,
        target_motion=target_motion,
        feedforward=feedforward,
        perturbations=perturbations,
        camera=camera,
        raw=raw,
        _terms_cMo=terms_cMo,
    )


def _secondary(rd: _Reader, task: Mapping) -> dict[str, Any] | None:
    sec = rd.table(task, "secondary", "task.secondary")
    if sec is None:
        return None
    kind = rd.choice(sec, "type", "task.secondary.type", ("trajectory", "screw", "kernel"))
    if kind == "trajectory":
        V = rd.vector(sec, "velocity", "task.secondary.velocity", n=6)
        beta = sec.get("beta", "auto")
        if beta != "auto":
            beta = rd.vector(sec, "beta", "task.secondary.beta", n=6)
            if (beta < 0).any():
                raise rd.fail("task.secondary.beta", f"expected non-negative weights, got {_show(sec['beta'])}")
        return {"type": kind, "velocity": V, "beta": beta}
    speed = rd.number(sec, "speed", "task.secondary.speed", default=1.0)
    if kind == "screw":
        screw = rd.vector(sec, "screw", "task.secondary.screw", n=6)
        at = rd.vector(sec, "at", "task.secondary.at", default=np.zeros(3))
        return {"type": kind, "screw": screw, "at": at, "speed": speed}
    return {"type": kind, "index": rd.integer(sec, "index", "task.secondary.index", default=0), "speed": speed}


def _limits(rd: _Reader, task: Mapping) -> dict[str, Any] | None:
    lim = rd.table(task, "limits", "task.limits")
    if lim is None:
        return None
    mode = rd.choice(lim, "mode", "task.limits.mode", ("clip", "scale"), default="scale")
    vmax = rd.vector(lim, "max", "task.limits.max", n=6)
    if not (vmax > 0).all():
        raise rd.fail("task.limits.max", f"expected 6 positive numbers, got {_show(lim['max'])}")
    return {"mode": mode, "max": vmax}


def _feedforward(rd: _Reader, task: Mapping) -> dict[str, Any] | None:
    ff = rd.table(task, "feedforward", "task.feedforward")
    if ff is None:
        return None
    filters = ("none", "raw", "abg", "kalman")
    out: dict[str, Any] = {"filter": rd.choice(ff, "filter", "task.feedforward.filter", filters)}
    for key, default in (("alpha", 0.5), ("beta", 0.2), ("gamma", 0.02)):
        out[key] = rd.number(ff, key, f"task.feedforward.{key}", default=default, nonneg=True)
    out["process_noise"] = rd.number(ff, "process_noise", "task.feedforward.process_noise", default=1.0, positive=True)
    out["measurement_noise"] = rd.number(
        ff, "measurement_noise", "task.feedforward.measurement_noise", default=1e-6, positive=True
    )
    return out


def _target_motion(rd: _Reader, raw: Mapping) -> dict[str, Any] | None:
    tm = rd.table(raw, "target_motion", "target_motion")
    if tm is None:
        return None
    law = rd.choice(tm, "law", "target_motion.law", ("constant", "sinusoid"))
    if law == "constant":
        return {"law": law, "velocity": rd.vector(tm, "velocity", "target_motion.velocity", n=6)}
    return {
        "law": law,
        "amplitude": rd.vector(tm, "amplitude", "target_motion.amplitude", n=6),
        "frequency": rd.number(tm, "frequency", "target_motion.frequency", positive=True),
    }


def _camera(rd: _Reader, raw: Mapping) -> dict[str, Any] | None:
    cam = rd.table(raw, "camera", "camera")
    if cam is None:
        return None
    for key in ("width", "height"):
        if key in cam:
            rd.integer(cam, key, f"camera.{key}", minimum=1)
    if "fovy_deg" in cam:
        f = rd.number(cam, "fovy_deg", "camera.fovy_deg")
        if not 0.0 < f < 180.0:
            raise rd.fail("camera.fovy_deg", f"expected a number in (0, 180), got {_show(cam['fovy_deg'])}")
    if "check_fov" in cam and not isinstance(cam["check_fov"], bool):
        raise rd.fail("camera.check_fov", f"expected true or false, got {_show(cam['check_fov'])}")
    return cam


def _perturbations(rd: _Reader, raw: Mapping, camera: Mapping | None) -> dict[str, Any]:
    pt = rd.table(raw, "perturbations", "perturbations") or {}
    out = {
        "noise_px": rd.number(pt, "noise_px", "perturbations.noise_px", default=0.0, nonneg=True),
        "focal_scale": rd.number(pt, "focal_scale", "perturbations.focal_scale", default=1.0, positive=True),
        "latency_frames": rd.integer(pt, "latency_frames", "perturbations.latency_frames", default=0),
    }
    needs = out["noise_px"] > 0 or out["focal_scale"] != 1.0
    if needs and (camera is None or not {"width", "height", "fovy_deg"} <= set(camera)):
        raise rd.fail("perturbations", "image noise and intrinsics errors need a [camera] with width, height, fovy_deg")
    return out
