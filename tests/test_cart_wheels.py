"""Specs of the cart on its wheels (``[cart] base = "wheels"``), of contacts with the room (collisions), wheel
slip, the joint-space command and the bad cases of the cart plant."""

from __future__ import annotations

import importlib.util
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

from vservo_sim.features import FeatureSet
from vservo_sim.loop.runner import run
from vservo_sim.robots.cart import PAPER_ARM_Q, Cart
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import ScenarioError, load_scenario
from vservo_sim.sim.cart import CartPlant, cart_world
from vservo_sim.sim.cart_wheels import WheelGeometry, wheel_speeds

ROOT = Path(__file__).resolve().parents[1]
WHEELS_XML = ROOT / "models" / "cart" / "cart_wheels.xml"
SMALL = {"camera.width": 320, "camera.height": 240}
#: Somewhere in the room, clear of the walls.
MID_ROOM = np.r_[-2.0, -1.8, 0.3, PAPER_ARM_Q]


def wall_features() -> FeatureSet:
    """The wall phase's two skirting-board lines (scenarios/wall_and_corner.toml)."""
    return load_scenario("wall_and_corner").phases[0].features


def corner_features() -> FeatureSet:
    """The corner phase's vertical segment (scenarios/wall_and_corner.toml)."""
    return load_scenario("wall_and_corner").phases[2].features


def _make_cart_module():
    spec = importlib.util.spec_from_file_location("make_cart", ROOT / "models" / "make_cart.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def wheeled():
    world = cart_world("wheels", width=64, height=48)
    yield world
    world.close()


# -- geometry ---------------------------------------------------------------------------------------------


def test_wheel_radius_and_track_are_read_from_the_mjcf():
    """The controller's r and b are the MJCF's: the tyres' radius and the wheel bodies' distance (0.1, 0.5 m)."""
    root = ET.parse(WHEELS_XML).getroot()
    bodies = {b.get("name"): b for b in root.iter("body")}
    y = [float(bodies[w].get("pos").split()[1]) for w in ("wheel_left", "wheel_right")]
    tyre = {g.get("name"): g for g in root.iter("geom")}["wheel_left_tyre"]
    geo = WheelGeometry.from_model(mujoco.MjModel.from_xml_path(str(WHEELS_XML)))
    assert geo.radius == pytest.approx(float(tyre.get("size")))
    assert geo.track == pytest.approx(y[0] - y[1])
    gen = _make_cart_module()
    assert (geo.radius, geo.track) == pytest.approx((gen.WHEEL_RADIUS, gen.WHEEL_TRACK))


def test_the_caster_is_a_frictionless_ball_behind_the_axle_and_the_centre_of_mass_is_inside_the_supports():
    """One caster (condim 1, no friction) behind the axle; the cart's centre of mass lies in the support triangle."""
    m = mujoco.MjModel.from_xml_path(str(WHEELS_XML))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    caster = m.geom("caster")
    assert int(caster.condim[0]) == 1 and caster.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE
    cx = float(caster.pos[0])
    assert cx < 0.0
    geo = WheelGeometry.from_model(m)
    for q1 in (np.pi, 0.0):  # the arm backward (wall phase) and forward (corner phase)
        d.qpos[m.joint("q1").qposadr[0]] = q1
        mujoco.mj_forward(m, d)
        com = d.subtree_com[m.body("chassis").id]
        assert cx < com[0] < geo.axle_x
        half_width = 0.5 * geo.track * (1.0 - com[0] / cx)
        assert abs(com[1]) < half_width - 0.05


def test_the_cart_stands_level_on_its_three_supports(wheeled):
    """After reset the only contacts are the two tyres and the caster on the floor; the chassis is level."""
    wheeled.reset(MID_ROOM)
    names = sorted(
        tuple(sorted((wheeled.model.geom(c.geom1).name, wheeled.model.geom(c.geom2).name)))
        for c in wheeled.data.contact[: wheeled.data.ncon]
    )
    assert names == [("caster", "floor"), ("floor", "wheel_left_tyre"), ("floor", "wheel_right_tyre")]
    z = wheeled.data.xmat[wheeled.model.body("chassis").id].reshape(3, 3)[:, 2]
    assert np.degrees(np.arccos(z[2])) < 0.1
    np.testing.assert_allclose(wheeled.q, MID_ROOM, atol=2e-3)


# -- rolling ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("v, omega", [(0.3, 0.0), (0.3, 0.5), (0.0, 0.8), (-0.2, -0.4)])
def test_the_chassis_rolls_at_the_commanded_v_and_omega_without_sliding_sideways(wheeled, v, omega):
    """Wheel speeds from (v, omega): after 0.5 s the measured twist is within 5 mm/s and 0.01 rad/s of the
    command and the axle midpoint's lateral speed stays under 5 mm/s (the rolling constraint)."""
    wheeled.reset(MID_ROOM)
    u = np.array([v, omega, 0.0, 0.0, 0.0])
    for _ in range(13):
        wheeled.step(u, 0.04)
    worst = np.zeros(3)
    for _ in range(25):
        wheeled.step(u, 0.04)
        tw = wheeled.base_twist()
        worst = np.maximum(worst, np.abs(tw - [v, 0.0, omega]))
        assert wheeled.period["lateral_max"] < 5e-3
    assert worst[0] < 5e-3 and worst[2] < 1e-2 and worst[1] < 5e-3
    assert wheeled.collision is None


def test_wheel_speeds_are_the_inverse_differential_drive():
    """theta_dot = (v -/+ omega b / 2) / r: turning in place spins the wheels opposite; straight, equal."""
    geo = WheelGeometry(radius=0.1, track=0.5, axle_x=0.0)
    np.testing.assert_allclose(wheel_speeds(0.3, 0.0, geo), [3.0, 3.0])
    np.testing.assert_allclose(wheel_speeds(0.0, 1.0, geo), [-2.5, 2.5])


def test_the_camera_jacobian_needs_no_base_pose():
    """J_c = J_local S is the same at every base pose (x, y, phi): the controller uses the arm's encoders only."""
    cart = Cart()
    rng = np.random.default_rng(11)
    for _ in range(5):
        arm = rng.uniform([-3, -1.2, -2], [3, 0.8, 2])
        J0 = cart.jacobian(np.r_[0.0, 0.0, 0.0, arm])
        for _ in range(3):
            base = np.r_[rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)]
            np.testing.assert_allclose(cart.jacobian(np.r_[base, arm]), J0, atol=1e-12)


