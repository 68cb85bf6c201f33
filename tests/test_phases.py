"""Scenario phases (paper §5.3 in one run): the phase list is checked before anything runs, each phase starts
where the previous one left the robot, and the trace, the summary and the exit status say what each did."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from vservo_sim.app import cli
from vservo_sim.loop.runner import run
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import SCENARIO_DIR, ScenarioError, load_scenario
from vservo_sim.sim.ideal import IdealPlant
from vservo_sim.sim.plant import StepInfo

EXACT = {"cart.features": "exact", "cart.base": "kinematic"}
SMALL = {"camera.width": 320, "camera.height": 240}


def phased(tmp_path: Path, edits: dict[str, str] | None = None, name: str = "wc.toml") -> Path:
    text = (SCENARIO_DIR / "wall_and_corner.toml").read_text()
    for old, new in (edits or {}).items():
        assert old in text, old
        text = text.replace(old, new, 1)
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture(scope="module", params=["wheels", "kinematic"])
def exact_run(request):
    """The shipped sequence on each base with exact features (no rendering)."""
    sc = load_scenario("wall_and_corner", EXACT | {"cart.base": request.param})
    plant = make_plant(sc)
    try:
        yield sc, run(sc, plant=plant)
    finally:
        plant.close()


def test_the_sequence_runs_every_phase_from_where_the_last_one_ended(exact_run):
    """wall, half_turn, corner: each completed, each starting at the row where the previous one stopped."""
    sc, r = exact_run
    phases = r.summary["phases"]
    assert [p["name"] for p in phases] == ["wall", "half_turn", "corner"]
    assert r.status == "completed" and all(p["status"] == "completed" for p in phases)
    assert r.summary["plant"]["collision"] is None
    starts = [p["start_iteration"] for p in phases]
    assert starts[0] == 0 and starts[1] == phases[0]["periods"] and starts[2] == starts[1] + phases[1]["periods"]
    assert r.summary["iterations"] == sum(p["periods"] for p in phases) == len(r.iters) - 1  # and the end state
    assert [r.phase_names[i] for i in r.phase[[0, starts[1], starts[2]]]] == ["wall", "half_turn", "corner"]


def test_the_wall_phase_slides_along_the_wall_at_constant_distance_and_height(exact_run):
    """Ground truth of the kernel translation (Eqs. 58-59): ranges within 1 cm, travel at least 0.4 m."""
    m = exact_run[1].summary["phases"][0]["metrics"]
    assert m["wall_distance_range_m"] < 0.01 and m["height_range_m"] < 0.01 and m["travel_m"] >= 0.4


def test_the_half_turn_reaches_q1_plus_pi_and_zero_q2_q3(exact_run):
    """The joint move: relative q1 (+pi from where the wall phase left it), absolute q2 = q3 = 0, within tolerance."""
    p = exact_run[1].summary["phases"][1]
    q_start, q_end = np.array(p["q_start"]), np.array(p["q_end"])
    np.testing.assert_allclose(q_end, [q_start[0] + np.pi, 0.0, 0.0], atol=2e-3)
    assert p["joint_error_rad"] < 2e-3


def test_the_corner_phase_turns_about_the_edge_at_constant_distance(exact_run):
    """Ground truth of the kernel rotation (Eq. 60): the distance to the edge within 1 cm over a 60-degree sweep."""
    m = exact_run[1].summary["phases"][2]["metrics"]
    assert m["corner_distance_range_m"] < 0.01 and m["corner_bearing_sweep_deg"] >= 60.0


def test_the_kernel_screws_are_the_translation_along_the_wall_and_the_rotation_about_the_edge(exact_run):
    """Each phase's screw, expressed in the room: the wall's a pure translation along +x (towards the corner),
    the corner's a rotation about the vertical edge, counter-clockwise seen from above (into the room)."""
    sc, r = exact_run
    wall, corner = r.summary["phases"][0], r.summary["phases"][2]
    cMo_wall, cMo_corner = r.cMo[wall["start_iteration"]], r.cMo[corner["start_iteration"]]
    k = np.array(wall["screw"])
    assert np.linalg.norm(k[3:]) < 1e-9
    v_room = cMo_wall[:3, :3].T @ k[:3]
    assert v_room[0] > 0.99 * np.linalg.norm(v_room)
    k = np.array(corner["screw"])
    w_room = cMo_corner[:3, :3].T @ k[3:]
    assert w_room[2] > 0 and np.linalg.norm(w_room[:2]) < 1e-2 * np.linalg.norm(w_room)  # (a tyre's tilt)
    assert corner["metrics"]["corner_turn_deg"] > 0


