"""Fuzzing the scenario files: any edit of a shipped scenario either runs or is one line naming the file and the
key, with exit status 2. Never a traceback. The same for ``sweep``'s arguments and for a sweep folder tampered
with before ``--resume`` (which must then give the untouched table or refuse).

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


# --- sweep arguments and tampered --resume folders ----------------------------------------------------------------

SWEEP_EXAMPLES = max(EXAMPLES // 3, 10)
_NUMBERS = st.one_of(
    st.sampled_from(["0", "1", "-1", "0.5", "10", "160", "nan", "inf", "-inf", "1e10", "-1e308", "abc", "", "2.5"]),
    st.integers(-3, 3).map(str),
)
_CHOICES = st.sampled_from(["desired", "current", "mean", "inverse", "", "0"])


@st.composite
def sweep_entry(draw) -> tuple[str, str]:
    """One ``--grid`` or ``--samples`` entry: a known parameter (mostly) with a range or a list, good or bad."""
    from vservo_sim.sweep.spec import PARAMS

    flag = draw(st.sampled_from(["--grid", "--samples"]))
    name = draw(st.sampled_from([*PARAMS, *PARAMS, "speed", ""]))
    vals = _CHOICES if name == "interaction" else _NUMBERS
    form = draw(st.sampled_from(["range", "list", "list"]))
    if form == "range":
        parts = [draw(vals), draw(vals)]
        if flag == "--grid" or draw(st.booleans()):
            parts.append(draw(st.sampled_from(["1", "2", "3", "0", "-1", "2.5", "1e10", "x"])))
        spec = ":".join(parts)
    else:
        spec = ",".join(draw(st.lists(vals, min_size=0, max_size=3)))
    return flag, f"{name}={spec}"


@st.composite
def sweep_argv(draw) -> list[str]:
    argv: list[str] = []
    for flag, entry in draw(st.lists(sweep_entry(), min_size=0, max_size=2)):
        argv += [flag, entry]
    for flag, choices in (("--count", ["1", "3", "0", "-1", "2000000000"]),
                          ("--sample-seed", ["0", "7", "-1", str(2**64)]),
                          ("--max-iter", ["3", "0", "-5", "10000000"]),
                          ("--chunk", ["1", "2", "0", "-3"])):
        if flag == "--max-iter" or draw(st.booleans()):
            argv += [flag, draw(st.sampled_from(choices))]
    return argv


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@settings(max_examples=SWEEP_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(argv=sweep_argv())
def test_sweep_arguments_run_or_are_refused_in_one_line(argv, tmp_path_factory, capsys):
    """Any mix of sweep entries and counts: a whole table with each run once (exit 0), or one line and exit 2
    that leaves no --out behind. Never a traceback."""
    import json

    import pyarrow.parquet as pq

    out = tmp_path_factory.mktemp("sweepfuzz") / "out"
    capsys.readouterr()
    rc = cli.main(["sweep", "rigid", *argv, "--workers", "1", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc in (0, 2), (rc, err)
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("vservo-sim: "), err
        assert not out.exists(), argv
    else:
        summary = json.loads((out / "summary.json").read_text())
        assert pq.read_table(out / "runs.parquet")["run"].to_pylist() == list(range(summary["runs"]))


_RESUME = ["sweep", "rigid", "--grid", "roll_deg=0:160:5", "--grid", "interaction=desired,current", "--chunk", "2",
           "--max-iter", "40", "--workers", "1", "--quiet"]
_PART_NAMES = [f"parts/chunk-{i:05d}.parquet" for i in range(5)]
_NAMES = [*_PART_NAMES, "parts/chunk-00001.parquet.tmp", "parts/.chunk-00002.parquet.x.tmp",
          "parts/chunk-00009.parquet", "parts/chunk-7.parquet", "parts/notes.txt", "sweep.json", "runs.parquet",
          "summary.json", "domain.png", ".vservo-sim.lock"]


@pytest.fixture(scope="module")
def finished_sweep(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("resumefuzz") / "done"
    assert cli.main([*_RESUME, "--out", str(out)]) == 0
    return out


@st.composite
def tampering(draw) -> list[tuple]:
    """1 to 3 edits of a finished sweep folder: a part cut, flipped, copied over another, deleted, renamed; a
    link or a stray file planted; sweep.json rewritten."""
    ops = []
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["cut", "flip", "copy", "delete", "rename", "link", "stray", "settings"]))
        part = draw(st.sampled_from(_PART_NAMES))
        if op == "cut":
            ops.append((op, part, draw(st.floats(0.0, 0.99))))
        elif op == "flip":
            ops.append((op, part, draw(st.floats(0.0, 0.999)), draw(st.integers(0, 7))))
        elif op in ("copy", "rename", "link", "stray"):
            ops.append((op, part, draw(st.sampled_from(_NAMES))))
        elif op == "delete":
            ops.append((op, part))
        else:
            ops.append((op, draw(st.one_of(st.binary(max_size=40),
                                           st.sampled_from([b"{}", b"[]", b'{"runs": 11}', b"null"])))))
    return ops


def _tamper(folder: Path, ops: list[tuple], victim: Path) -> None:
    import shutil

    for op, *a in ops:
        src = folder / a[0] if op != "settings" else folder / "sweep.json"
        if op in ("cut", "flip", "copy", "rename") and (src.is_symlink() or not src.is_file()):
            continue
        if op == "cut":
            data = src.read_bytes()
            src.write_bytes(data[: int(a[1] * len(data))])
        elif op == "flip":
            data = bytearray(src.read_bytes())
            if data:
                data[int(a[1] * len(data))] ^= 1 << a[2]
                src.write_bytes(bytes(data))
        elif op == "delete":
            src.unlink(missing_ok=True)
        elif op in ("copy", "rename", "link", "stray"):
            dst = folder / a[1]
            if dst.is_dir() and not dst.is_symlink():
                continue
            dst.unlink(missing_ok=True)
            if op == "copy" and src != dst:
                shutil.copy(src, dst)
            elif op == "rename" and src != dst:
                src.rename(dst)
            elif op == "link":
                dst.symlink_to(victim)
            elif op == "stray":
                dst.write_bytes(b"not ours\n")
        elif not src.is_symlink():  # a link planted by an earlier edit is not written through by this one
            src.write_bytes(a[0])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@settings(max_examples=SWEEP_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=tampering())
def test_a_tampered_sweep_folder_resumes_to_the_same_table_or_is_refused(ops, finished_sweep, tmp_path_factory,
                                                                          capsys):
    """After any edits of its folder, --resume gives the untouched sweep's table (missing chunks run again) or
    exits 2 in one line; a planted link's target is never written."""
    import shutil

    import pyarrow.parquet as pq

    base = tmp_path_factory.mktemp("tampered")
    folder = Path(shutil.copytree(finished_sweep, base / "out", symlinks=True))
    victim = base / "victim.txt"
    victim.write_bytes(b"precious\n")
    _tamper(folder, ops, victim)
    capsys.readouterr()
    rc = cli.main([*_RESUME, "--out", str(folder), "--resume"])
    err = capsys.readouterr().err
    assert victim.read_bytes() == b"precious\n", ops
    assert rc in (0, 2), (rc, err)
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("vservo-sim: "), err
    else:
        assert pq.read_table(folder / "runs.parquet").equals(pq.read_table(finished_sweep / "runs.parquet")), ops
