"""The scenario schema: its JSON Schema for editors, and docs/scenarios.md generated from it."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import pytest

from vservo_sim.app import cli
from vservo_sim.scenario.scenario import SCENARIO_DIR
from vservo_sim.scenario.schema import ScenarioFile, json_schema, key_paths, markdown_keys

DOCS = Path(__file__).resolve().parents[1] / "docs" / "scenarios.md"


def test_docs_key_reference_is_the_schema():
    """The key table of docs/scenarios.md is exactly what the schema generates (regenerate: make docs)."""
    text = DOCS.read_text()
    block = re.search(r"<!-- schema:begin -->\n(.*?)<!-- schema:end -->", text, re.S)
    assert block, "docs/scenarios.md lost its schema markers"
    assert block.group(1) == markdown_keys(), "docs/scenarios.md is stale: run `make docs`"


def test_every_key_of_the_docs_example_block_is_in_the_schema():
    """The annotated TOML example at the top of docs/scenarios.md uses only keys the schema declares."""
    example = re.search(r"## Keys\n\n```toml\n(.*?)```", DOCS.read_text(), re.S).group(1)
    declared = {k.split(" = ")[0].replace("[]", "") for k, _ in key_paths()}
    doc = tomllib.loads(example)

    def walk(d, prefix=""):
        for k, v in d.items():
            path = f"{prefix}{k}"
            assert path in declared, f"docs example key {path} is not in the schema"
            if isinstance(v, dict) and not path.endswith(("cMo", "desired", "stop")):
                walk(v, path + ".")
            if isinstance(v, list) and v and isinstance(v[0], dict):
                for item in v:
                    walk(item, path + ".")

    walk(doc)


def test_schema_command_prints_the_json_schema(capsys):
    """`vservo-sim schema` prints a JSON Schema that refuses unknown keys and names keys as TOML does."""
    assert cli.main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema == json_schema()
    assert schema["additionalProperties"] is False
    task = schema["$defs"]["Task"]
    assert "lambda" in task["properties"] and "lam" not in task["properties"]
    assert task["additionalProperties"] is False


def test_every_shipped_scenario_validates_against_the_schema():
    """The shipped files are valid (so the JSON Schema an editor uses accepts them too)."""
    for p in sorted(SCENARIO_DIR.glob("*.toml")):
        ScenarioFile.model_validate(tomllib.loads(p.read_text()))


def _error(data: dict) -> str:
    from pydantic import ValidationError

    from vservo_sim.scenario.schema import error_text

    try:
        ScenarioFile.model_validate(data)
    except ValidationError as exc:
        return error_text(exc, data)
    raise AssertionError("the data validated")


BASE = tomllib.loads((SCENARIO_DIR / "rigid.toml").read_text())
PHASE = {"name": "p", "type": "visual", "targets": BASE["targets"], "stop": {"duration": 1.0}}


def _with(**changes) -> dict:
    data = {**BASE, "task": {**BASE["task"]}}
    for key, value in changes.items():
        *path, last = key.split("__")
        node = data
        for part in path:
            node = node[part]
        node[last] = value
    return data


def _phased(**phase) -> dict:
    """The rigid scenario as one visual phase, with ``phase``'s keys changed."""
    data = {k: v for k, v in BASE.items() if k != "targets"}
    data["task"] = {k: v for k, v in BASE["task"].items() if k != "desired"}
    data["phases"] = [{**PHASE, **phase}]
    return data


@pytest.mark.parametrize(
    ("data", "where"),
    [
        (_with(targets=[{"type": "sphere", "center": [0, 0, 0], "radius": -1.0}]), "targets[0].radius"),
        (_with(task__secondary={"type": "kernel", "index": 9}), "task.secondary.index"),
        (_with(target_motion={"law": "sinusoid", "amplitude": [0] * 6, "frequency": 0}), "target_motion.frequency"),
        (_phased(metrics={"type": "edge", "point": [0, 0], "direction": [1, 0, 0]}), "phases[0].metrics.point"),
        (_phased(targets=[{"type": "point", "point": [0, 0]}]), "phases[0].targets[0].point"),
    ],
    ids=["targets", "secondary", "target_motion", "phases-metrics", "phases-targets"],
)
def test_an_error_under_a_tagged_union_names_the_key_path_without_the_tag(data, where):
    """pydantic puts the union member's tag in error locations (``targets.0.sphere.radius``); the message gives
    the file's own key path, at every tagged union of the schema, nested ones included."""
    assert _error(data).startswith(f"{where}: "), _error(data)


def test_every_tagged_union_of_the_schema_is_found():
    """The keys whose value is a tagged union are found by walking the models, a phase's own included."""
    from vservo_sim.scenario.schema.errors import _UNION_KEYS

    assert _UNION_KEYS == {"targets", "secondary", "target_motion", "phases", "metrics"}


@pytest.mark.parametrize("robot", ["ur5", "arm", "cart"])
def test_a_robots_table_is_refused_for_another_robot(robot):
    """Each robot's table is read by its robots only ([arm]: "ur5" and "arm"; robot = "ideal" may keep it, as
    --ideal does)."""
    from vservo_sim.scenario.schema import ROBOT_TABLE

    for other in ROBOT_TABLE:
        if other.section is None:
            continue
        readers = [o.name for o in ROBOT_TABLE if o.section == other.section]
        data = _with(robot=robot, **{other.section: {}})
        if robot in readers:
            ScenarioFile.model_validate(data)
            ScenarioFile.model_validate({**data, "robot": "ideal"})
        else:
            shown = " or ".join(f'"{r}"' for r in readers)
            assert _error(data) == (f"[{other.section}] is read only by robot = {shown}, and this scenario "
                                    f'has robot = "{robot}"'), _error(data)