def test_visual_phases_keep_their_features_at_s_d(exact_run):
    """Along each kernel motion s stays at s_d (exact features): the phase's largest error is small."""
    phases = exact_run[1].summary["phases"]
    assert phases[0]["error_norm_max"] < 1e-2 and phases[2]["error_norm_max"] < 2e-2
    assert phases[0]["L_d_from"] == phases[2]["L_d_from"] == "ground_truth"


def test_trace_and_summary_of_a_phased_run(tmp_path):
    """trace.csv has a phase column and empty error cells outside a phase's features; summary.json one entry per
    phase; exit 0 for a completed sequence."""
    out = tmp_path / "o"
    p = phased(tmp_path, {'base = "wheels"': 'base = "kinematic"', 'features = "rendered"': 'features = "exact"'})
    assert cli.main(["run", str(p), "--quiet", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    with (out / "trace.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [ph["name"] for ph in s["phases"]] == ["wall", "half_turn", "corner"]
    assert len(rows) == s["iterations"] + 1  # a row per twist, and the last observation
    names = [r["phase"] for r in rows]
    assert names[0] == "wall" and names[-1] == "corner" and "half_turn" in names
    wall, turn = rows[0], rows[names.index("half_turn")]
    assert wall["wall.line0.rho"] != "" and wall["corner.segment0.Xc"] == "" and turn["error_norm"] == ""


@pytest.mark.slow
def test_the_rendered_sequence_on_wheels_tracks_every_feature(tmp_path):
    """On the wheeled cart at 320x240, rendered: every phase completes, nothing is lost."""
    sc = load_scenario("wall_and_corner", SMALL)
    plant = make_plant(sc)
    try:
        r = run(sc, plant=plant)
    finally:
        plant.close()
    assert r.status == "completed", r.summary["message"]
    m = r.summary["phases"]
    assert m[0]["metrics"]["travel_m"] >= 0.4 and m[2]["metrics"]["corner_bearing_sweep_deg"] >= 60.0
    for ph in (m[0], m[2]):  # desired = "start": s_d is the phase's first image, so its first error is zero
        row = r.error[ph["start_iteration"]]
        np.testing.assert_array_equal(row[np.isfinite(row)], 0.0)


# -- phase lists that cannot run: exit 2, naming the key ------------------------------------------------------

BAD = [
    ({'stop = { duration = 5.5 }': 'stop = { duration = 5.5 }\nspeeed = 1.0'}, "phases[0].speeed: unknown key"),
    ({'type = "joints"': 'type = "joint"'}, 'phases[1].type: expected one of visual, joints, got "joint"'),
    ({'max_speed = 1.0': 'max_sped = 1.0'}, "phases[1].max_sped: unknown key (did you mean phases[1].max_speed?)"),
    ({'relative = [true, false, false]': 'relative = [true, false]'}, "relative: one flag per joint"),
    ({'target = [3.141592653590, 0.0, 0.0]\nrelative = [true, false, false]': 'target = [0.0, 5.0, 0.0]'},
     "phases[1] (half_turn).target: joint 2 at 5.0000 rad is outside its limits"),
    ({'target = [3.141592653590, 0.0, 0.0]\nrelative = [true, false, false]': 'target = [0.0, 0.0]'},
     "phases[1] (half_turn).target: the arm has 3 joints, got 2"),
    ({'targets = [{ type = "segment", p1 = [0.0, 0.0, 0.1], p2 = [0.0, 0.0, 1.6] }]': 'targets = []'},
     "phases[2].targets: list should have at least 1 item"),
    ({'stop = { duration = 10.0 }': 'stop = { }'}, "a phase needs duration or max_iterations"),
    ({'name = "corner"': 'name = "wall"'}, 'two phases share a name'),
    ({'[task]': '[[targets]]\ntype = "point"\npoint = [0.0, 0.0, 0.0]\n\n[task]'}, "targets: with [[phases]]"),
]


@pytest.mark.parametrize(("edits", "message"), BAD, ids=[m[:30] for _, m in BAD])
def test_a_phase_list_that_cannot_run_exits_2_naming_the_key(tmp_path, capsys, edits, message):
    """An unknown phase key, a bad joint move, a phase with no features: one line, exit 2, before anything runs."""
    p = phased(tmp_path, edits)
    assert cli.main(["run", str(p), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "summary.json").exists()


def test_a_joint_phase_needs_a_robot_with_an_arm(tmp_path, capsys):
    """--ideal on a scenario with a joint-space phase is refused: the free-flying camera has no joints."""
    assert cli.main(["run", "wall_and_corner", "--ideal", "--quiet"]) == 2
    assert "a joint-space phase needs a robot with an arm" in capsys.readouterr().err


def test_a_scenario_without_phases_needs_targets_and_a_desired_value():
    """Without [[phases]], targets and task.desired are required (the message says which)."""
    with pytest.raises(ScenarioError, match="targets: missing"):
        load_scenario("rigid", {"targets": None})
    with pytest.raises(ScenarioError, match="task.desired: missing"):
        load_scenario("rigid", {"task.desired": None})


# -- phases that end badly ---------------------------------------------------------------------------------------

def test_a_corner_phase_that_jerks_loses_the_segment_and_keeps_the_earlier_phases(tmp_path):
    """Rendered (320x240, wheels): the corner turn started as a step, the wrong way, loses the segment at once:
    status lost, exit 1, and the wall and half-turn phases are kept in the summary and the trace."""
    p = phased(tmp_path, {"speed = 0.25, ramp = 1.0, sense = [0.0, 0.0, 1.0]": "speed = 1.0, sense = [0.0, 0.0, -1.0]",
                          "width = 640": "width = 320", "height = 480": "height = 240"})
    out = tmp_path / "o"
    assert cli.main(["run", str(p), "--quiet", "--out", str(out)]) == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "lost" and s["message"].startswith("phase corner:") and "segment" in s["message"]
    assert [ph["status"] for ph in s["phases"]] == ["completed", "completed", "lost"]
    assert s["phases"][0]["metrics"]["travel_m"] >= 0.4
    rows = (out / "trace.csv").read_text().strip().splitlines()
    assert len(rows) == s["iterations"] + 2  # the header, a row per twist, and the end state


def test_turning_into_the_wall_ends_the_run_collision_naming_the_bodies(tmp_path):
    """The corner turn the wrong way drives the cart into wall A: status collision (exit 1), the bodies named,
    and the cart stopped at the wall (it never passes through)."""
    p = phased(tmp_path, {"speed = 0.25, ramp = 1.0, sense = [0.0, 0.0, 1.0]": "speed = 0.4, sense = [0.0, 0.0, -1.0]",
                          'base = "wheels"': 'base = "kinematic"', 'features = "rendered"': 'features = "exact"'})
    out = tmp_path / "o"
    assert cli.main(["run", str(p), "--quiet", "--out", str(out)]) == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "collision" and "chassis" in s["message"] and "wall_a" in s["message"]
    assert s["phases"][-1]["status"] == "collision"


def test_a_plant_stop_is_a_run_status_of_its_own(monkeypatch):
    """A plant reporting a collision ends the run with status collision (exit 1), not a generic error."""
    apply = IdealPlant.apply

    def colliding(self, T_S):
        info = apply(self, T_S)
        return StepInfo(info.T_S_applied, info.wMc, status="collision", message="chassis touches wall_a")

    monkeypatch.setattr(IdealPlant, "apply", colliding)
    r = run(load_scenario("rigid"))
    assert r.status == "collision" and "wall_a" in r.summary["message"] and r.summary["iterations"] == 1
    from vservo_sim.app.commands.run import EXIT_CODES

    assert EXIT_CODES["collision"] == EXIT_CODES["slip"] == EXIT_CODES["joint_limit"] == 1


def test_a_joint_move_that_times_out_ends_the_run_timeout_with_its_outputs(tmp_path):
    """The half turn given 0.2 s (it needs about 3 s): status timeout, exit 1, summary and trace written, the
    phase saying how far the arm still is; the corner phase never starts."""
    p = phased(tmp_path, {"stop = { duration = 5.5 }": "stop = { duration = 0.2 }",
                          "max_duration = 8.0": "max_duration = 0.2",
                          'base = "wheels"': 'base = "kinematic"', 'features = "rendered"': 'features = "exact"'})
    out = tmp_path / "o"
    assert cli.main(["run", str(p), "--quiet", "--out", str(out)]) == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "timeout" and s["message"].startswith("phase half_turn: the arm is")
    assert [ph["status"] for ph in s["phases"]] == ["completed", "timeout"]
    assert s["phases"][1]["periods"] == 5 and s["phases"][1]["joint_error_rad"] > 2e-3
    rows = (out / "trace.csv").read_text().strip().splitlines()
    assert len(rows) == s["iterations"] + 2 and rows[-1].endswith(",half_turn")
