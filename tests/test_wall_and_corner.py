"""Specs of paper §5.3 as one sequence on the cart (vservo_sim.sim.wall_and_corner): wall following, the arm's
half-turn, then the turn about the corner from wherever the wall phase left the cart, on both bases, measured
against ground truth. (The 640x480 figures come from benchmarks/bench_wall_and_corner.py.)"""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.sim.cart import CartPlant, cart_world
from vservo_sim.sim.wall_and_corner import (
    WallAndCornerPlan,
    corner_features,
    half_turn_target,
    kernel_screw,
    run_wall_and_corner,
    wall_features,
)


def _sequence(base: str, rendered: bool, plan: WallAndCornerPlan | None = None):
    plan = plan or WallAndCornerPlan()
    world = cart_world(base, width=320, height=240, fovy_deg=60.0)
    plant = CartPlant(world, wall_features(), plan.dt, np.array(plan.q0), rendered=rendered)
    try:
        records = run_wall_and_corner(plant, plan)
        summary = plant.summary()
    finally:
        plant.close()
    return {r.name: r for r in records}, summary


@pytest.fixture(scope="module", params=["wheels", "kinematic"])
def exact(request):
    return request.param, *_sequence(request.param, rendered=False)


def test_the_three_phases_run_to_their_end(exact):
    """wall, half_turn, corner: each ends ok, no collision, no slip stop."""
    base, rec, summary = exact
    assert list(rec) == ["wall", "half_turn", "corner"]
    assert all(r.status == "ok" for r in rec.values()), {k: r.message for k, r in rec.items()}
    assert summary["collision"] is None


def test_wall_phase_slides_along_the_wall_at_a_constant_distance_and_height(exact):
    """Ground truth: distance to wall A and height within 1 cm (max - min), at least 0.4 m along the wall."""
    _, rec, _ = exact
    m = rec["wall"].metrics
    assert m["wall_distance_range_m"] <= 0.01
    assert m["height_range_m"] <= 0.01
    assert m["travel_m"] >= 0.4


def test_the_half_turn_brings_q1_round_by_pi_and_q2_q3_to_zero_with_the_base_still(exact):
    """The joint move ends at (q1 + pi, 0, 0) of where the wall phase left the arm."""
    _, rec, _ = exact
    move = rec["half_turn"]
    q_from = np.array(move.settings["from"])
    np.testing.assert_allclose(move.settings["target"], [q_from[0] + np.pi, 0.0, 0.0])
    assert move.metrics["joint_error_rad"] < 3e-3


def test_the_corner_phase_starts_where_the_joint_move_left_the_camera(exact):
    """No pose chosen by hand: each phase's first position is the previous phase's last."""
    _, rec, _ = exact
    np.testing.assert_allclose(rec["half_turn"].positions[0], rec["wall"].positions[-1])
    np.testing.assert_allclose(rec["corner"].positions[0], rec["half_turn"].positions[-1])


def test_corner_phase_circles_the_edge_60_degrees_at_a_constant_distance(exact):
    """Ground truth: distance to the corner edge within 1 cm, bearing swept at least 60 degrees into the room."""
    _, rec, _ = exact
    m = rec["corner"].metrics
    assert m["corner_distance_range_m"] <= 0.01
    assert m["corner_bearing_sweep_deg"] >= 60.0
    assert m["corner_turn_deg"] > 0.0  # counter-clockwise: away from wall A, into the room


def test_rendered_sequence_on_wheels_meets_the_targets_at_320x240():
    """The whole sequence on rendered 320x240 images on the wheeled cart: the segment stays tracked."""
    rec, summary = _sequence("wheels", rendered=True)
    assert [r.status for r in rec.values()] == ["ok", "ok", "ok"], {k: r.message for k, r in rec.items()}
    w, c = rec["wall"].metrics, rec["corner"].metrics
    assert w["wall_distance_range_m"] <= 0.01 and w["height_range_m"] <= 0.01 and w["travel_m"] >= 0.4
    assert c["corner_distance_range_m"] <= 0.01 and c["corner_bearing_sweep_deg"] >= 60.0
    assert summary["wheel_slip_m_s"]["periods_over_stop"] == 0


def test_half_turn_target_is_q1_plus_pi_and_level():
    np.testing.assert_allclose(half_turn_target([-3.0, -0.7, 0.01]), [np.pi - 3.0, 0.0, 0.0])


def test_the_kernel_screws_are_the_wall_translation_and_the_rotation_about_the_edge():
    """At the wall start the screw translates along +x (world); at a level camera the corner screw turns
    counter-clockwise about the vertical (world z)."""
    world = cart_world("kinematic", width=64, height=48)
    try:
        world.reset(np.array(WallAndCornerPlan().q0))
        cMo = world.cMo_true
        k = kernel_screw(wall_features(), cMo, [1.0, 0.0, 0.0], rotation=False)
        assert np.linalg.norm(k[3:]) < 1e-9
        np.testing.assert_allclose(cMo[:3, :3].T @ k[:3], [1.0, 0.0, 0.0], atol=1e-9)
        world.reset(np.r_[-2.2, -0.6, 0.2, 0.0, 0.0, 0.0])
        cMo = world.cMo_true
        k = kernel_screw(corner_features(), cMo, [0.0, 0.0, 1.0], rotation=True)
        w_world = cMo[:3, :3].T @ k[3:]
        assert w_world[2] > 0 and np.linalg.norm(w_world[:2]) < 1e-9
    finally:
        world.close()
