"""The Python API (``import vservo_sim as vs``): load, change, build from a dict, run, batch, sweep.

What a notebook user is promised: a scenario by name, file or dict; changes by dotted key as ``sweep --set``
takes them, the original untouched; runs that give named arrays of the right shapes; batches and sweeps as
Arrow tables with the command's columns; bad input as one InputError naming the key.
"""

from __future__ import annotations

import subprocess
import sys
import tomllib

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import vservo_sim as vs
from vservo_sim.control.task import GeneralCost, TrajectoryTracking
from vservo_sim.features import wrap_angle
from vservo_sim.loop.run_result import STATUSES
from vservo_sim.scenario.scenario import SCENARIO_DIR, parse_overrides
from vservo_sim.scenario.task import make_task
from vservo_sim.sweep.chunk import COLUMNS
from vservo_sim.sweep.run import sweep as sweep_to_folder


def _tables(name: str) -> dict:
    with open(SCENARIO_DIR / f"{name}.toml", "rb") as fh:
        return tomllib.load(fh)


def test_importing_the_package_loads_none_of_the_api_until_a_name_is_used():
    """``import vservo_sim`` stays cheap: numpy and the API module load on first use of a name."""
    code = ("import sys, vservo_sim as vs; assert 'numpy' not in sys.modules and 'vservo_sim.api' not in sys.modules;"
            " vs.load; assert 'vservo_sim.api' in sys.modules; print(sorted(set(vs.__all__) - set(dir(vs))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_a_shipped_scenario_loads_by_name_and_by_file_alike():
    by_name, by_file = vs.load("cylinder"), vs.load(SCENARIO_DIR / "cylinder.toml")
    assert by_name.name == by_file.name == "cylinder"
    np.testing.assert_array_equal(by_name.s_d, by_file.s_d)
    assert ("cylinder", vs.load("cylinder").description) in vs.scenarios()


def test_overrides_as_a_dict_or_as_sweep_set_strings_change_a_copy_only():
    """``replace`` with dotted keys re-validates a copy; ``KEY=JSON`` strings are read as ``sweep --set`` reads
    them (one parser: :func:`parse_overrides`); the original keeps its values."""
    sc = vs.load("cylinder")
    a = sc.replace({"task.lambda": 0.5, "task.interaction": "mean"})
    b = sc.replace(["task.lambda=0.5", "task.interaction=mean"])
    c = vs.load("cylinder", {"task.lambda": 0.5, "task.interaction": "mean"})
    assert (a.lam, a.interaction) == (b.lam, b.interaction) == (c.lam, c.interaction) == (0.5, "mean")
    assert (sc.lam, sc.interaction) == (0.1, "desired")
    assert parse_overrides(["task.lambda=0.5", "task.interaction=mean", "x.y=[1, 2]"]) == {
        "task.lambda": 0.5, "task.interaction": "mean", "x.y": [1, 2]}
    removed = sc.replace({"task.secondary": None})
    assert removed.secondary is None and sc.secondary is not None


def test_replace_sets_built_fields_after_the_overrides():
    sc = vs.load("cylinder")
    start = np.array(sc.desired_cMo)
    start[0, 3] += 0.05
    moved = sc.replace({"task.lambda": 0.3}, start_cMo=start)
    assert moved.lam == 0.3
    np.testing.assert_array_equal(moved.start_cMo, start)
    assert not np.array_equal(sc.start_cMo, start)


def test_an_override_the_schema_refuses_names_the_file_and_key():
    with pytest.raises(vs.InputError, match=r"cylinder\.toml: task\.lambda: expected a positive number"):
        vs.load("cylinder").replace({"task.lambda": -1})


def test_a_scenario_from_a_dict_is_the_file_s_scenario_without_a_path():
    """The tables of cylinder.toml as a dict build the same features, s_d, L and poses; numpy values are
    accepted where the file has lists."""
    data = _tables("cylinder")
    data["start"]["cMo"]["t"] = np.array(data["start"]["cMo"]["t"])
    sc, ref = vs.from_dict(data, "my_cylinder"), vs.load("cylinder")
    assert sc.name == "my_cylinder" and sc.features.labels == ref.features.labels
    np.testing.assert_array_equal(sc.s_d, ref.s_d)
    np.testing.assert_array_equal(sc.L_desired(), ref.L_desired())
    np.testing.assert_array_equal(sc.start_cMo, ref.start_cMo)
    assert sc.replace({"seed": 3}).name == "my_cylinder"


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["task"].update(lamda=0.1), r"^<mine>: task\.lamda: unknown key \(did you mean task\.lambda\?\)$"),
        (lambda d: d["task"].update({"lambda": "fast"}), r"^<mine>: task\.lambda: "),
        (lambda d: d.pop("start"), r"^<mine>: start"),
    ],
    ids=["misspelt key", "wrong type", "missing table"],
)
def test_a_bad_dict_is_one_input_error_naming_the_key(change, message):
    data = _tables("cylinder")
    change(data)
    with pytest.raises(vs.ScenarioError, match=message) as info:
        vs.from_dict(data, "mine")
    assert isinstance(info.value, vs.InputError) and "\n" not in str(info.value)


