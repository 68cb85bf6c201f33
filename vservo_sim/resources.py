"""Where the shipped data lives: the scenarios and the MuJoCo models (robots, scenes, meshes). The one home of
every data lookup: nothing else finds data from ``__file__`` or the current folder.

Both are found through :mod:`importlib.resources` from the package. In an installed wheel they are package
data, ``vservo_sim/_data/scenarios`` and ``vservo_sim/_data/models`` (pyproject.toml maps the repository's
top-level ``scenarios/`` and ``models/`` there at build time); in a checkout (the source tree on the path, or an
editable install) there is no ``_data``, and they are those top-level folders beside the package.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__all__ = ["data_dir", "SCENARIO_DIR", "MODELS_DIR", "SCENES_DIR"]

#: The folders of shipped data, by their name in the repository (and under ``vservo_sim/_data`` in a wheel).
DATA = ("scenarios", "models")


def data_dir(name: str) -> Path:
    """The folder of shipped data ``name`` (one of :data:`DATA`): the package's ``_data/<name>`` where the
    package was installed from a wheel, else the checkout's top-level ``<name>/``.

    Raises:
        ValueError: ``name`` is not one of :data:`DATA`.
        RuntimeError: the package is not on a file system (a zip), where MuJoCo cannot read its models.
    """
    if name not in DATA:
        raise ValueError(f"no shipped data {name!r} (known: {', '.join(DATA)})")
    package = files("vservo_sim")
    if not isinstance(package, Path):
        raise RuntimeError(f"vservo_sim is not installed on a file system ({package}): its data cannot be read")
    installed = package / "_data" / name
    return installed if installed.is_dir() else package.parent / name


#: The shipped scenarios (``*.toml``).
SCENARIO_DIR = data_dir("scenarios")
#: The MuJoCo models: robot MJCF files with their meshes, and the scenes (``scenes/*.xml``) that include them.
MODELS_DIR = data_dir("models")
#: The scene files.
SCENES_DIR = MODELS_DIR / "scenes"
