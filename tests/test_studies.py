"""The claims of docs/studies/, checked on the scenarios the studies use (the figures come from `make studies`)."""

from __future__ import annotations

import numpy as np

from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.scenario.task import make_task
from vservo_sim.sim.batch import run_batch
from vservo_sim.sweep.spec import start_pose


def inverse_condition(features, centre) -> float:
    cMo = np.eye(4)
    cMo[:3, 3] = -np.asarray(centre, dtype=float)
    sv = np.linalg.svd(features.interaction(cMo), compute_uv=False)
    return sv[-1] / sv[0]


def test_three_points_lose_rank_on_the_cylinder_through_them_and_four_coplanar_points_do_not():
    """§3.3: with the optical centre on the cylinder through the 3 points perpendicular to their plane (here
    radius 0.1 sqrt 2 about the origin), L is singular at any height; off it, and for 4 points, it is not."""
    three, four = load_scenario("three_points").features, load_scenario("rigid").features
    r = 0.1 * np.sqrt(2.0)
    for a, h in ((0.3, 0.5), (2.0, 0.8), (4.0, 1.5)):
        on = [r * np.cos(a), r * np.sin(a), -h]
        assert inverse_condition(three, on) < 1e-12
        assert inverse_condition(four, on) > 1e-3
    for off in ([0.05, 0.02, -0.5], [0.3, 0.0, -0.5], [0.9 * r, 0.0, -0.5]):
        assert inverse_condition(three, off) > 1e-4


def test_four_points_rotated_about_the_optical_axis_desired_L_is_lost_current_retreats_mean_turns():
    """At 150 deg: desired L advances into the target (lost), current L converges after a retreat beyond
    twice the start distance, mean L converges without moving away (rotation about the optical axis)."""
    sc = load_scenario("rigid")
    S = start_pose(sc.desired_cMo, roll_deg=150.0)[None]
    res = {m: run_batch(sc, start_cMo=S, interaction=m, task=make_task(sc)) for m in ("desired", "current", "mean")}
    assert res["desired"].status == ["lost"]
    assert res["current"].status == ["converged"] and res["current"].max_distance[0] > 2.0
    assert res["mean"].status == ["converged"] and res["mean"].max_distance[0] < 1.0 + 1e-9


def test_at_exactly_pi_current_L_retreats_without_end_a_local_minimum_of_image_based_control():
    """Rotated by pi, current L sends the camera back along the optical axis until the run ends unconverged."""
    sc = load_scenario("rigid", {"task.interaction": "current"})
    b = run_batch(sc, start_cMo=start_pose(sc.desired_cMo, roll_deg=180.0)[None], task=make_task(sc))
    assert b.status == ["max_iterations"] and b.max_distance[0] > 1e3 and b.final_error_norm[0] > 0.1


def test_three_points_reach_the_desired_pose_from_inside_the_singular_cylinder_and_another_pose_from_outside():
    """docs/studies/p3p.md: the desired pose (A) is the only one of the four P3P poses inside the cylinder
    through the points; starts inside reach it, starts outside converge in the image at another of the four;
    four coplanar points reach their single pose from the same starts."""
    from vservo_sim.vision.p3p import p3p_poses, project

    sc = load_scenario("three_points")
    P = np.stack([f.xyz for f in sc.features.features])
    poses = p3p_poses(P, project(sc.desired_cMo, P))
    radius = 0.1 * np.sqrt(2.0)
    axis_distance = [float(np.hypot(*(-M[:3, :3].T @ M[:3, 3])[:2])) for M in poses]
    assert axis_distance[0] < 1e-9 and min(axis_distance[1:]) > 1.9 * radius
    inside = [(3.0, 0.0), (-4.0, 4.0), (0.0, -6.0)]
    outside = [(20.0, 0.0), (-30.0, 15.0), (10.0, -30.0), (35.0, 20.0), (-20.0, -20.0)]
    S = np.stack([start_pose(sc.desired_cMo, a, e) for a, e in inside + outside])
    b = run_batch(sc, start_cMo=S, task=make_task(sc))
    assert b.status == ["converged"] * len(S)
    reached = [int(np.argmin([np.abs(M - Q).max() for Q in poses])) for M in b.final_cMo]
    assert reached[: len(inside)] == [0] * len(inside) and 0 not in reached[len(inside) :]
    assert [v["reached_desired_pose"] for v in b.pose_verdict] == [True] * len(inside) + [False] * len(outside)
    rigid = load_scenario("rigid", {"task.interaction": "current"})
    b4 = run_batch(rigid, start_cMo=S, task=make_task(rigid))
    assert b4.status == ["converged"] * len(S) and all(v["reached_desired_pose"] for v in b4.pose_verdict)
