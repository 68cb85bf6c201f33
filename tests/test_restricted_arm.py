"""Issue 19 §2 on a rendered arm: the five-joint so100 runs the cylinder task (rank 4), which its joints realise, and
refuses at the start a task of six DOF, naming the motion it lacks (§3.2.7's restricted configuration space met by
the robot)."""

from __future__ import annotations

import numpy as np

from vservo_sim.app import cli
from vservo_sim.loop.runner import run
from vservo_sim.resources import SCENARIO_DIR
from vservo_sim.scenario.scenario import load_scenario

SO100 = SCENARIO_DIR / "robots" / "so100_cylinder.toml"
SMALL = {"camera.width": 320, "camera.height": 240}


def test_five_joints_drive_the_cylinder_task_as_its_law_says():
    """Over 40 periods the image error decays at the law's rate, exp(-lambda t), within the extraction's noise."""
    r = run(load_scenario(SO100, SMALL | {"task.stop.max_iterations": 40}))
    assert r.status == "max_iterations"
    e = r.error_norm
    expected = e[0] * (1.0 - 0.1 * 0.04) ** 40
    assert abs(e[40] - expected) < 0.1 * e[0]
    assert r.summary["plant"]["cond_max"] < 100


def test_five_joints_refuse_four_points_naming_the_motion_they_lack(tmp_path, capsys):
    points = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]
    text = SO100.read_text()
    start = text.index("[[targets]]")
    end = text.index("[start]")
    path = tmp_path / "so100_points.toml"
    path.write_text(text[:start] + f'[[targets]]\ntype = "points"\npoints = {points}\n\n' + text[end:])
    code = cli.main(["run", str(path), "--quiet", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "5-joint arm cannot realise" in err[0] and "q = [" in err[0] and "3.2.7" in err[0]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
    assert np.isfinite(load_scenario(SO100).start_cMo).all()
