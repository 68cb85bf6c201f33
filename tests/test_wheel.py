"""The package installs anywhere: the wheel holds the shipped data (scenarios, MJCF models, scenes, meshes), and
installed from it into a fresh environment, without the checkout on the path, the command lists and runs the
shipped scenarios from an empty folder."""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from vservo_sim import resources

ROOT = Path(__file__).resolve().parents[1]
#: What the wheel is built from (an sdist's content).
SOURCES = ("pyproject.toml", "setup.py", "README.md", "LICENSE", "vservo_sim", "scenarios", "models")


def test_a_checkout_reads_the_data_in_its_top_level_folders():
    assert resources.SCENARIO_DIR == ROOT / "scenarios"
    assert resources.MODELS_DIR == ROOT / "models"
    assert (resources.SCENES_DIR / "ur5_cylinder.xml").is_file()
    with pytest.raises(ValueError, match="no shipped data 'golden'"):
        resources.data_dir("golden")


def _run(*cmd, **kw) -> subprocess.CompletedProcess:
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, **kw)
    assert out.returncode == 0, f"{cmd}: exit {out.returncode}\n{out.stdout}\n{out.stderr}"
    return out


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel, built from a copy of the sources (the build writes nothing into the checkout)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in SOURCES:
        (shutil.copytree if (ROOT / name).is_dir() else shutil.copy2)(ROOT / name, src / name, **(
            {"ignore": ignore} if (ROOT / name).is_dir() else {}))
    _run(sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "--no-build-isolation", "--no-index",
         "-q", "-w", str(tmp / "dist"))
    (whl,) = (tmp / "dist").glob("vservo_sim-*.whl")
    return whl


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """A fresh virtual environment with the wheel installed; the dependencies are this interpreter's (a ``.pth``
    adds its site-packages after the environment's own, which hold the wheel's ``vservo_sim``)."""
    env = tmp_path_factory.mktemp("venv") / "env"
    _run(sys.executable, "-m", "venv", "--without-pip", str(env))
    py = env / "bin" / "python"
    _run(sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index", "-q", str(wheel))
    own = json.loads(_run(str(py), "-c", "import json, site; print(json.dumps(site.getsitepackages()))",
                          env=_clean_env()).stdout)[0]
    deps = [p for p in site.getsitepackages() if Path(p).is_dir()]
    Path(own, "_vservo_test_deps.pth").write_text("".join(f"import site; site.addsitedir({p!r})\n" for p in deps))
    return env


def _clean_env() -> dict[str, str]:
    """The environment without PYTHONPATH (a checkout on it would shadow the wheel)."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["MUJOCO_GL"] = os.environ.get("MUJOCO_GL", "egl")
    return env


@pytest.mark.slow
def test_the_wheel_holds_every_package_and_the_shipped_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    packages = {str(p.parent.relative_to(ROOT)) for p in (ROOT / "vservo_sim").rglob("__init__.py")}
    assert packages and {p for p in packages if f"{p}/__init__.py" not in names} == set()
    data = [p for top in resources.DATA for p in (ROOT / top).rglob("*")
            if p.suffix in (".toml", ".xml", ".stl") and "__pycache__" not in p.parts]
    assert {"scenarios/cylinder.toml", "models/scenes/ur5_cylinder.xml"} <= {str(p.relative_to(ROOT)) for p in data}
    assert [p for p in data if f"vservo_sim/_data/{p.relative_to(ROOT)}" not in names] == []
    assert [n for n in names if n.startswith("vservo_sim/_data/") and n.endswith(".py")] == []  # data only
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)


@pytest.mark.slow
def test_installed_from_the_wheel_the_command_lists_and_runs_from_an_empty_folder(venv, tmp_path):
    py, cmd, env = venv / "bin" / "python", str(venv / "bin" / "vservo-sim"), _clean_env()
    here = tmp_path / "empty"
    here.mkdir()
    ask = "import json, vservo_sim, vservo_sim.resources as r; print(json.dumps([vservo_sim.__file__, " \
          "str(r.SCENARIO_DIR), str(r.SCENES_DIR)]))"
    where = json.loads(_run(str(py), "-c", ask, cwd=here, env=env).stdout)
    assert all(Path(p).is_relative_to(venv) for p in where), f"not the wheel's: {where}"

    scenarios, on_arms, arms = _run(cmd, "list", cwd=here, env=env).stdout.split("\n\n")
    listed = [line.split()[0] for line in scenarios.splitlines() if line.strip()]
    assert listed == sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    listed = [line.split()[0] for line in on_arms.splitlines()[1:] if line.strip()]
    assert listed == sorted(f"robots/{p.stem}" for p in (ROOT / "scenarios" / "robots").glob("*.toml"))
    assert any(line.split()[:3] == ["panda", "7", "joints"] for line in arms.splitlines())

    _run(cmd, "run", "cylinder", "--ideal", "--quiet", "--out", "ideal", cwd=here, env=env)
    ideal = json.loads((here / "ideal" / "summary.json").read_text())
    assert ideal["status"] == "converged" and Path(ideal["path"]).is_relative_to(venv)

    _run(cmd, "run", "cylinder", "--max-iter", "5", "--quiet", "--out", "rendered", "--rrd", "rendered/c.rrd",
         cwd=here, env=env)  # the recording too: its writer is a child process that imports the package
    rendered = json.loads((here / "rendered" / "summary.json").read_text())
    assert (rendered["robot"], rendered["iterations"], rendered["plant"]["scene"]) == ("ur5", 5, "ur5_cylinder")
    assert rendered["plant"]["extraction_error"]["frames"] == 6  # features from 6 rendered images
    assert "complete: yes" in _run(cmd, "replay", "rendered/c.rrd", cwd=here, env=env).stdout

    # an arm of example-robot-data, built at run time from its URDF, on a scenario shipped in the wheel
    _run(cmd, "run", "robots/panda_sphere", "--max-iter", "3", "--quiet", "--out", "panda", cwd=here, env=env)
    assert json.loads((here / "panda" / "summary.json").read_text())["iterations"] == 3

    # the README's Python section, as a notebook would run it: the top-level API of the installed package
    api = ("import json, vservo_sim as vs; sc = vs.load('rigid').replace({'task.stop.max_iterations': 30}); "
           "r = vs.run(sc, ideal=True); "
           "print(json.dumps([r.labels[:2], list(r.s.shape), r.status]))")
    labels, shape, status = json.loads(_run(str(py), "-c", api, cwd=here, env=env).stdout)
    assert labels == ["point0.X", "point0.Y"] and shape == [31, 8] and status == "max_iterations"
    assert sorted(p.name for p in here.iterdir()) == ["ideal", "panda", "rendered"]
