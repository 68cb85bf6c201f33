"""Adding a feature type is its module in features/ and its test, nothing else (docs/feature-types.md): a copy of
the package gains a point's polar coordinates in one new file, and a scenario runs it on the ideal camera, recorded
and reported, in a subprocess that imports the copy."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from vservo_sim.app import cli
from vservo_sim.scenario.scenario import SCENARIO_DIR

PKG = Path(__file__).resolve().parents[1] / "vservo_sim"

#: The new type's module, written as a user would: its class, then (in its own block) its scenario-file target.
#: Its labels, (rho, theta), are a line's: it must still be drawn as the point it is.
POLAR = '''
"""A point's polar image coordinates ``(rho, theta)``: ``X = rho cos(theta)``, ``Y = rho sin(theta)``."""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from ..values import Vec3
from .base import DegenerateGeometryError, Feature
from .point import Point, point_interaction
from .shapes import ImagePoint, ImageShape, Solid, SolidPoint, xyz
from .target import TargetModel


class PolarPoint(Feature):
    """A point of the object frame seen as ``(rho, theta)`` of its image (X, Y) (Eq. 4 in polar form)."""

    kind: ClassVar[str] = "polar_point"
    labels: ClassVar[tuple[str, ...]] = ("rho", "theta")
    angles: ClassVar[tuple[bool, ...]] = (False, True)
    dims: ClassVar[tuple[int, ...]] = (1, 0)

    def __init__(self, xyz) -> None:
        self.point = Point(xyz)

    def project(self, cMo: np.ndarray) -> np.ndarray:
        return self.from_measured(self.point.project(cMo))

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        return self.point.terms(cMo)

    def interaction_from(self, s: np.ndarray, *, z: float) -> np.ndarray:
        """d(rho, theta)/d(X, Y) times Eq. 5."""
        rho, theta = float(s[0]), float(s[1])
        c, si = math.cos(theta), math.sin(theta)
        J = np.array([[c, si], [-si / rho, c / rho]])
        return J @ point_interaction(rho * c, rho * si, z)

    def shift_principal_point(self, s: np.ndarray, dX: float, dY: float) -> np.ndarray:
        return self.from_measured(self.point.shift_principal_point(self.to_measured(s), dX, dY))

    def image_shapes(self, s: np.ndarray) -> list[ImageShape]:
        X, Y = self.to_measured(s)
        return [ImagePoint(float(X), float(Y))]

    def solids(self) -> list[Solid]:
        return [SolidPoint(xyz(self.point.xyz))]

    def measured(self) -> Feature:
        return self.point

    def from_measured(self, s_m: np.ndarray) -> np.ndarray:
        X, Y = float(s_m[0]), float(s_m[1])
        rho = math.hypot(X, Y)
        if not rho > 1e-12:
            raise DegenerateGeometryError("the point is on the optical axis: its polar angle is undefined")
        return np.array([rho, math.atan2(Y, X)])

    def to_measured(self, s: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
        return np.array([s[0] * math.cos(s[1]), s[0] * math.sin(s[1])])


# -- the scenario file's target: type = "polar_point" --------------------------------------------------------


class PolarPointTarget(TargetModel):
    type: Literal["polar_point"]
    points: list[Vec3] = Field(min_length=1, description="one polar point per entry (object frame, m)")

    def build(self) -> list[Feature]:
        return [PolarPoint(np.asarray(p)) for p in self.points]
'''

#: Its test, in the copy: the interaction matrix against finite differences.
POLAR_TEST = '''
from pathlib import Path

import numpy as np

import vservo_sim
from vservo_sim.features import numerical_interaction
from vservo_sim.features.polar import PolarPoint
from vservo_sim.geometry import pose


def test_the_copy_is_imported(pytestconfig):
    assert Path(vservo_sim.__file__).resolve().is_relative_to(Path(pytestconfig.rootpath).resolve())


def test_interaction_matches_finite_differences():
    rng = np.random.default_rng(7)
    f = PolarPoint([0.05, -0.03, 0.02])
    for _ in range(20):
        cMo = pose([*rng.uniform(-0.1, 0.1, 2), rng.uniform(0.6, 1.5)], rng.uniform(-20.0, 20.0, 3), degrees=True)
        np.testing.assert_allclose(f.interaction(cMo), numerical_interaction(f, cMo), rtol=1e-5, atol=1e-6)
'''
#: The command line, in a process that imports the copy and nothing of the new module before the scenario names it.
RUN = "import sys; from vservo_sim.app.cli import main; sys.exit(main(sys.argv[1:]))"


def _tree(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and "__pycache__" not in p.parts
    }


def test_a_new_feature_type_is_one_module_and_runs_in_a_scenario(tmp_path):
    """In a copy of the package, features/polar.py (the class and its target block) and its test are the only new
    files: its test passes (L against finite differences), and a scenario of type "polar_point" converges on the
    ideal camera, recorded, with each polar point drawn as one image point (its labels are a line's)."""
    from vservo_sim.report import read_run

    root = tmp_path / "copy"
    shutil.copytree(PKG, root / "vservo_sim", ignore=shutil.ignore_patterns("__pycache__"))
    before = _tree(root / "vservo_sim")
    (root / "vservo_sim" / "features" / "polar.py").write_text(textwrap.dedent(POLAR).lstrip())
    assert set(_tree(root / "vservo_sim")) - set(before) == {"features/polar.py"}
    assert all(_tree(root / "vservo_sim")[k] == v for k, v in before.items())
    (root / "tests").mkdir()
    (root / "tests" / "test_polar.py").write_text(POLAR_TEST)
    env = {**os.environ, "PYTHONPATH": str(root), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", str(root), str(root / "tests")],
        cwd=root, env=env, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0 and "2 passed" in proc.stdout, proc.stdout[-4000:] + proc.stderr[-2000:]

    scenario = tmp_path / "polar.toml"
    scenario.write_text((SCENARIO_DIR / "rigid.toml").read_text().replace('type = "points"', 'type = "polar_point"'))
    out, rrd = tmp_path / "out", tmp_path / "run.rrd"
    proc = subprocess.run(
        [sys.executable, "-c", RUN, "run", str(scenario), "--quiet", "--out", str(out), "--rrd", str(rrd)],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "converged" and summary["features"][:2] == ["polar_point0.rho", "polar_point0.theta"]
    data = read_run(rrd)
    for view in (data.start, data.end):
        strips, points = view.current
        assert strips == [] and len(points) == 4, (len(strips), len(points))


def test_without_its_module_the_type_is_a_schema_error_naming_the_known_types(tmp_path, capsys):
    """type = "polar_point" in this package (no such module): exit 2, one line naming every known type."""
    from vservo_sim.scenario.schema import TARGET_MODELS

    p = tmp_path / "polar.toml"
    p.write_text((SCENARIO_DIR / "rigid.toml").read_text().replace('type = "points"', 'type = "polar_point"'))
    assert cli.main(["run", str(p), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    known = ", ".join(m.type_name() for m in TARGET_MODELS)
    assert err.endswith(f'targets[0].type: expected one of {known}, got "polar_point"'), err
    assert len(err.splitlines()) == 1


@pytest.mark.parametrize("preset, kind", [("reduced", "point"), ("length", "sphere")])
def test_a_preset_of_another_type_is_refused_naming_every_preset(tmp_path, preset, kind):
    """features = "reduced" on a point (or "length" on a sphere): the error names each type's presets."""
    from vservo_sim.scenario.scenario import ScenarioError, load_scenario

    p = tmp_path / "bad.toml"
    target = {"point": 'type = "point"\npoint = [0.0, 0.0, 0.0]', "sphere": 'type = "sphere"\ncenter = [0.0, 0.0, 0.0]'
              "\nradius = 0.1"}[kind]
    rigid = (SCENARIO_DIR / "rigid.toml").read_text()
    old = 'type = "points"\npoints = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]'
    assert old in rigid
    p.write_text(rigid.replace(old, f'{target}\nfeatures = "{preset}"'))
    with pytest.raises(ScenarioError, match=rf"targets\[0\].features: unknown preset '{preset}' for a {kind} "
                       r"\(presets: length on a mesh, length on a segment, reduced on a sphere\)"):
        load_scenario(p)
