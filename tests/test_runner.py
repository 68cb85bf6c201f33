"""`vservo-sim run` and `list`: outputs, exit statuses, the plant registry."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from vservo_sim.app import cli
from vservo_sim.geometry import pose, thetau
from vservo_sim.loop.runner import run
from vservo_sim.scenario.plants import PLANT_FACTORIES, PlantUnavailable, make_plant, plant_factory
from vservo_sim.scenario.scenario import SCENARIO_DIR, load_scenario
from vservo_sim.scenario.schema import ROBOTS
from vservo_sim.sim.ideal import ideal_plant


def robot_variant(tmp_path: Path, robot: str) -> Path:
    p = tmp_path / "variant.toml"
    p.write_text((SCENARIO_DIR / "rigid.toml").read_text().replace('robot = "ideal"', f'robot = "{robot}"'))
    return p


def test_list_prints_each_shipped_scenario_with_its_description(capsys):
    """One line per scenario file: its name, then its description."""
    assert cli.main(["list"]) == 0
    lines = capsys.readouterr().out.split("\n\n")[0].strip().splitlines()  # then the arms (tests/test_robots.py)
    assert len(lines) == len(list(SCENARIO_DIR.glob("*.toml")))
    cyl = next(line for line in lines if line.startswith("cylinder "))
    assert "5.1" in cyl


def test_run_writes_summary_and_trace(tmp_path):
    """--out writes summary.json with the listed keys and trace.csv with the listed columns."""
    out = tmp_path / "o"
    assert cli.main(["run", "rigid", "--quiet", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "status", "iterations", "sim_time", "final_error_norm", "final_cMo", "wall_time",
                "seconds_per_iteration", "limits", "plant"):
        assert key in s
    assert s["status"] == "converged" and set(s["final_cMo"]) == {"t", "thetau_deg"}
    with (out / "trace.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    cols = ["iter", "t"] + [f"point{k}.{c}" for k in range(4) for c in "XY"]
    cols += ["error_norm", "vx", "vy", "vz", "wx", "wy", "wz"]
    cols += ["tx", "ty", "tz", "tux", "tuy", "tuz"]
    assert all(c in rows[0] for c in cols)
    assert len(rows) == s["iterations"] + 1
    assert float(rows[-1]["error_norm"]) == pytest.approx(s["final_error_norm"])


def test_trace_rows_hold_the_pose_before_the_twist_and_the_wrapped_error():
    """Row 0 has the start pose and s - s_d; rows i+1 follow from row i's twist."""
    sc = load_scenario("rigid")
    r = run(sc, max_iterations=3)
    np.testing.assert_allclose(r.cMo[0], sc.start_cMo, atol=1e-14)
    np.testing.assert_allclose(r.error[0], sc.features.project(sc.start_cMo) - sc.s_d, atol=1e-14)
    np.testing.assert_allclose(r.cMo_tu()[0, 3:], thetau(sc.start_cMo), atol=1e-12)
    from vservo_sim.geometry import move_camera

    np.testing.assert_allclose(r.cMo[1], move_camera(r.cMo[0], r.T_S[0], sc.dt), atol=1e-12)


def test_bad_scenario_exits_with_status_2(tmp_path, capsys):
    """A scenario error is one line on stderr and exit status 2."""
    p = tmp_path / "bad.toml"
    p.write_text((SCENARIO_DIR / "rigid.toml").read_text().replace("lambda = 1.0", 'lambda = "fast"'))
    assert cli.main(["run", str(p), "--quiet"]) == 2
    assert 'task.lambda: expected a positive number (at most 1000), got "fast"' in capsys.readouterr().err


