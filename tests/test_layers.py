"""The package's layering: no import cycles (lazy imports included), and the math never imports a simulator."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "vservo_sim"
#: Modules of the math and control layers: they import no simulator, renderer, vision or recording library.
PURE = ("geometry", "features", "linkage", "control", "pinhole", "scenario", "loop")
SIMULATORS = ("mujoco", "cv2", "rerun")


def _module_name(path: Path, root: Path = PKG.parent) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, root: Path = PKG.parent, top: str = "vservo_sim") -> tuple[set[str], set[str]]:
    """(modules of package ``top``, other top-level packages) that ``path`` imports anywhere (lazy imports
    included); a package's ``__init__`` importing its own modules counts like any other import."""
    name = _module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    inner, outer = set(), set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                (inner if a.name.startswith(top) else outer).add(a.name.split(".")[0] if not
                                                                 a.name.startswith(top) else a.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not mod.startswith(top):
                outer.add(mod.split(".")[0])
                continue
            for a in node.names:  # `from . import scenario` imports a module, `from .x import f` the module x
                sub = f"{mod}.{a.name}"
                inner.add(sub if (root / (sub.replace(".", "/") + ".py")).is_file()
                          or (root / sub.replace(".", "/")).is_dir() else mod)
    inner.discard(name)
    return inner, outer


def _graph(package: Path) -> dict[str, tuple[set[str], set[str]]]:
    return {_module_name(p, package.parent): _imports(p, package.parent, package.name)
            for p in sorted(package.rglob("*.py"))}


GRAPH = _graph(PKG)


def _cycles(graph: dict[str, tuple[set[str], set[str]]] = GRAPH) -> list[list[str]]:
    """Every import cycle of ``graph``, edges from a package's ``__init__`` to its own modules included."""
    edges = {m: {d for d in deps if d in graph} for m, (deps, _) in graph.items()}
    out, state, stack = [], {}, []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(edges[m]):
            if state.get(d) == 1:
                out.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m)
    return out


def test_no_import_cycles():
    """No module imports, directly or through others, a module that imports it back."""
    assert _cycles() == []


def _fake_package(tmp_path: Path, files: dict[str, str]) -> Path:
    pkg = tmp_path / "fake"
    for rel, text in {"__init__.py": "", **files}.items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text(text)
    return pkg


def test_a_cycle_through_a_package_init_is_found(tmp_path):
    """A cycle that passes through a package's ``__init__`` (its re-export of its own module, as
    record/__init__ -> record.replay -> report/__init__ -> report.write -> record.replay once was) is found."""
    pkg = _fake_package(tmp_path, {
        "low/__init__.py": "from .reader import read\n",
        "low/reader.py": "def read():\n    from ..high import render\n    return render\n",
        "high/__init__.py": "from .draw import render\n",
        "high/draw.py": "from ..low.reader import read\n\ndef render():\n    return read\n",
    })  # fmt: skip
    cycles = _cycles(_graph(pkg))
    assert cycles and {"fake.high", "fake.high.draw", "fake.low.reader"} <= set(cycles[0])


def test_a_package_init_importing_its_modules_alone_is_no_cycle(tmp_path):
    """The same packages without the lazy import back: no cycle (the test does not just fail on any
    ``__init__``)."""
    pkg = _fake_package(tmp_path, {
        "low/__init__.py": "from .reader import read\n",
        "low/reader.py": "def read():\n    return 1\n",
        "high/__init__.py": "from .draw import render\n",
        "high/draw.py": "from ..low.reader import read\n\ndef render():\n    return read\n",
    })  # fmt: skip
    assert _cycles(_graph(pkg)) == []


@pytest.mark.parametrize("module", PURE)
def test_math_and_control_import_no_simulator(module):
    """The maths (geometry, features, linkage, control, pinhole), the scenario layer and the loop never import
    MuJoCo, OpenCV or Rerun."""
    names = [m for m in GRAPH if m == f"vservo_sim.{module}" or m.startswith(f"vservo_sim.{module}.")]
    assert names
    for m in names:
        assert not (GRAPH[m][1] & set(SIMULATORS)), f"{m} imports {GRAPH[m][1] & set(SIMULATORS)}"


def test_library_code_raises_no_cli_error():
    """Only cli.py maps errors to exit statuses: no library module imports the CLI."""
    assert [m for m, (deps, _) in GRAPH.items() if "vservo_sim.app.cli" in deps and m != "vservo_sim.app.cli"] == []


def test_process_wide_settings_are_made_only_at_the_entry_point():
    """Environment variables and OpenCV's thread count are set in vservo_sim.app.process (called by the CLI), not
    as a side effect of importing a module or building an object."""
    offenders = []
    for p in sorted(PKG.rglob("*.py")):
        if p.name in ("process.py", "cli.py"):
            continue
        text = p.read_text()
        for needle in ("os.environ.setdefault", "os.environ[", "setNumThreads", "os.putenv"):
            if needle in text:
                offenders.append(f"{p.relative_to(PKG)}: {needle}")
    assert offenders == []


def test_the_file_primitives_sit_below_every_layer_that_writes():
    """vservo_sim.files imports no vservo_sim module but the errors, so the app, the report, the recording and
    the sweep can all write through it."""
    assert GRAPH["vservo_sim.files"][0] <= {"vservo_sim.errors"}


@pytest.mark.parametrize("layer", ["record", "report", "loop", "scenario", "sim", "vision"])
def test_no_layer_below_the_app_imports_it(layer):
    """The recording, the report, the loop, the scenario layer, the plants and the vision never import
    vservo_sim.app (a command's library parts live in their own layer), but for app.process: the settings made
    at an entry point, which the recording process is."""
    up = {m: sorted(d for d in deps if d.startswith("vservo_sim.app") and d != "vservo_sim.app.process")
          for m, (deps, _) in GRAPH.items() if m.startswith(f"vservo_sim.{layer}")}  # fmt: skip
    assert {m: d for m, d in up.items() if d} == {}
