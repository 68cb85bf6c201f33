"""``vservo-sim sweep``: the runs asked, one row each, the same table on every backend, resumable."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from vservo_sim.app.cli import main
from vservo_sim.geometry import pose
from vservo_sim.loop.runner import run
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.scenario.task import make_task
from vservo_sim.sweep import SweepError, parse_spec
from vservo_sim.sweep.run import sweep
from vservo_sim.sweep.spec import start_pose

#: 5 rolls x 2 choices. Not exactly pi: there the current L turns singular on the retreat, the rank decision
#: flips from step to step and rounding decides the run (in the single run as in the batch).
GRID = ["roll_deg=0:160:5", "interaction=desired,current"]


def test_grid_is_the_cartesian_product_and_samples_are_crossed_with_it():
    """5 rolls x 2 choices = 10 runs; 5 samples of a gain crossed with 2 choices = 10 runs, gains in range."""
    spec = parse_spec(GRID, [])
    assert spec.size == 10 and spec.run(9) == {"roll_deg": 160.0, "interaction": "current"}
    spec = parse_spec(["interaction=desired,mean"], ["lambda=0.5:2"], count=5)
    assert spec.size == 10 and all(0.5 <= g <= 2.0 for g in spec.params["lambda"])
    assert spec.params["lambda"][:5] == spec.params["lambda"][5:]


@pytest.mark.parametrize("bad", ["speed=1,2", "roll_deg=0:1", "interaction=0:1:3"])
def test_a_bad_parameter_is_a_sweep_error_naming_it(bad):
    """Unknown names, a grid range without a count, a range for a choice."""
    with pytest.raises(SweepError, match=bad.split("=")[0] if "speed" not in bad else "unknown"):
        parse_spec([bad], [])


def test_start_on_the_sphere_is_the_desired_pose_turned_about_the_target():
    """No offset gives the desired pose; a roll of 180 deg is the camera-retreat start; the target stays at
    the asked distance on the optical axis for any azimuth and elevation."""
    cdMo = pose([0.0, 0.0, 1.0])
    np.testing.assert_allclose(start_pose(cdMo), cdMo, atol=1e-15)
    retreat = load_scenario("camera_retreat").start_cMo
    np.testing.assert_allclose(start_pose(cdMo, roll_deg=180.0), retreat, atol=1e-12)
    M = start_pose(cdMo, azimuth_deg=30.0, elevation_deg=-20.0, distance=1.5)
    np.testing.assert_allclose(M[:3, 3], [0.0, 0.0, 1.5], atol=1e-12)


def test_each_row_is_the_single_run_with_those_parameters(tmp_path):
    """The table has one row per run, sorted; a row's status and iterations are runner.run's for its start."""
    summary = sweep("rigid", grid=GRID, out=tmp_path, chunk=4)
    table = pq.read_table(tmp_path / "runs.parquet").to_pydict()
    assert table["run"] == list(range(10)) and summary["runs"] == 10
    for i in (1, 8, 9):
        sc = load_scenario("rigid", {"task.interaction": table["interaction"][i]})
        sc = sc.replace(start_cMo=start_pose(sc.desired_cMo, roll_deg=table["roll_deg"][i]))
        r = run(sc, plant=make_plant(sc, ideal=True), task=make_task(sc))
        assert (table["status"][i], table["iterations"][i]) == (r.status, r.summary["iterations"])
        assert table["final_error_norm"][i] == pytest.approx(r.summary["final_error_norm"], rel=1e-9)
        assert (table["failure"][i] == "") == (r.status == "converged")
    assert "lost" in table["status"]  # desired L at 160 deg advances into the target
    data = json.loads((tmp_path / "summary.json").read_text())  # strict JSON (NaN would not parse back as null)
    assert data["status_counts"] == {s: table["status"].count(s) for s in set(table["status"])}
    assert (tmp_path / "domain.png").stat().st_size > 1000


def test_two_worker_processes_give_the_same_table(tmp_path):
    """The local process pool over chunks gives the table of the in-process loop."""
    sweep("rigid", grid=GRID, out=tmp_path / "a", chunk=3, workers=1)
    sweep("rigid", grid=GRID, out=tmp_path / "b", chunk=3, workers=2)
    assert pq.read_table(tmp_path / "a" / "runs.parquet").equals(pq.read_table(tmp_path / "b" / "runs.parquet"))


def test_an_interrupted_sweep_keeps_its_rows_and_resume_finishes_it(tmp_path):
    """Ctrl-C after the first chunks: their parts stay; --resume runs the rest; the table is the whole one."""
    sweep("rigid", grid=GRID, out=tmp_path / "full", chunk=2)

    def interrupt(done, fail, total):
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep("rigid", grid=GRID, out=tmp_path / "cut", chunk=2, progress=interrupt)
    kept = sorted((tmp_path / "cut" / "parts").glob("*.parquet"))
    assert 2 <= len(kept) < 5 and not (tmp_path / "cut" / "runs.parquet").exists()
    kept_times = [p.stat().st_mtime_ns for p in kept]
    with pytest.raises(SweepError, match="resume"):
        sweep("rigid", grid=GRID, out=tmp_path / "cut", chunk=2)
    with pytest.raises(SweepError, match="other settings"):
        sweep("rigid", grid=GRID, out=tmp_path / "cut", chunk=3, resume=True)
    seen: list[int] = []
    sweep("rigid", grid=GRID, out=tmp_path / "cut", chunk=2, resume=True, progress=lambda d, f, t: seen.append(d))
    assert seen[0] == 2 * len(kept) and seen[-1] == 10  # only the missing chunks ran
    assert [p.stat().st_mtime_ns for p in kept] == kept_times  # the kept parts were not rewritten
    full = pq.read_table(tmp_path / "full" / "runs.parquet")
    assert pq.read_table(tmp_path / "cut" / "runs.parquet").equals(full)


@pytest.mark.slow
def test_ray_backend_gives_the_local_table(tmp_path):
    """A local Ray instance with 2 CPUs runs the same chunks: the same table as the local backend."""
    pytest.importorskip("ray", reason="Ray is the optional extra vservo-sim[ray] (make setup-ray); not installed")
    sweep("rigid", grid=GRID, out=tmp_path / "local", chunk=3)
    sweep("rigid", grid=GRID, out=tmp_path / "ray", chunk=3, backend="ray", workers=2)
    assert pq.read_table(tmp_path / "ray" / "runs.parquet").equals(pq.read_table(tmp_path / "local" / "runs.parquet"))


def test_cli_runs_a_sweep_and_a_bad_one_exits_with_status_2(tmp_path, capsys):
    """``vservo-sim sweep`` writes its files; an unknown parameter is one line and exit status 2."""
    assert main(["sweep", "rigid", "--grid", "roll_deg=0:90:3", "--out", str(tmp_path), "--quiet"]) == 0
    assert (tmp_path / "runs.parquet").is_file()
    assert main(["sweep", "rigid", "--grid", "speed=1", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "unknown sweep parameter 'speed'" in capsys.readouterr().err


@pytest.mark.slow
def test_a_rendered_sweep_runs_each_run_on_the_robot_and_reports_its_throughput(tmp_path):
    """``rendered=True``: one run per task on the scenario's UR5; each row is runner.run's; runs/s reported."""
    summary = sweep("cylinder", grid=["lambda=0.1,0.3"], max_iterations=8, out=tmp_path, rendered=True, workers=2)
    table = pq.read_table(tmp_path / "runs.parquet").to_pydict()
    assert summary["rendered"] and summary["runs_per_s"] > 0
    for i, lam in enumerate(table["lambda"]):
        r = run(load_scenario("cylinder", {"task.lambda": lam}), max_iterations=8)
        assert (table["status"][i], table["iterations"][i]) == (r.status, r.summary["iterations"])
        assert table["final_error_norm"][i] == pytest.approx(r.summary["final_error_norm"], rel=1e-9)


def test_an_unwritable_out_folder_is_one_line_and_exit_2(capsys):
    """`sweep --out` that cannot be created is a user error (exit 2, one line naming --out), not a traceback."""
    from vservo_sim.app import cli

    argv = ["sweep", "rigid", "--samples", "roll_deg=-10:10", "--count", "4", "--out", "/proc/vs-sweep", "--quiet"]
    rc = cli.main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("vservo-sim: --out:") and len(err.splitlines()) == 1


def test_a_sweep_parameter_is_one_entry_of_the_table(tmp_path, monkeypatch):
    """A new entry in spec.PARAMS (the gain under another name) is parsed, validated and run as its scenario key:
    the rows of ``lambda``; a value its key refuses is refused naming it."""
    from vservo_sim.sweep import spec

    monkeypatch.setitem(spec.PARAMS, "gain", spec.Param("gain", key="task.lambda", batch="lam"))
    sweep("rigid", grid=["lambda=0.5,1.5"], out=tmp_path / "a")
    sweep("rigid", grid=["gain=0.5,1.5"], out=tmp_path / "b")
    a, b = (pq.read_table(tmp_path / d / "runs.parquet").to_pydict() for d in "ab")
    assert b["gain"] == a["lambda"] == [0.5, 1.5] and a["iterations"][0] != a["iterations"][1]
    for col in ("status", "iterations", "final_error_norm"):
        assert b[col] == a[col]
    with pytest.raises(SweepError, match="gain=-1.0: .*task.lambda"):
        sweep("rigid", grid=["gain=-1,1"], out=tmp_path / "c")
