"""Fuzzing the scenario files: any edit of a shipped scenario either runs or is one line naming the file and the
key, with exit status 2. Never a traceback.

Mutations (hypothesis): a key renamed or deleted at any depth, a value replaced by another type, an extreme or
non-finite number, a whole file of random bytes. Each mutated file runs for three periods on the ideal camera
(``--ideal``), so the rendered plants are not built; their sections are still validated by the schema.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from toml_writer import dumps

from vservo_sim.app import cli
from vservo_sim.scenario.scenario import SCENARIO_DIR

SHIPPED = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
EXAMPLES = int(os.environ.get("VS_FUZZ_EXAMPLES", "120"))


def _paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path (dict keys and list indices) of a parsed document."""
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append((*prefix, k))
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            if isinstance(v, dict | list):
                out.append((*prefix, i))
                out += _paths(v, (*prefix, i))
    return out


def _parent(doc: Any, path: tuple) -> Any:
    for p in path[:-1]:
        doc = doc[p]
    return doc


VALUES = st.one_of(
    st.text(max_size=8),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e308, -1e308, 1e-308, 1e11, 0.0, float("inf"), float("nan")]),
    st.booleans(),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=7),
    st.lists(st.integers(min_value=-3, max_value=3), max_size=7),
    st.dictionaries(st.sampled_from(["t", "x", "type", "thetau_deg"]), st.integers(0, 3), max_size=2),
)


@st.composite
def mutated(draw) -> tuple[str, bytes]:
    name = draw(st.sampled_from(SHIPPED))
    if draw(st.integers(0, 19)) == 0:
        return name, draw(st.binary(min_size=1, max_size=200))
    doc = tomllib.loads((SCENARIO_DIR / f"{name}.toml").read_text())
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        path = draw(st.sampled_from(paths))
        parent = _parent(doc, path)
        key = path[-1]
        action = draw(st.sampled_from(["rename", "delete", "replace", "replace"]))
        if isinstance(key, int):
            action = "replace" if action == "rename" else action
        if action == "rename":
            new = draw(st.sampled_from([key + "s", key[:-1] or "x", key.upper(), key + "_", "x" + key]))
            parent[new] = parent.pop(key)
        elif action == "delete":
            del parent[key]
        else:
            parent[key] = draw(VALUES)
    return name, dumps(doc).encode()


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=mutated())
def test_a_mutated_scenario_runs_or_is_refused_in_one_line_naming_the_file(case, tmp_path_factory, capsys):
    """Each mutated file runs (exit 0 or 1) or exits 2 with one line that names the file; never a traceback."""
    name, text = case
    folder = tmp_path_factory.mktemp("fuzz")
    path = Path(folder) / f"{name}_mutated.toml"
    path.write_bytes(text)
    capsys.readouterr()
    rc = cli.main(["run", str(path), "--ideal", "--quiet", "--max-iter", "3", "--out", str(folder / "out")])
    err = capsys.readouterr().err
    assert rc in (0, 1, 2), rc
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("vservo-sim: "), err
        assert f"{name}_mutated.toml" in lines[0], err
    else:
        assert (folder / "out" / "summary.json").is_file()


@st.composite
def swollen(draw) -> tuple[str, bytes]:
    """A shipped scenario with one value wrapped in up to 5000 nested arrays or tables, or replaced by a list of up
    to 5000 numbers."""
    name = draw(st.sampled_from(SHIPPED))
    doc = tomllib.loads((SCENARIO_DIR / f"{name}.toml").read_text())
    path = draw(st.sampled_from(_paths(doc)))
    parent = _parent(doc, path)
    if draw(st.booleans()):
        parent[path[-1]] = [draw(st.floats(-1e3, 1e3))] * draw(st.integers(1, 5000))
        return name, dumps(doc).encode()
    marker = "__SWOLLEN__"
    parent[path[-1]] = marker
    depth = draw(st.integers(1, 5000) | st.sampled_from([40, 400, 5000]))  # hypothesis raises the recursion limit
    opener, closer = ("[", "]") if draw(st.booleans()) else ("{a = ", "}")
    text = dumps(doc).replace(f'"{marker}"', opener * depth + "1" + closer * depth)
    return name, text.encode()


@settings(max_examples=max(10, EXAMPLES // 4), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(case=swollen())
def test_a_deeply_nested_or_huge_value_is_refused_in_one_short_line(case, tmp_path_factory, capsys):
    """Any depth of nesting and any length of list: the run goes, or one line of at most MAX_MESSAGE characters
    names the file (never a RecursionError, never a dump of the value)."""
    name, text = case
    folder = tmp_path_factory.mktemp("swollen")
    path = Path(folder) / f"{name}_swollen.toml"
    path.write_bytes(text)
    capsys.readouterr()
    rc = cli.main(["run", str(path), "--ideal", "--quiet", "--max-iter", "3"])
    err = capsys.readouterr().err
    assert rc in (0, 1, 2), rc
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and f"{name}_swollen.toml" in lines[0], err
        assert len(lines[0]) <= cli.MAX_MESSAGE, lines[0][:300]
        assert not lines[0].endswith(" ..."), f"the message was cut by the CLI, not its value: {lines[0]}"
