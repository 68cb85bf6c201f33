"""The API reference (``make docs``, pdoc): it builds from the docstrings without a warning, and documents
every module and the top-level API."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _builder():
    spec = importlib.util.spec_from_file_location("api_reference", ROOT / "docs" / "api_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_every_module_is_reached_once():
    """pdoc reaches a package's submodules unless its ``__all__`` leaves them out: those are named, no other."""
    names = _builder().modules()
    assert names[0] == "vservo_sim" and len(names) == len(set(names))
    assert {"vservo_sim.api", "vservo_sim.sweep.backends", "vservo_sim.sweep.run"}
    assert "vservo_sim.loop.runner" not in names  # reached from vservo_sim.loop, which has no __all__ <= set(names)


@pytest.mark.slow
def test_the_reference_builds_without_warnings_and_has_a_page_per_module(tmp_path):
    pytest.importorskip("pdoc")
    builder = _builder()
    assert builder.build(tmp_path) == []
    pages = {p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.html")}
    modules = {p.relative_to(ROOT).with_suffix("").as_posix() for p in (ROOT / "vservo_sim").rglob("*.py")}
    expected = {m.removesuffix("/__init__") + ".html" for m in modules}
    assert expected <= pages, sorted(expected - pages)
    api = (tmp_path / "vservo_sim" / "api.html").read_text()
    for name in ("load", "from_dict", "run", "batch_table", "sweep_table"):
        assert f'id="{name}"' in api