def test_unknown_robot_is_refused_naming_every_robot(tmp_path, capsys):
    """robot = "kuka": exit 2, and the message lists every robot that exists (not only the loaded ones)."""
    p = robot_variant(tmp_path, "kuka")
    assert cli.main(["run", str(p), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "kuka" in err and all(r in err for r in ROBOTS)


def test_every_robot_of_the_table_names_a_plant_function_and_its_own_table():
    """Each robot of the schema's table is a plant factory that exists, and the table it reads is a key of
    scenario files, refused for another robot; the plant table and the robot choices are that table."""
    import importlib

    from vservo_sim.scenario.schema import ROBOT_TABLE, ScenarioFile

    assert list(PLANT_FACTORIES) == list(ROBOTS) == [r.name for r in ROBOT_TABLE]
    for r in ROBOT_TABLE:
        module, _, name = r.plant.partition(":")
        assert callable(getattr(importlib.import_module(module), name)), r
        if r.section is not None:  # a table several robots read (ur5 and arm read [arm]) names them all
            readers = " or ".join(f'"{o.name}"' for o in ROBOT_TABLE if o.section == r.section)
            assert ScenarioFile.model_fields[r.section].description == f"read by robot = {readers}"


def test_plants_come_from_the_static_table(tmp_path, monkeypatch):
    """make_plant builds robot = name with the factory the table names, imported on demand."""
    import vservo_sim.sim.ideal as ideal_module

    built = []

    def factory(sc):
        built.append(sc.name)
        return ideal_plant(sc)

    monkeypatch.setattr(ideal_module, "test_factory", factory, raising=False)
    monkeypatch.setitem(PLANT_FACTORIES, "ideal", "vservo_sim.sim.ideal:test_factory")
    make_plant(load_scenario(robot_variant(tmp_path, "ideal")))
    assert built == ["variant"]


def test_no_plant_registers_itself_on_import():
    """Importing the robot plant modules changes no table: the table is static."""
    before = dict(PLANT_FACTORIES)
    import vservo_sim.sim.arm_plant  # noqa: F401
    import vservo_sim.sim.cart  # noqa: F401

    assert PLANT_FACTORIES == before


def test_unknown_robot_in_the_table_lists_every_robot():
    """plant_factory of a name not in the table names the robots that exist."""
    with pytest.raises(PlantUnavailable, match="cart, ideal, ur5"):
        plant_factory("hexapod")


def test_make_plant_names_the_import_error_of_a_robot_module(tmp_path, monkeypatch):
    """A robot whose plant module fails to import is reported with that import error, not as unknown."""
    monkeypatch.setitem(PLANT_FACTORIES, "ideal", "vservo_sim.no_such_plant_module:factory")
    with pytest.raises(PlantUnavailable, match="no_such_plant_module"):
        make_plant(load_scenario(robot_variant(tmp_path, "ideal")))


def test_lost_run_exits_with_status_1(tmp_path):
    """A run that loses its features (camera_retreat with the desired L) exits with status 1."""
    p = tmp_path / "cr.toml"
    p.write_text((SCENARIO_DIR / "camera_retreat.toml").read_text().replace('"current"', '"desired"', 1))
    out = tmp_path / "o"
    assert cli.main(["run", str(p), "--quiet", "--out", str(out)]) == 1
    assert json.loads((out / "summary.json").read_text())["status"] == "lost"


def test_lost_run_counts_every_twist_sent_and_ends_at_the_lost_pose(tmp_path):
    """A lost run's iterations are the twists applied (one trace row each), and its final row, without an error
    or a twist, is the pose where it lost them (final_cMo)."""
    p = tmp_path / "cr.toml"
    p.write_text((SCENARIO_DIR / "camera_retreat.toml").read_text().replace('"current"', '"desired"', 1))
    sc = load_scenario(p)
    plant = ideal_plant(sc)
    result = run(sc, plant=plant)
    assert result.status == "lost"
    assert result.summary["iterations"] == len(result.iters) - 1 == int(np.count_nonzero(result.T_S.any(axis=1)))
    assert result.summary["sim_time"] == pytest.approx(result.summary["iterations"] * sc.dt)
    assert result.summary["final_cMo"]["t"] == pytest.approx(plant.cMo()[:3, 3].tolist())
    assert np.isnan(result.error[-1]).all() and not result.T_S[-1].any()
    np.testing.assert_array_equal(result.cMo[-1], plant.cMo())


def test_max_iter_overrides_the_scenario(tmp_path):
    """--max-iter N stops after N twists with status max_iterations."""
    out = tmp_path / "o"
    assert cli.main(["run", "cylinder", "--quiet", "--max-iter", "7", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["iterations"] == 7 and s["status"] == "max_iterations"


def test_limit_hits_are_counted_in_summary_and_trace(tmp_path):
    """Velocity-limit hits appear as a count in the summary and a flag per trace row."""
    out = tmp_path / "o"
    assert cli.main(["run", "camera_retreat", "--quiet", "--max-iter", "20", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    with (out / "trace.csv").open() as fh:
        flags = [int(r["limited"]) for r in csv.DictReader(fh)]
    assert s["limits"]["hits"] == sum(flags) > 0


def test_progress_display_and_summary_table_are_printed(capsys):
    """Without --quiet the summary table is printed."""
    assert cli.main(["run", "rigid", "--max-iter", "3"]) == 0
    out = capsys.readouterr().out
    assert "final ||s - s_d||" in out and "status" in out


def test_rrd_recording_is_written(tmp_path):
    """--rrd FILE writes a Rerun recording of the run."""
    pytest.importorskip("vservo_sim.record")
    f = tmp_path / "run.rrd"
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "5", "--rrd", str(f)]) == 0
    assert f.stat().st_size > 0


def test_current_mode_needs_terms_from_the_plant():
    """A plant that gives no 3D terms cannot run a 'current' task: status error, not a crash."""
    sc = load_scenario("rigid", {"task.interaction": "current"})
    plant = ideal_plant(sc)
    plant.supply_terms = False
    r = run(sc, plant=plant)
    assert r.status == "error" and "3D terms" in r.summary["message"]


def test_start_pose_is_that_of_the_scenario():
    """The ideal plant starts at [start].cMo."""
    sc = load_scenario("rigid", {"start.cMo": {"t": [0.0, 0.1, 2.0], "thetau_deg": [0.0, 0.0, 10.0]}})
    expected = pose([0, 0.1, 2.0], [0, 0, 10.0], degrees=True)
    np.testing.assert_allclose(ideal_plant(sc).observe().cMo_true, expected, atol=1e-14)


class _SpyRecorder:
    """Keeps the keyword arguments of every log_step."""

    def __init__(self) -> None:
        self.steps: list[dict] = []
        self.calls: list[str] = []

    def log_step(self, **kw) -> None:
        self.steps.append(kw)
        self.calls.append("log_step")

    def log_robot(self, links) -> None:
        pass

    def hand_over(self) -> None:
        self.calls.append("hand_over")


def test_the_runner_hands_the_plants_frame_to_the_recorder_without_a_copy():
    """Each period's image is a new array (the plant's contract), so the runner passes copy_image=False."""
    sc = load_scenario("rigid")
    spy = _SpyRecorder()
    run(sc, plant=ideal_plant(sc), max_iterations=3, recorder=spy)
    assert len(spy.steps) == 4  # three twists, then the last observation
    assert all(kw["copy_image"] is False for kw in spy.steps)


def test_the_runner_logs_each_period_deferred_and_hands_it_over_at_the_next_observation():
    """Each period is logged deferred; every observation (the frame taken) hands over what waits, so the
    recording's work overlaps the extraction, not the render."""
    sc = load_scenario("rigid")
    spy = _SpyRecorder()
    run(sc, plant=ideal_plant(sc), max_iterations=3, recorder=spy)
    assert all(kw["deferred"] is True for kw in spy.steps)
    assert spy.calls == ["hand_over", "log_step"] * 4


def test_a_new_robot_is_one_entry_of_the_robot_table(tmp_path):
    """In a copy of the package, one line added to ROBOT_TABLE (a robot named "twin" on the ideal camera's plant)
    makes robot = "twin" a valid scenario, run by that plant, and a name that error messages list."""
    import os
    import shutil
    import subprocess
    import sys

    root = tmp_path / "copy"
    pkg = Path(__file__).resolve().parents[1] / "vservo_sim"
    shutil.copytree(pkg, root / "vservo_sim", ignore=shutil.ignore_patterns("__pycache__"))
    models = root / "vservo_sim" / "scenario" / "schema" / "models.py"
    entry = '    Robot("ideal", "vservo_sim.sim.ideal:ideal_plant"),\n'
    text = models.read_text()
    assert text.count(entry) == 1
    models.write_text(text.replace(entry, entry + '    Robot("twin", "vservo_sim.sim.ideal:ideal_plant"),\n'))
    env = {**os.environ, "PYTHONPATH": str(root)}
    run = "import sys; from vservo_sim.app.cli import main; sys.exit(main(sys.argv[1:]))"
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", run, "run", str(robot_variant(tmp_path, "twin")), "--quiet", "--out",
                           str(out)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads((out / "summary.json").read_text())["status"] == "converged"
    proc = subprocess.run([sys.executable, "-c", run, "run", str(robot_variant(tmp_path, "kuka")), "--quiet"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "ideal, twin, ur5, arm, cart" in proc.stderr, proc.stderr
