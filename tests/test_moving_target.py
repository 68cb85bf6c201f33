"""A moving target (Eq. 47): the laws of [target_motion], the ideal camera and the rendered arm's mocap target."""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.app import cli
from vservo_sim.geometry import inverse
from vservo_sim.loop.runner import run
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import SCENARIO_DIR, load_scenario
from vservo_sim.scenario.schema import CircleMotion, ConstantMotion
from vservo_sim.sim.motion import circle_basis, target_motion_law
from vservo_sim.sim.world import SceneError, World

# -- the laws --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("axis", [[0, 0, 1], [1, 0, 0], [0.3, -0.4, 0.8]])
def test_circle_runs_round_its_centre_at_its_radius_and_keeps_the_axes(axis):
    """The circle law starts at the identity, stays at radius r from its centre in the plane normal to the axis,
    turns counter-clockwise about the axis at f turns/s, and never rotates the frame."""
    r, f = 0.1, 0.25
    law = target_motion_law(CircleMotion(law="circle", radius=r, frequency=f, axis=axis))
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    a, _ = circle_basis(axis)
    centre = -r * a
    np.testing.assert_allclose(law(0.0), np.eye(4), atol=1e-15)
    ts = np.linspace(0.0, 1.0 / f, 17)
    p = np.array([law(t)[:3, 3] for t in ts])
    np.testing.assert_allclose(np.linalg.norm(p - centre, axis=1), r, atol=1e-12)
    np.testing.assert_allclose(p @ n, 0.0, atol=1e-12)
    np.testing.assert_allclose(p[-1], p[0], atol=1e-12)  # one turn per 1/f seconds
    for t in ts:
        np.testing.assert_allclose(law(t)[:3, :3], np.eye(3), atol=1e-15)
    # counter-clockwise about the axis: (p(t) - c) x (p(t + dt) - c) points along n
    assert np.cross(p[1] - centre, p[2] - centre) @ n > 0


def test_constant_law_is_the_exponential_of_the_twist():
    V = np.array([0.05, 0.03, 0.0, 0.0, 0.0, 0.2])
    law = target_motion_law(ConstantMotion(law="constant", velocity=list(V)))
    M = law(2.0)
    np.testing.assert_allclose(M[:3, 3] @ np.array([0, 0, 1.0]), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.arccos((np.trace(M[:3, :3]) - 1) / 2), 0.4, atol=1e-12)


def test_a_circle_with_a_null_axis_is_refused_naming_the_key(tmp_path):
    sc = {"target_motion": {"law": "circle", "radius": 0.1, "frequency": 0.1, "axis": [0, 0, 0]}}
    with pytest.raises(Exception, match="target_motion.*axis"):
        load_scenario("tracking", sc)


# -- the ideal camera ------------------------------------------------------------------------------------------


def test_feedforward_removes_the_lag_round_a_circle_on_the_ideal_camera():
    """Round a circle, the estimated target motion fed forward (Eq. 47) cuts the steady error tenfold and more."""
    err = {}
    for f in ("none", "abg"):
        r = run(load_scenario("tracking_ur5", {"robot": "ideal", "task.feedforward.filter": f}))
        err[f] = r.error_norm[len(r.error_norm) // 2 :].mean()
    assert err["none"] > 0.05  # the lag V / lambda of a proportional law: 3.1 cm/s at lambda = 1
    assert err["abg"] < 0.02 * err["none"]


# -- the rendered arm ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def moving_world():
    w = World("ur5_points", width=160, height=120, moving_target=True)
    yield w
    w.close()


def test_a_moving_world_places_its_mocap_target_and_resets_it(moving_world):
    w = moving_world
    wMo0 = w.wMo
    M = np.eye(4)
    M[:3, 3] = [0.05, -0.02, 0.0]
    w.place_target(wMo0 @ M)
    np.testing.assert_allclose(w.wMo, wMo0 @ M, atol=1e-12)
    np.testing.assert_allclose(w.cMo_true, inverse(w.wMc) @ wMo0 @ M, atol=1e-12)
    w.reset(w.q)
    np.testing.assert_allclose(w.wMo, wMo0, atol=1e-12)


def test_a_still_world_refuses_to_move_its_target():
    w = World("ur5_points", width=160, height=120)
    try:
        assert not w.moving_target
        with pytest.raises(ValueError, match="moving_target"):
            w.place_target(np.eye(4))
    finally:
        w.close()


def test_only_a_child_of_the_world_can_move(tmp_path):
    scene = tmp_path / "nested.xml"
    ur5 = (World.ROBOT_MJCF).resolve()
    scene.write_text(
        f"""<mujoco><include file="{ur5}"/><worldbody><body name="holder" pos="0.5 0 -0.9">
        <body name="target"><geom type="sphere" size="0.05"/></body></body></worldbody></mujoco>"""
    )
    with pytest.raises(SceneError, match="child of the world"):
        World(scene, width=64, height=48, moving_target=True)


def test_the_rendered_target_follows_the_scenario_path():
    """On the UR5 the target body is where [target_motion] puts it at every period: wMo(t) = wMo0 M(t)."""
    sc = load_scenario(
        "tracking_ur5",
        {"task.stop.max_iterations": 5, "camera.width": 320, "camera.height": 240, "task.feedforward.filter": "none"},
    )
    plant = make_plant(sc)
    try:
        wMo0 = plant.wMo
        law = target_motion_law(sc.target_motion)
        for k in range(1, 4):
            plant.apply(np.zeros(6))
            np.testing.assert_allclose(plant.wMo, wMo0 @ law(k * sc.dt), atol=1e-9)
        assert np.linalg.norm(plant.wMo[:3, 3] - wMo0[:3, 3]) > 1e-3
    finally:
        plant.close()


@pytest.mark.slow
def test_feedforward_from_rendered_features_removes_the_lag_on_the_ur5():
    """On the rendered UR5 the estimators work from the extracted features: the alpha-beta-gamma feed-forward of the
    shipped scenario, and its Kalman filter tuned for the noise, cut the steady error round the circle tenfold
    against none."""
    err = {}
    for f in ("none", "abg", "kalman"):
        ov = {"task.feedforward.filter": f, "task.stop.max_iterations": 150, "camera.width": 320, "camera.height": 240}
        r = run(load_scenario("tracking_ur5", ov))
        assert r.status == "max_iterations"
        err[f] = r.error_norm[100:].mean()
    assert err["none"] > 0.04
    assert err["abg"] < 0.1 * err["none"]
    assert err["kalman"] < 0.1 * err["none"]


def test_the_cart_refuses_a_moving_target_in_one_line(tmp_path, capsys):
    text = (SCENARIO_DIR / "wall_following.toml").read_text()
    path = tmp_path / "moving_wall.toml"
    path.write_text(text + '\n[target_motion]\nlaw = "constant"\nvelocity = [0.01, 0, 0, 0, 0, 0]\n')
    code = cli.main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "target_motion" in err and len(err.strip().splitlines()) == 1
