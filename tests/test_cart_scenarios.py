"""Specs of the §5.3 scenarios run on the cart: wall following along the kernel of the skirting-board lines
and the rotation about the corner edge, with exact features (ground truth) and on rendered images.

The paper-precision specs run on the kinematic base (``cart.base = "kinematic"``, the ideal nonholonomic
reference); the scenarios' default, the cart on its wheels, is specified by the ``wheels`` tests at the end."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from vservo_sim.app import cli
from vservo_sim.geometry import inverse, thetau
from vservo_sim.loop.runner import run
from vservo_sim.robots.cart import Cart
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import load_scenario

SMALL = {"camera.width": 320, "camera.height": 240}
KINEMATIC = {"cart.base": "kinematic"}


def _run(name: str, features: str, iterations: int | None = None, **overrides):
    sc = load_scenario(name, {"cart.features": features, **SMALL, **KINEMATIC, **overrides})
    plant = make_plant(sc)
    try:
        wMc0 = plant.wMc
        result = run(sc, plant=plant, max_iterations=iterations)
        wMc = plant.wMc
        s_true = np.array([plant.features.project(M) for M in result.cMo])
    finally:
        plant.close()
    return sc, plant, result, wMc0, wMc, s_true


def _rotation_deg(A: np.ndarray, B: np.ndarray) -> float:
    return float(np.rad2deg(np.linalg.norm(pin.log3(A[:3, :3].T @ B[:3, :3]))))


@pytest.fixture(scope="module")
def wall_exact():
    return _run("wall_following", "exact")


@pytest.fixture(scope="module")
def corner_exact():
    return _run("corner", "exact")


def test_wall_following_keeps_the_lines_at_their_desired_value(wall_exact):
    """Along the kernel screw the skirting-board lines stay at s_d (within 2e-3, about 0.4 px)."""
    sc, _, result, *_ = wall_exact
    assert result.status in ("converged", "max_iterations")
    assert result.error_norm.max() < 2e-3


def test_wall_following_translates_the_camera_along_the_wall(wall_exact):
    """The camera moves 0.4 m (0.1 m/s for 4 s) along the wall (+x), not towards it, without turning."""
    sc, _, result, wMc0, wMc, _ = wall_exact
    d = wMc[:3, 3] - wMc0[:3, 3]
    expected = sc.secondary.speed * result.summary["sim_time"]
    assert d[0] == pytest.approx(expected, rel=0.01)
    assert abs(d[1]) < 1e-3 and abs(d[2]) < 1e-3  # distance to the wall (y) and height kept
    assert _rotation_deg(wMc0, wMc) < 0.05


def test_the_cart_manoeuvres_to_slide_its_camera_along_the_wall(wall_exact):
    """The base turns and the arm's pan joint counter-turns: the camera's motion is not the base's."""
    sc, plant, *_ = wall_exact
    q = np.array(plant.history["q"])
    dq = q[-1] - plant.q0
    assert abs(np.rad2deg(dq[2])) > 30.0  # heading
    assert abs(np.rad2deg(dq[3])) > 30.0  # q1
    assert abs(dq[2] + dq[3]) < np.deg2rad(1.0)  # the camera's yaw is kept
    assert plant.summary()["tracking_error_max"]["base_xy_m"] < 1e-3


def test_corner_rotation_keeps_the_camera_distance_to_the_edge(corner_exact):
    """About the corner edge (x = y = 0) the camera keeps its distance (1 mm) and turns by the screw's angle."""
    sc, _, result, wMc0, wMc, _ = corner_exact
    r0, r1 = np.hypot(*wMc0[:2, 3]), np.hypot(*wMc[:2, 3])
    assert abs(r1 - r0) < 1e-3
    assert abs(wMc[2, 3] - wMc0[2, 3]) < 1e-3
    angle = np.arctan2(wMc[1, 3], wMc[0, 3]) - np.arctan2(wMc0[1, 3], wMc0[0, 3])
    speed, T = sc.secondary.speed, result.summary["sim_time"]
    omega = speed / np.sqrt(1.0 + r0**2)  # the unit kernel screw (|v| = r |omega|)
    assert abs(angle) == pytest.approx(omega * T, rel=0.02)
    assert _rotation_deg(wMc0, wMc) == pytest.approx(np.rad2deg(abs(angle)), abs=0.1)
    assert result.error_norm.max() < 2e-3


