"""The `vservo-sim linkage` command: scenarios, canonical examples, JSON, and errors that exit 2."""

import json

import pytest

from vservo_sim.app.cli import main
from vservo_sim.linkage import canonical

POINT_SCENARIO = """
description = "one point on the optical axis, omega_z fixed"
[[targets]]
type = "point"
point = [0.0, 0.0, 0.0]
[start]
cMo = { t = [0.05, 0.0, 1.2], thetau_deg = [0.0, 0.0, 0.0] }
[task]
desired = { cMo = { t = [0.0, 0.0, 1.0], thetau_deg = [0.0, 0.0, 0.0] } }
fixed = ["wz"]
"""


def run(capsys, *argv):
    rc = main(["linkage", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def point_scenario(tmp_path):
    p = tmp_path / "one_point.toml"
    p.write_text(POINT_SCENARIO)
    return p


def test_a_canonical_example_is_reported_in_words(capsys):
    """`linkage example:cylinder` prints the cylindrical linkage with its axis, and exits 0."""
    rc, out, _ = run(capsys, "example:cylinder")
    assert rc == 0
    assert "cylindrical linkage (class 2): translation along and rotation about the axis through (0, 0, 0.8)" in out


def test_an_example_name_without_a_scenario_of_that_name_is_the_example(capsys):
    """A name that is only a canonical example (wall-lines) is analysed with its allowed motions."""
    rc, out, _ = run(capsys, "wall-lines")
    assert rc == 0
    assert "prismatic linkage (class 1)" in out and "wz fixed" in out


def test_json_report_has_the_linkage_and_its_kernel(capsys):
    """`--json` prints one JSON document with the name, class, kernel and the kernel at the report point."""
    rc, out, _ = run(capsys, "example:sphere", "--json")
    data = json.loads(out)
    assert rc == 0
    assert (data["name"], data["class"], data["source"]) == ("spherical", 3, "example")
    assert data["at"] == [0.0, 0.0, 0.8] and len(data["kernel_at"]) == 3


def test_examples_lists_every_canonical_example(capsys):
    """`--examples` alone (no dummy argument) lists each example with the linkage it realises."""
    rc, out, _ = run(capsys, "--examples")
    assert rc == 0
    for name in canonical.names():
        assert name in out


def test_linkage_without_a_name_or_examples_is_a_usage_error(capsys):
    """`vservo-sim linkage` alone says what it needs and exits 2."""
    with pytest.raises(SystemExit) as exc:
        main(["linkage"])
    assert exc.value.code == 2 and "give a scenario or an example name, or --examples" in capsys.readouterr().err


def test_a_scenario_file_is_analysed_at_its_desired_pose_with_its_fixed_motions(capsys, point_scenario):
    """A scenario path gives L at s_d; its task.fixed restricts the kernel (a point with wz fixed: class 3)."""
    rc, out, _ = run(capsys, str(point_scenario), "--json")
    data = json.loads(out)
    assert rc == 0
    assert (data["source"], data["class"], data["allowed_dim"]) == ("scenario", 3, 5)


def test_an_unknown_name_exits_2_listing_the_valid_names(capsys):
    """An unknown WHAT prints one line naming it and the scenarios and examples, and exits 2."""
    rc, out, err = run(capsys, "no-such-task")
    assert rc == 2 and out == ""
    assert "no-such-task" in err and "examples: point, four-points" in err and "scenarios:" in err


def test_an_unknown_example_after_the_prefix_exits_2(capsys):
    """`example:NAME` with an unknown NAME exits 2 listing the examples."""
    rc, _, err = run(capsys, "example:nope")
    assert rc == 2 and "examples:" in err


def test_a_broken_scenario_file_exits_2_naming_the_file(capsys, tmp_path):
    """A scenario that does not validate exits 2 with the scenario's own error (file and key)."""
    bad = tmp_path / "bad.toml"
    bad.write_text(POINT_SCENARIO.replace('fixed = ["wz"]', 'fixed = ["spin"]'))
    rc, _, err = run(capsys, str(bad))
    assert rc == 2 and "bad.toml" in err and "task.fixed" in err