# -- walls ------------------------------------------------------------------------------------------------


def _rear_y(world) -> float:
    """How far the chassis box's corners and the caster ball reach towards +y (m)."""
    m, d = world.model, world.data
    g = m.geom("chassis_box").id
    R, c, h = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g], m.geom_size[g]
    corners = [c + R @ (h * (2 * np.array(sg) - 1)) for sg in np.ndindex(2, 2, 2)]
    k = m.geom("caster").id
    return max(max(p[1] for p in corners), d.geom_xpos[k][1] + m.geom_size[k][0])


def _backing_into_wall_a(base: str):
    """The cart 0.6 m from wall A, its rear to it, driven backward at 0.3 m/s."""
    world = cart_world(base, width=64, height=48)
    plant = CartPlant(world, wall_features(), 0.04, np.r_[-2.0, -0.9, -np.pi / 2, 0.0, 0.0, 0.0], rendered=False)
    return plant


@pytest.mark.parametrize("base", ["wheels", "kinematic"])
def test_driving_into_a_wall_ends_with_collision_naming_both_bodies_and_never_passes_it(base):
    """Backing into wall A: status collision naming the chassis and wall_a; no geom of the cart gets 5 mm past."""
    plant = _backing_into_wall_a(base)
    try:
        cart, world = plant.world.cart, plant.world
        statuses = []
        for _ in range(100):
            T = cart.jacobian(plant._q_control()) @ np.array([-0.3, 0.0, 0.0, 0.0, 0.0])
            info = plant.apply(T)
            statuses.append(info.status)
            assert _rear_y(world) < 5e-3  # wall A's face is y = 0
            if info.status != "ok":
                break
        assert statuses[-1] == "collision", statuses[-5:]
        assert "'chassis'" in info.message and "'wall_a'" in info.message
        assert world.collision.depth < 5e-3
        y_before = world.q[1]
        again = plant.apply(T)  # after a collision the cart does not move on
        assert again.status == "collision" and world.q[1] == pytest.approx(y_before, abs=1e-6)
        assert plant.summary()["collision"] == info.message
    finally:
        plant.close()


