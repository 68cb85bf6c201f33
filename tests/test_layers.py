"""The package's layering: no import cycles (lazy imports included), and the math never imports a simulator."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "vservo_sim"
#: Modules of the math and control layers: they import no simulator, renderer, vision or recording library.
PURE = ("geometry", "features", "linkage", "control", "pinhole", "scenario", "loop")
SIMULATORS = ("mujoco", "cv2", "rerun")


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> tuple[set[str], set[str]]:
    """(vservo_sim modules, other top-level packages) that ``path`` imports anywhere (lazy imports included)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    inner, outer = set(), set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                (inner if a.name.startswith("vservo_sim") else outer).add(a.name.split(".")[0] if not
                                                                          a.name.startswith("vservo_sim") else a.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not mod.startswith("vservo_sim"):
                outer.add(mod.split(".")[0])
                continue
            for a in node.names:  # `from . import scenario` imports a module, `from .x import f` the module x
                sub = f"{mod}.{a.name}"
                inner.add(sub if (PKG.parent / (sub.replace(".", "/") + ".py")).is_file()
                          or (PKG.parent / sub.replace(".", "/")).is_dir() else mod)
    inner.discard(name)
    return inner, outer


GRAPH = {_module_name(p): _imports(p) for p in sorted(PKG.rglob("*.py"))}


def _cycles() -> list[list[str]]:
    edges = {m: {d for d in deps if d in GRAPH} for m, (deps, _) in GRAPH.items()}
    # a package's __init__ re-exporting its own modules is not a cycle with them
    for m in edges:
        edges[m] = {d for d in edges[m] if not d.startswith(m + ".") or not (PKG.parent / m.replace(".", "/")).is_dir()}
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
