"""The pose verdict of every run: the final pose error against the desired pose, split along ker L(s_d) (the
task's free motions) and outside it, and whether the run reached the desired pose or another one with the same
image (§3.3: three points have up to four)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vservo_sim.app.commands.run import summary_table
from vservo_sim.geometry import exp_twist, inverse
from vservo_sim.linkage.pose_error import NO_DESIRED_POSE, kernel_basis, pose_verdicts
from vservo_sim.loop.runner import run
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import ScenarioError, load_scenario
from vservo_sim.scenario.task import make_task
from vservo_sim.scenario.verdict import scenario_pose_verdicts
from vservo_sim.sim.batch import run_batch
from vservo_sim.sweep.chunk import run_chunk
from vservo_sim.sweep.spec import start_pose
from vservo_sim.vision.p3p import p3p_poses, project


def ideal_run(name: str, overrides: dict | None = None):
    sc = load_scenario(name, overrides)
    return run(sc, plant=make_plant(sc, ideal=True))


def final_pose_after(cdMo: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """``cMo`` of the camera moved from the desired pose by the constant twist ``xi`` for unit time:
    ``cdMc = exp(xi)``."""
    return inverse(exp_twist(xi)) @ cdMo


@pytest.mark.parametrize("name", ["revolute", "prismatic", "plane", "cylinder"])
def test_a_pose_reached_by_a_free_motion_has_no_part_outside_the_kernel(name):
    """A large motion along ker L(s_d) (30 deg, 0.3 m): all of it along the kernel, none outside, and the
    image there is s_d (the free motions of the linkage keep the features)."""
    sc = load_scenario(name)
    K = kernel_basis(sc.L_desired())
    assert K.shape[1] >= 1
    xi = K @ np.linspace(1.0, 0.5, K.shape[1])
    xi *= 0.5 / np.linalg.norm(xi)
    (v,) = pose_verdicts(final_pose_after(sc.desired_cMo, xi), sc.desired_cMo, sc.L_desired())
    err = v["pose_error"]
    assert err["outside_kernel"]["translation_m"] < 1e-12 and err["outside_kernel"]["rotation_deg"] < 1e-10
    np.testing.assert_allclose(err["along_kernel"]["twist"], xi, atol=1e-12)
    assert err["translation_m"] > 0.05 or err["rotation_deg"] > 5.0
    assert v["reached_desired_pose"] is True
    assert np.abs(sc.features.project(final_pose_after(sc.desired_cMo, xi)) - sc.s_d).max() < 1e-9


@pytest.mark.parametrize("name", ["revolute", "plane", "three_points"])
def test_a_pose_error_in_the_row_space_of_L_is_all_outside_the_kernel(name):
    """A twist ``L^T y`` (orthogonal to ker L): nothing along the kernel, all of it outside, and the verdict
    says the camera is not at the desired pose, with the distance."""
    sc = load_scenario(name)
    L = sc.L_desired()
    xi = L.T @ np.linspace(-1.0, 1.0, L.shape[0])
    xi *= 0.05 / np.linalg.norm(xi)
    (v,) = pose_verdicts(final_pose_after(sc.desired_cMo, xi), sc.desired_cMo, L)
    err = v["pose_error"]
    assert err["along_kernel"]["translation_m"] < 1e-12 and err["along_kernel"]["rotation_deg"] < 1e-10
    np.testing.assert_allclose(err["outside_kernel"]["twist"], xi, atol=1e-12)
    assert err["outside_kernel"]["translation_m"] == pytest.approx(np.linalg.norm(xi[:3]), abs=1e-12)
    assert err["outside_kernel"]["rotation_deg"] == pytest.approx(math.degrees(np.linalg.norm(xi[3:])), abs=1e-10)
    assert v["reached_desired_pose"] is False and "outside ker L" in v["pose_verdict"]


def test_the_total_error_is_the_distance_of_the_optical_centres_and_the_angle_between_the_frames():
    sc = load_scenario("rigid")
    xi = np.array([0.1, -0.2, 0.05, 0.0, 0.0, math.radians(20.0)])  # a translation, then a turn about z
    cMo = final_pose_after(sc.desired_cMo, xi)
    (v,) = pose_verdicts(cMo, sc.desired_cMo, sc.L_desired())
    centre = lambda M: -M[:3, :3].T @ M[:3, 3]  # noqa: E731 (object frame)
    assert v["pose_error"]["translation_m"] == pytest.approx(np.linalg.norm(centre(cMo) - centre(sc.desired_cMo)))
    assert v["pose_error"]["rotation_deg"] == pytest.approx(20.0)


def test_three_points_converge_in_the_image_to_another_pose_and_the_verdict_says_so():
    """§3.3: the shipped run converges (||s - s_d|| < 1e-6) at a pose 16 deg and 0.28 m from the desired one,
    which is one of the other P3P poses of the desired image: reached_desired_pose is false, with the distance."""
    r = ideal_run("three_points")
    s = r.summary
    assert s["status"] == "converged" and s["final_error_norm"] < 1e-6
    assert s["reached_desired_pose"] is False
    out = s["pose_error"]["outside_kernel"]
    assert out["rotation_deg"] == pytest.approx(16.13, abs=0.01)
    assert out["translation_m"] == pytest.approx(0.283, abs=1e-3)
    assert s["pose_error"]["kernel_dim"] == 0 and s["pose_error"]["along_kernel"]["translation_m"] == 0.0
    assert "0.283 m and 16.1 deg outside ker L(s_d)" in s["pose_verdict"]
    sc = load_scenario("three_points")
    P = np.stack([f.xyz for f in sc.features.features])
    others = p3p_poses(P, project(sc.desired_cMo, P))
    final = r.cMo[-1]
    assert min(np.abs(final - M).max() for M in others) < 1e-5


def test_rigid_four_points_reach_the_desired_pose():
    s = ideal_run("rigid").summary
    assert s["status"] == "converged" and s["reached_desired_pose"] is True
    assert s["pose_error"]["outside_kernel"]["translation_m"] < 1e-5


def test_a_tolerance_from_the_scenario_decides_the_verdict():
    """task.pose_tolerance: three points' other pose counts as reached under a 1 m / 20 deg tolerance."""
    s = ideal_run("three_points", {"task.pose_tolerance": {"translation_m": 1.0, "rotation_deg": 20.0}}).summary
    assert s["reached_desired_pose"] is True
    with pytest.raises(ScenarioError, match="pose_tolerance"):
        load_scenario("three_points", {"task.pose_tolerance.rotation_deg": -1.0})