def test_rendered_wall_following_tracks_both_lines_and_slides_along_the_wall():
    """On 320x240 rendered images the lines are tracked (0.1 px) and the camera slides along the wall."""
    sc, plant, result, wMc0, wMc, s_true = _run("wall_following", "rendered", 40)
    assert result.status in ("converged", "max_iterations"), result.summary["message"]
    err = result.summary["extraction_error"]["line"]
    assert err["rho_px"]["max"] < 0.1 and err["theta_deg"]["max"] < 0.05
    d = wMc[:3, 3] - wMc0[:3, 3]
    assert d[0] == pytest.approx(sc.secondary.speed * result.summary["sim_time"], rel=0.02)
    assert abs(d[1]) < 2e-3 and abs(d[2]) < 2e-3
    assert np.abs(s_true - sc.s_d).max() < 3e-3


def test_rendered_corner_keeps_the_segment_and_the_distance_to_the_edge():
    """On 320x240 rendered images the corner segment is tracked and the camera circles the edge (5 mm)."""
    sc, plant, result, wMc0, wMc, s_true = _run("corner", "rendered", 40)
    assert result.status in ("converged", "max_iterations"), result.summary["message"]
    assert result.summary["extraction_error"]["segment"]["centre_px"]["max"] < 1.0
    assert abs(np.hypot(*wMc[:2, 3]) - np.hypot(*wMc0[:2, 3])) < 5e-3
    assert _rotation_deg(wMc0, wMc) > 5.0


def test_the_cart_realises_the_free_cameras_run():
    """The cart (exact features) ends where the ideal free-flying camera of the same scenario ends (2 mm)."""
    sc = load_scenario("corner", {"cart.features": "exact", **SMALL, **KINEMATIC})
    cart, ideal = run(sc), run(sc, plant=make_plant(sc, ideal=True))
    np.testing.assert_allclose(cart.cMo[-1][:3, 3], ideal.cMo[-1][:3, 3], atol=2e-3)


def test_vservo_sim_run_wall_following_exits_0(tmp_path):
    """`vservo-sim run wall_following` runs on the rendered cart and writes its summary."""
    assert cli.main(["run", "wall_following", "--quiet", "--max-iter", "5", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["robot"] == "cart" and summary["plant"]["features_from"] == "rendered"


def test_vservo_sim_linkage_wall_following_reports_the_prismatic_linkage(capsys):
    """`vservo-sim linkage wall_following --json`: prismatic, class 1, wz fixed."""
    assert cli.main(["linkage", "wall_following", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["name"] == "prismatic" and report["class"] == 1 and report["allowed_dim"] == 5


def test_from_a_perturbed_start_the_cart_brings_the_lines_back_to_s_d_while_sliding():
    """From a start a few cm and degrees off, the lines reach s_d (error / 10 in 6 s) while the camera slides."""
    sc0 = load_scenario("wall_following")
    q0 = np.array(sc0.section("cart").q0) + np.array([0.03, -0.04, 0.05, -0.05, 0.06, -0.05])
    cMo = inverse(Cart().camera_pose(q0))
    start = {"t": cMo[:3, 3].tolist(), "thetau_deg": np.rad2deg(thetau(cMo)).tolist()}
    sc, plant, result, wMc0, wMc, _ = _run(
        "wall_following", "exact", 150, **{"cart.q0": q0.tolist(), "start.cMo": start}
    )
    assert result.error_norm[-1] < 0.1 * result.error_norm[0]
    assert wMc[0, 3] - wMc0[0, 3] > 0.5


# -- the default base: the cart on its wheels ---------------------------------------------------------------


def test_wall_following_on_wheels_slides_along_the_wall_with_the_lines_kept():
    """base = "wheels" (the default): the lines stay within 2e-2 of s_d (the start transient: the wheels' motors
    cannot follow a step in speed), the camera slides 0.38 m or more along the wall, within 5 mm of it."""
    sc, plant, result, wMc0, wMc, _ = _run("wall_following", "exact", **{"cart.base": "wheels"})
    assert result.status in ("converged", "max_iterations"), result.summary["message"]
    assert result.error_norm.max() < 2e-2
    d = wMc[:3, 3] - wMc0[:3, 3]
    assert d[0] > 0.38 and abs(d[1]) < 5e-3 and abs(d[2]) < 5e-3
    assert result.summary["plant"]["wheel_slip_m_s"]["periods_over_stop"] == 0


def test_corner_on_wheels_circles_the_edge():
    """base = "wheels": about the corner edge the camera keeps its distance within 5 mm."""
    sc, plant, result, wMc0, wMc, _ = _run("corner", "exact", **{"cart.base": "wheels"})
    assert result.status in ("converged", "max_iterations"), result.summary["message"]
    assert abs(np.hypot(*wMc[:2, 3]) - np.hypot(*wMc0[:2, 3])) < 5e-3
    assert _rotation_deg(wMc0, wMc) > 15.0