def test_a_dict_that_is_not_a_dict_is_refused_in_one_line():
    with pytest.raises(vs.InputError, match=r"^<x>: expected the scenario's tables as a dict, got list$"):
        vs.from_dict([1, 2], "x")


def test_an_ideal_run_returns_named_arrays_of_the_trace_s_shapes():
    """n rows (one per twist, and the final state): t, s, s_d, e (n x k, columns named by component), T_S,
    cMo; no joints on the ideal camera; e is s - s_d with the angles wrapped."""
    r = vs.run("cylinder", ideal=True, max_iterations=40)
    n, k = 41, 4
    assert r.status == "max_iterations" and r.status in STATUSES and r.summary["iterations"] == 40
    assert r.labels == ["cylinder0.rho1", "cylinder0.theta1", "cylinder0.rho2", "cylinder0.theta2"]
    assert r.t.shape == (n,) and r.s.shape == r.s_d.shape == r.e.shape == (n, k)
    assert r.T_S.shape == (n, 6) and r.cMo.shape == (n, 4, 4) and r.q is None and r.qdot is None
    np.testing.assert_allclose(r.t, np.arange(n) * 0.04)
    d = r.s - r.s_d
    d[:, [1, 3]] = wrap_angle(d[:, [1, 3]])
    np.testing.assert_allclose(r.e, d, atol=1e-12)
    np.testing.assert_allclose(r.s_d, np.broadcast_to(vs.load("cylinder").s_d, (n, k)))
    np.testing.assert_array_equal(r.named("s")["cylinder0.rho2"], r.s[:, 2])
    assert list(r.named()) == r.labels
    np.testing.assert_allclose(np.linalg.norm(r.e, axis=1), r.error_norm, rtol=1e-12)


def test_a_run_by_name_with_overrides_is_the_loaded_scenario_s_run():
    a = vs.run("cylinder", ideal=True, max_iterations=20, overrides={"task.interaction": "current"})
    b = vs.run(vs.load("cylinder").replace({"task.interaction": "current"}), ideal=True, max_iterations=20)
    np.testing.assert_array_equal(a.T_S, b.T_S)
    assert a.summary["interaction"] == "current"


def test_a_secondary_task_written_in_python_drives_the_loop_as_the_file_s_does():
    """``GeneralCost`` of the trajectory-tracking gradient (Eqs. 52-53, beta as the file's task binds it), given
    to the scenario without its ``task.secondary``, gives the twists of the file's secondary task; without
    either, the twists differ."""
    sc = vs.load("cylinder")
    own = make_task(sc).secondary
    assert isinstance(own, TrajectoryTracking)
    beta, V = own.beta, own.V
    mine = GeneralCost(lambda t, x: beta * (x - V * t), lambda t, x: -beta * V)
    bare = sc.replace({"task.secondary": None})
    a = vs.run(sc, ideal=True, max_iterations=60)
    b = vs.run(bare, ideal=True, max_iterations=60, secondary=mine)
    c = vs.run(bare, ideal=True, max_iterations=60)
    np.testing.assert_allclose(b.T_S, a.T_S, atol=1e-15)
    assert np.abs(c.T_S - a.T_S).max() > 1e-4


def test_bad_run_arguments_are_input_errors_before_anything_runs(tmp_path):
    with pytest.raises(vs.InputError, match=r"max_iterations: expected an integer in \[1, "):
        vs.run("cylinder", ideal=True, max_iterations=0)
    with pytest.raises(vs.InputError, match="secondary: expected a vservo_sim.SecondaryTask, got function"):
        vs.run("cylinder", ideal=True, secondary=lambda t, x: x)
    with pytest.raises(vs.InputError, match=r"--rrd: .*\.rrd"):
        vs.run("cylinder", ideal=True, rrd=tmp_path / "run.txt")


@pytest.mark.slow
def test_a_recorded_run_writes_a_finished_recording_and_the_same_result(tmp_path):
    from vservo_sim.record.reader import read_scalars, summarize

    path = tmp_path / "run.rrd"
    r = vs.run("rigid", ideal=True, max_iterations=15, rrd=path, out=tmp_path / "out")
    s = summarize(path)
    assert s.footer and s.run["status"] == r.status and s.scenario == "rigid"
    it, en = read_scalars(path, "plots/error_norm")
    np.testing.assert_allclose(en, r.error_norm[it], rtol=1e-12)
    assert (tmp_path / "out" / "summary.json").is_file() and (tmp_path / "out" / "trace.csv").is_file()
    with pytest.raises(vs.InputError, match="--overwrite"):  # an earlier run's files are kept unless asked
        vs.run("rigid", ideal=True, max_iterations=15, out=tmp_path / "out")
    vs.run("rigid", ideal=True, max_iterations=15, out=tmp_path / "out", overwrite=True)