def test_swinging_the_arm_into_a_wall_is_a_collision_naming_the_arm():
    """The level arm turned towards wall A (0.5 m away) hits it: the message names an arm body and wall_a."""
    world = cart_world("wheels", width=64, height=48)
    plant = CartPlant(world, wall_features(), 0.04, np.r_[-2.0, -0.6, 0.0, -np.pi / 2, 0.0, 0.0], rendered=False)
    try:
        for _ in range(100):
            info = plant.apply_joint_velocity([1.0, 0.0, 0.0])
            if info.status != "ok":
                break
        assert info.status == "collision"
        assert "'wall_a'" in info.message
        assert any(f"'{b}'" in info.message for b in ("forearm", "upper_arm"))
    finally:
        plant.close()


# -- slip -------------------------------------------------------------------------------------------------


def test_on_a_slippery_floor_the_run_stops_with_slip_instead_of_drifting():
    """wheel_friction = 0.02: the wheels spin; the run ends with status slip ('plant: slip: ...') and the summary
    reports the slip, while the same run on the normal floor has no slip to report."""
    sc = load_scenario("wall_following", {"cart.features": "exact", "cart.wheel_friction": 0.02, **SMALL})
    plant = make_plant(sc)
    try:
        result = run(sc, plant=plant, max_iterations=20)
    finally:
        plant.close()
    assert result.status == "slip" and "plant: slip" in result.summary["message"]
    slip = result.summary["plant"]["wheel_slip_m_s"]
    assert slip["max"] > slip["slip_stop"] and slip["periods_over_stop"] >= 1

    sc = load_scenario("wall_following", {"cart.features": "exact", **SMALL})
    plant = make_plant(sc)
    try:
        result = run(sc, plant=plant, max_iterations=20)
    finally:
        plant.close()
    assert result.status == "max_iterations"
    normal = result.summary["plant"]["wheel_slip_m_s"]
    assert normal["max"] < 0.5 * normal["slip_stop"] and normal["periods_over_stop"] == 0


#: The rule of the slip stop: a period in which a wheel slips faster than 0.05 m/s ends the run (status slip).
SLIP_STOP_M_S = 0.05


@pytest.mark.parametrize(
    "slip, status",
    [
        (math.nextafter(SLIP_STOP_M_S, 0.0), "ok"),
        (SLIP_STOP_M_S, "ok"),
        (math.nextafter(SLIP_STOP_M_S, 1.0), "slip"),
    ],
    ids=["just below", "at", "just above"],
)
def test_a_wheel_slipping_faster_than_0_05_m_s_stops_the_run_by_default(wheeled, monkeypatch, slip, status):
    """The default slip stop, the plant's and the schema's alike: a period whose worst wheel slip is above
    0.05 m/s ends with status slip, naming the slip; at 0.05 m/s or below it goes on."""
    assert load_scenario("wall_and_corner").section("cart").slip_stop == SLIP_STOP_M_S
    plant = CartPlant(wheeled, wall_features(), 0.04, MID_ROOM, rendered=False)
    monkeypatch.setattr(wheeled, "wheel_slip", lambda: np.array([0.0, slip]))  # what each physics step measures
    info = plant.apply(np.zeros(6))
    assert info.status == status and info.scalars["wheel_slip_m_s"] == slip
    assert (plant.stop_reason is None) == (status == "ok")
    if status == "slip":
        assert "a wheel slipped at 0.050 m/s (> slip_stop 0.05 m/s)" in info.message


