"""The scenario schema: its JSON Schema for editors, and docs/scenarios.md generated from it."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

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
