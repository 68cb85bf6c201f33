"""examples/: each script runs to its end with few iterations and saves its figure (a notebook user's first
contact with the API: a broken example is a broken promise)."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: example -> the figure it saves
FIGURES = {
    "cylinder_interaction.py": "cylinder_interaction.png",
    "convergence_domain.py": "convergence_domain.png",
    "custom_secondary.py": "custom_secondary.png",
    "read_recording.py": "read_recording.png",
}


def test_every_example_is_run_here():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(FIGURES)


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n == "read_recording.py" else n for n in sorted(FIGURES)]
)
def test_an_example_runs_in_cells_and_saves_its_figure(name, tmp_path, monkeypatch):
    """Run as a script with a short iteration count (``VSERVO_EXAMPLES_ITERATIONS``, a 3 x 3 grid) into an
    output folder given as its argument; the figure is a PNG."""
    text = (EXAMPLES / name).read_text()
    assert text.startswith("# %% [markdown]") and text.count("\n# %%") >= 3  # notebook cells
    monkeypatch.setenv("VSERVO_EXAMPLES_ITERATIONS", "25")
    monkeypatch.setenv("VSERVO_EXAMPLES_GRID", "3")
    monkeypatch.setattr(sys, "argv", [str(EXAMPLES / name), str(tmp_path)])
    try:
        runpy.run_path(str(EXAMPLES / name), run_name="__main__")
    finally:
        plt.close("all")
    png = tmp_path / FIGURES[name]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
