"""Scenario files: what they build, and the errors that name the file and the key."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from vservo_sim.features.segment import Segment
from vservo_sim.geometry import pose
from vservo_sim.scenario.scenario import SCENARIO_DIR, ScenarioError, SelectedFeature, list_scenarios, load_scenario

MINIMAL = """
robot = "ideal"
[[targets]]
type = "point"
point = [0.0, 0.0, 0.0]
[start]
cMo = { t = [0.1, 0.0, 1.0] }
[task]
desired = { s = [0.0, 0.0] }
"""


def write(tmp_path: Path, text: str, name: str = "x.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("name", [p.stem for p in sorted(SCENARIO_DIR.glob("*.toml"))])
def test_every_shipped_scenario_loads_with_a_description(name):
    """Each file in scenarios/ validates and says what it is."""
    sc = load_scenario(name)
    assert sc.description
    if sc.phases is None:
        assert sc.features.s_d is not None and sc.L_desired().shape == (sc.features.size, 6)
    else:
        assert all(p.features.size for p in sc.phases if p.kind == "visual")


def test_list_scenarios_gives_name_and_description():
    """list_scenarios reads each file's description."""
    names = dict(list_scenarios())
    assert {"cylinder", "sphere", "rigid", "camera_retreat"} <= set(names)
    assert all(names.values())


def test_desired_pose_sets_s_d_to_its_projection():
    """desired = {cMo = ...} gives s_d = project(cdMo) and L_desired = L(cdMo)."""
    sc = load_scenario("rigid")
    np.testing.assert_allclose(sc.s_d, sc.features.project(sc.desired_cMo))
    np.testing.assert_allclose(sc.L_desired(), sc.features.interaction(sc.desired_cMo))


def test_desired_s_takes_the_3d_terms_of_the_start_pose(tmp_path):
    """desired = {s = ...}: L at s_d uses the depth at the start pose (documented)."""
    sc = load_scenario(write(tmp_path, MINIMAL))
    assert sc.desired_cMo is None
    L = sc.L_desired()
    assert L[0, 0] == pytest.approx(-1.0 / 1.0)  # -1/z with z = 1 at the start
    np.testing.assert_allclose(L[:, 2], 0)  # X = Y = 0


def test_bad_lambda_names_file_key_and_value(tmp_path):
    """The message reads `<file>: task.lambda: expected a positive number, got "fast"`."""
    p = write(tmp_path, MINIMAL.replace("[task]", '[task]\nlambda = "fast"'))
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    assert str(exc.value).endswith('x.toml: task.lambda: expected a positive number (at most 1000), got "fast"')


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (('type = "point"', 'type = "torus"'), "targets[0].type"),
        (("point = [0.0, 0.0, 0.0]", "point = [0.0, 0.0]"), "targets[0].point"),
        (("cMo = { t = [0.1, 0.0, 1.0] }", "cMo = { t = [0.1, 0.0, 1.0], rpy = [0, 0, 0] }"), "start.cMo.rpy"),
        (("desired = { s = [0.0, 0.0] }", "desired = { s = [0.0] }"), "task.desired.s"),
        (("[task]", '[task]\ninteraction = "best"'), "task.interaction"),
        (("[task]", "[task]\ndt = -0.1"), "task.dt"),
        (("[task]", '[task]\nfixed = ["wq"]'), "task.fixed[0]"),
        (('robot = "ideal"', 'robot = "ideal"\nseed = 1.5'), "seed"),
        (('robot = "ideal"', 'robot = "ideal"\n[camera]\nwidth = 0'), "camera.width"),
        (('robot = "ideal"', 'robot = "ideal"\n[camera]\nfovy_deg = 200'), "camera.fovy_deg"),
        (('robot = "ideal"', 'robot = "ideal"\n[camera]\ncheck_fov = "yes"'), "camera.check_fov"),
    ],
)
def test_invalid_values_name_their_key(tmp_path, edit, key):
    """Each invalid value raises ScenarioError naming the file and the dotted key."""
    p = write(tmp_path, MINIMAL.replace(*edit))
    with pytest.raises(ScenarioError, match=r"x\.toml: " + re.escape(key) + ":"):
        load_scenario(p)


def test_missing_file_lists_the_shipped_scenarios():
    """An unknown name says so and lists what exists."""
    with pytest.raises(ScenarioError, match="no such scenario.*cylinder"):
        load_scenario("no_such_thing")


def test_broken_toml_is_a_scenario_error(tmp_path):
    """A syntax error is reported as a ScenarioError naming the file."""
    with pytest.raises(ScenarioError, match="x.toml: not valid TOML"):
        load_scenario(write(tmp_path, "robot = "))


def test_fixed_dofs_give_the_allowed_basis():
    """task.fixed = ["wz"] leaves a 6x5 basis without the wz axis."""
    sc = load_scenario("rigid", {"task.fixed": ["wz"]})
    np.testing.assert_array_equal(sc.allowed, np.eye(6)[:, :5])
    assert load_scenario("rigid").allowed is None


def test_overrides_set_and_remove_keys():
    """Dotted overrides replace values before validation; None removes a key."""
    sc = load_scenario("tracking", {"task.interaction": "current", "target_motion": None})
    assert sc.interaction == "current" and sc.target_motion is None


def test_length_selection_keeps_the_segment_length_row():
    """features = "length" keeps l and its interaction row (Eq. 37) from the full segment."""
    sc = load_scenario("plane")
    f = sc.features.features[0]
    assert isinstance(f, SelectedFeature) and f.labels == ("l",)
    seg = Segment([-0.2, -0.11547, 0.0], [0.2, -0.11547, 0.0])
    cMo = pose([0.05, 0.02, 1.1], [0.1, -0.05, 0.2])
    np.testing.assert_allclose(f.project(cMo), seg.project(cMo)[2:3])
    np.testing.assert_allclose(f.interaction(cMo), seg.interaction(cMo)[2:3])


def test_reduced_sphere_features():
    """features = "reduced" gives the sphere's (Xc, Yc, mu) of 3.2.6."""
    sc = load_scenario("sphere")
    assert sc.features.labels == ["sphere0.Xc", "sphere0.Yc", "sphere0.mu"]


def test_robot_sections_are_validated_objects():
    """Sections for robot plants ([arm], [camera]) are typed objects the plants read, not raw dicts."""
    sc = load_scenario("cylinder", {"arm.q0": [0.0] * 6, "camera.width": 320})
    assert sc.section("arm").q0 == [0.0] * 6 and sc.camera.width == 320 and sc.section("arm").scene == "ur5_cylinder"


def test_a_shipped_scenario_of_a_subfolder_is_named_by_its_folder_and_stem(tmp_path, monkeypatch):
    """`robots/panda_cylinder` is scenarios/robots/panda_cylinder.toml wherever the command runs; a folder path that
    names no shipped scenario stays a path (and is refused as missing, naming it)."""
    from vservo_sim.scenario.scenario import list_scenarios, scenario_path

    monkeypatch.chdir(tmp_path)
    assert scenario_path("robots/panda_cylinder") == SCENARIO_DIR / "robots" / "panda_cylinder.toml"
    assert load_scenario("robots/z1_sphere").name == "z1_sphere"
    assert ("robots/so100_cylinder" in dict(list_scenarios("robots")))
    assert scenario_path("mine/task") == Path("mine/task")
    with pytest.raises(ScenarioError, match="mine/task"):
        load_scenario("mine/task")