def test_a_desired_given_as_s_alone_has_no_pose_to_compare_with():
    s = ideal_run("tracking", {"task.stop.max_iterations": 5}).summary
    assert s["pose_error"] is None and s["reached_desired_pose"] is None
    assert s["pose_verdict"] == NO_DESIRED_POSE


def test_a_final_pose_that_is_not_finite_is_not_the_desired_pose():
    sc = load_scenario("rigid")
    bad = np.full((4, 4), np.nan)
    good, nan = pose_verdicts(np.stack([sc.desired_cMo, bad]), sc.desired_cMo, sc.L_desired())
    assert good["reached_desired_pose"] is True and nan["reached_desired_pose"] is False
    assert nan["pose_error"] is None


def test_the_batch_gives_each_run_the_single_runs_verdict():
    """run_batch's pose_verdict is the summary's, run by run (starts reaching different P3P poses)."""
    sc = load_scenario("three_points")
    starts = np.stack([start_pose(sc.desired_cMo, a, e) for a, e in ((0.0, 3.0), (-30.0, 10.0), (25.0, -20.0))])
    b = run_batch(sc, start_cMo=starts, task=make_task(sc))
    reached = []
    for S, v in zip(starts, b.pose_verdict):
        one = sc.replace(start_cMo=S)
        s = run(one, plant=make_plant(one, ideal=True)).summary
        assert s["reached_desired_pose"] == v["reached_desired_pose"] and s["pose_verdict"] == v["pose_verdict"]
        out_single, out_batch = (x["pose_error"]["outside_kernel"]["twist"] for x in (s, v))
        np.testing.assert_allclose(out_single, out_batch, atol=1e-9)
        reached.append(v["reached_desired_pose"])
    assert reached == [True, False, False]
    assert scenario_pose_verdicts(sc, b.final_cMo) == b.pose_verdict


def test_the_sweep_table_has_the_verdict_columns():
    sc = load_scenario("three_points")
    cols = run_chunk("three_points", {}, [0, 1], {"azimuth_deg": [0.0, -30.0], "elevation_deg": [3.0, 10.0]}, None)
    assert cols["reached_desired_pose"] == [True, False]
    assert cols["outside_kernel_deg"][0] < 1e-2 and cols["outside_kernel_deg"][1] == pytest.approx(16.1, abs=0.1)
    assert cols["along_kernel_m"] == [0.0, 0.0]  # three points: a rigid linkage, no free motion
    assert sc.desired_cMo is not None


def test_the_run_table_shows_the_verdict():
    from rich.console import Console

    console = Console(width=200, record=True)
    console.print(summary_table(ideal_run("three_points")))
    text = console.export_text()
    assert "reached desired pose" in text and "NO" in text and "16.1 deg" in text


def test_p3p_gives_four_poses_of_the_three_points_image_each_projecting_to_s_d():
    """The desired image of three_points has four poses (the desired one first: no rotation), each giving
    s_d back exactly; four coplanar points have one."""
    sc = load_scenario("three_points")
    P = np.stack([f.xyz for f in sc.features.features])
    poses = p3p_poses(P, project(sc.desired_cMo, P))
    assert len(poses) == 4
    assert np.abs(poses[0] - sc.desired_cMo).max() < 1e-9
    for M in poses:
        assert np.abs(sc.features.project(M) - sc.s_d).max() < 1e-9
    assert min(np.abs(a - b).max() for i, a in enumerate(poses) for b in poses[i + 1 :]) > 0.05


def test_a_sweep_says_how_many_runs_reached_the_desired_pose(tmp_path, capsys):
    """summary.json and the command's last lines: the share of runs at the desired pose, and how many converged
    in the image at another pose (three points: all but the start at the desired pose's side)."""
    import json

    from vservo_sim.app import cli

    out = tmp_path / "sw"
    assert cli.main(["sweep", "three_points", "--grid", "azimuth_deg=0,30", "--out", str(out), "--workers", "1"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["reached_desired_pose_fraction"] == 0.5 and s["converged_elsewhere"] == 1
    printed = capsys.readouterr().out
    assert "reached the desired pose: 50.0 % of the runs; 1 converged in the image at another pose" in printed