@pytest.mark.slow
def test_a_run_on_the_robot_returns_its_joints():
    """The rendered UR5: q (n x 6 joint values at each period's end) and qdot (the commanded joint velocities);
    NaN on the final row, from which no twist was sent."""
    r = vs.run("cylinder", max_iterations=3)
    assert r.q.shape == r.qdot.shape == (4, 6) and r.s.shape == (4, 4)
    assert np.isfinite(r.q[:3]).all() and np.isnan(r.q[3]).all() and np.isnan(r.qdot[3]).all()
    np.testing.assert_allclose(r.q[-2], r.summary["plant"]["q_final"], atol=1e-12)


def test_a_batch_is_a_table_with_one_row_per_run_and_the_sweep_s_columns():
    t = vs.batch_table("rigid", lam=[0.2, 0.5, 1.0], interaction="mean", max_iterations=30)
    assert isinstance(t, pa.Table) and t.num_rows == 3
    assert t.column_names == ["run", "lam", "interaction", "seed", "noise_px", *COLUMNS]
    assert t.column("lam").to_pylist() == [0.2, 0.5, 1.0] and set(t.column("interaction").to_pylist()) == {"mean"}
    single = vs.run(vs.load("rigid").replace({"task.lambda": 0.5, "task.interaction": "mean"}), ideal=True,
                    max_iterations=30)
    assert t.column("status")[1].as_py() == single.status
    assert t.column("final_error_norm")[1].as_py() == pytest.approx(single.summary["final_error_norm"], rel=1e-9)


@pytest.mark.slow
def test_a_sweep_table_is_the_sweep_command_s_table(tmp_path):
    """The same grid gives, in memory, the rows that ``vservo-sim sweep`` writes to runs.parquet."""
    grid = ["roll_deg=0:160:3", "interaction=desired,current"]
    t = vs.sweep_table("rigid", grid, max_iterations=200, chunk=4)
    sweep_to_folder("rigid", grid=grid, out=tmp_path, max_iterations=200, chunk=4)
    assert t.column_names == ["run", "roll_deg", "interaction", *COLUMNS]
    assert t.to_pydict() == pq.read_table(tmp_path / "runs.parquet").to_pydict()


def test_a_sweep_of_a_changed_scenario_sweeps_the_change():
    sc = vs.load("rigid").replace({"task.interaction": "mean"})
    t = vs.sweep_table(sc, ["lambda=0.2,0.4"], max_iterations=20)
    ref = vs.batch_table(sc, lam=[0.2, 0.4], max_iterations=20)
    assert t.column("final_error_norm").to_pylist() == ref.column("final_error_norm").to_pylist()


@pytest.mark.parametrize(
    ("grid", "message"),
    [(["speed=1,2"], "unknown sweep parameter 'speed'"), (["lambda=-1,1"], r"lambda=-1.0: .*task\.lambda")],
)
def test_a_bad_sweep_is_one_input_error_naming_the_parameter(grid, message):
    with pytest.raises(vs.InputError, match=message):
        vs.sweep_table("rigid", grid)


def test_the_python_page_s_snippets_run_in_order(tmp_path, monkeypatch):
    """docs/python.md (the README's Python section) is code a reader can paste: its blocks run, in order."""
    import re

    text = (SCENARIO_DIR.parent / "docs" / "python.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 4
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    for block in blocks:
        exec(compile(block, "docs/python.md", "exec"), scope)  # noqa: S102 (the page's own code)
    assert scope["d"].num_rows == 49 and scope["square"].name == "square"
    assert scope["r"].summary["iterations"] == 200


def test_a_phased_run_names_every_phase_s_features_and_leaves_the_others_empty():
    """wall_and_corner without its joint move, on the ideal camera: the columns are both phases' features; the
    wall phase's rows hold its lines only (NaN for the segment), with s_d its first image (``desired =
    "start"``)."""
    data = _tables("wall_and_corner")
    del data["phases"][1]  # the joint-space half-turn: the ideal camera has no arm
    r = vs.run(vs.from_dict(data, "wall_then_corner"), ideal=True)
    assert r.phase_names == ["wall", "corner"]
    assert r.labels == ["wall.line0.rho", "wall.line0.theta", "wall.line1.rho", "wall.line1.theta",
                        "corner.segment0.Xc", "corner.segment0.Yc", "corner.segment0.l", "corner.segment0.alpha"]
    wall = r.phase == 0
    assert wall.sum() > 100 and np.isfinite(r.s[wall, :4]).all() and np.isnan(r.s[wall, 4:]).all()
    np.testing.assert_array_equal(r.s_d[wall, :4], np.broadcast_to(r.s[0, :4], (wall.sum(), 4)))