def test_slip_is_reported_every_period(wheeled):
    """Each StepInfo carries the period's worst wheel slip and lateral speed (m/s)."""
    plant = CartPlant(wheeled, wall_features(), 0.04, MID_ROOM, rendered=False, slip_stop=np.inf)
    info = plant.apply(np.zeros(6))
    assert info.status == "ok"
    assert 0.0 <= info.scalars["wheel_slip_m_s"] < 1e-3 and 0.0 <= info.scalars["lateral_speed_m_s"] < 1e-3


def test_wheel_friction_on_a_kinematic_base_is_a_config_error():
    """A kinematic base has no wheels to make slip: the key is refused, naming it."""
    with pytest.raises(ScenarioError, match=r"cart: wheel_friction: only a cart on wheels"):
        load_scenario("wall_following", {"cart.base": "kinematic", "cart.wheel_friction": 0.1, **SMALL})


def test_an_unknown_base_is_a_config_error_naming_the_choices():
    with pytest.raises(ScenarioError, match=r'cart.base: expected one of wheels, kinematic, got "tracks"'):
        load_scenario("wall_following", {"cart.base": "tracks", **SMALL})


# -- the joint-space command and the encoders -------------------------------------------------------------


@pytest.mark.parametrize("base", ["wheels", "kinematic"])
def test_apply_joint_velocity_turns_the_arm_with_the_base_still(base):
    """q1 at 0.5 rad/s for 1 s: q (the encoders) moves by 0.5 rad, the base by under 2 mm and 0.2 degrees."""
    world = cart_world(base, width=64, height=48)
    plant = CartPlant(world, wall_features(), 0.04, MID_ROOM, rendered=False)
    try:
        q_arm0, base0 = plant.q.copy(), plant.ground_truth()["base"]
        for _ in range(25):
            info = plant.apply_joint_velocity([0.5, 0.0, 0.0])
            assert info.status == "ok"
        assert plant.q[0] - q_arm0[0] == pytest.approx(0.5, abs=0.01)
        base1 = plant.ground_truth()["base"]
        assert np.hypot(*(base1[:2] - base0[:2])) < 2e-3 and abs(np.degrees(base1[2] - base0[2])) < 0.2
    finally:
        plant.close()


def test_apply_joint_velocity_stops_before_a_joint_limit():
    """q2 driven down to its limit: status joint_limit naming q2, the arm stays inside the limit."""
    world = cart_world("kinematic", width=64, height=48)
    plant = CartPlant(world, wall_features(), 0.04, np.r_[-2.0, -1.8, 0.0, 0.0, -1.4, 0.0], rendered=False)
    try:
        for _ in range(20):
            info = plant.apply_joint_velocity([0.0, -1.0, 0.0])
            if info.status != "ok":
                break
        assert info.status == "joint_limit" and "q2" in info.message
        assert plant.q[1] > world.cart.q_lower[4]
    finally:
        plant.close()


# -- the bad cases of vision ------------------------------------------------------------------------------


def test_the_board_leaving_the_view_is_lost_and_the_history_is_kept():
    """Panning the camera away from the skirting board: observe() says lost (naming a line); what was recorded
    stays (history, frames)."""
    sc = load_scenario("wall_following", SMALL)
    plant = make_plant(sc)
    try:
        assert plant.observe().status == "ok"
        n = 0
        for _ in range(40):
            plant.apply_joint_velocity([1.0, 0.0, 0.0])
            n += 1
            obs = plant.observe()
            if obs.status != "ok":
                break
        assert obs.status == "lost" and "line" in obs.message
        assert len(plant.history["q"]) == n and plant.summary()["frames"] == n + 1
    finally:
        plant.close()


def test_set_features_tracks_the_new_features_from_the_next_image():
    """After set_features the tracker is initialised on the next image: a segment instead of two lines."""
    sc = load_scenario("corner", SMALL)
    plant = make_plant(sc)
    try:
        assert plant.observe().s.shape == (4,)
        fs = corner_features()
        fs.set_desired(sc.s_d)
        plant.set_features(fs)
        obs = plant.observe()
        assert obs.status == "ok"
        np.testing.assert_allclose(obs.s, fs.project(plant.world.cMo_true), atol=5e-3)
        assert plant.extraction_summary()["frames"] == 1
    finally:
        plant.close()
