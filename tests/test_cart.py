"""Specs of the cart of paper §5.3: its kinematics (Pinocchio vs MuJoCo), the nonholonomic map, the rank of
J_c, its control, the MuJoCo base, the virtual linkages of the wall and corner tasks (Eqs. 58-60)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from vservo_sim.geometry import inverse
from vservo_sim.linkage.canonical import EQ58_L, NO_OMEGA_Z
from vservo_sim.linkage.kernel import analyse
from vservo_sim.robots.cart import CART_MJCF, PAPER_ARM_Q, Cart, nonholonomic_map
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import ScenarioError, load_scenario
from vservo_sim.sim.cart import CartConfigError, CartWorld

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "models" / "scenes" / "cart_room.xml"


def _make_cart_module():
    spec = importlib.util.spec_from_file_location("make_cart", ROOT / "models" / "make_cart.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def cart() -> Cart:
    return Cart()


def _random_q(rng: np.random.Generator) -> np.ndarray:
    return np.r_[
        rng.uniform(-3, 3, 2),
        rng.uniform(-np.pi, np.pi),
        rng.uniform(-3, 3),
        rng.uniform(-1.2, 0.8),
        rng.uniform(-2, 2),
    ]


def _unicycle(q: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
    """The exact differential-drive motion from ``q`` at constant ``u = (v, omega, q1dot, q2dot, q3dot)`` for ``t``."""
    x, y, phi = q[:3]
    v, w = u[0], u[1]
    chord = v * t * np.sinc(w * t / 2 / np.pi)  # np.sinc(x) = sin(pi x) / (pi x)
    mid = phi + w * t / 2
    return np.r_[x + chord * np.cos(mid), y + chord * np.sin(mid), phi + w * t, q[3:] + u[2:] * t]


def test_committed_models_are_what_the_generator_writes():
    """models/cart/cart*.xml and the rooms are the output of models/make_cart.py (regenerate rather than edit)."""
    gen = _make_cart_module()
    assert CART_MJCF.read_text() == gen.cart_mjcf()
    assert (ROOT / "models" / "cart" / "cart_wheels.xml").read_text() == gen.cart_mjcf(base="wheels")
    for base, name in (("kinematic", "cart_room"), ("wheels", "cart_room_wheels")):
        assert (ROOT / "models" / "scenes" / f"{name}.xml").read_text() == gen.room_mjcf(base)


def test_pinocchio_camera_jacobian_equals_mujoco_jacsite_in_the_site_frame(cart):
    """J_local (Pinocchio LOCAL) equals MuJoCo's mj_jacSite rotated into the camera site frame, to 1e-9."""
    m = mujoco.MjModel.from_xml_path(str(SCENE))
    d = mujoco.MjData(m)
    sid = m.site("camera").id
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = _random_q(rng)
        d.qpos[:6] = q
        mujoco.mj_forward(m, d)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, sid)
        R = d.site_xmat[sid].reshape(3, 3)
        J_mj = np.vstack([R.T @ jp, R.T @ jr])[:, :6]
        np.testing.assert_allclose(cart.jacobian_local(q), J_mj, atol=1e-9)
        wMc = cart.camera_pose(q)
        np.testing.assert_allclose(wMc[:3, 3], d.site_xpos[sid], atol=1e-9)
        np.testing.assert_allclose(wMc[:3, :3], R, atol=1e-9)


def test_jc_predicts_the_camera_motion_of_the_differential_drive(cart):
    """J_c u is the camera twist when the base rolls at (v, omega) and the arm turns: central FD of the pose."""
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(10):
        q, u = _random_q(rng), rng.normal(size=5)

        M0 = cart.camera_pose(q)
        Mp, Mm = cart.camera_pose(_unicycle(q, u, h)), cart.camera_pose(_unicycle(q, u, -h))
        T_fd = (pin.log6(inverse(M0) @ Mp).vector - pin.log6(inverse(M0) @ Mm).vector) / (2 * h)
        np.testing.assert_allclose(cart.jacobian(q) @ u, T_fd, atol=1e-6)


def test_the_base_moves_only_along_its_heading():
    """S(q) gives the base no velocity across its heading (the nonholonomic constraint)."""
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = _random_q(rng)
        qd = nonholonomic_map(q) @ rng.normal(size=5)
        lateral = np.array([-np.sin(q[2]), np.cos(q[2])])
        assert abs(lateral @ qd[:2]) < 1e-12


def test_jc_has_rank_5_with_the_arm_off_the_axle_midpoint(cart):
    """With q1 mounted behind the wheel axle, J_c (6x5) has full rank 5 at the paper's and random configurations."""
    rng = np.random.default_rng(6)
    for q in [np.r_[0.0, 0.0, 0.3, PAPER_ARM_Q], *(_random_q(rng) for _ in range(10))]:
        sv = np.linalg.svd(cart.jacobian(q), compute_uv=False)
        assert sv[-1] > 1e-2 * sv[0]


def test_jc_loses_rank_with_the_arm_on_the_axle_midpoint(tmp_path):
    """With q1 on the cart's rotation axis, omega and q1dot turn the camera alike: J_c has rank 4."""
    path = tmp_path / "cart_on_axle.xml"
    path.write_text(_make_cart_module().cart_mjcf(mount=(0.0, 0.0, 0.3)))
    bad = Cart(path)
    rng = np.random.default_rng(7)
    for q in [np.r_[0.0, 0.0, 0.3, PAPER_ARM_Q], *(_random_q(rng) for _ in range(5))]:
        sv = np.linalg.svd(bad.jacobian(q), compute_uv=False)
        assert sv[-1] < 1e-12 * sv[0]
        assert sv[-2] > 1e-2 * sv[0]


def test_every_translation_is_in_the_range_of_jc(cart):
    """range(J_c) holds the three camera translations (the cart can slide the camera along a wall)."""
    q = np.r_[0.0, 0.0, 0.3, PAPER_ARM_Q]
    A = cart.allowed_twists(q)
    for i in range(3):
        e = np.eye(6)[i]
        assert np.linalg.norm(e - A @ (A.T @ e)) < 1e-12


def test_with_the_camera_level_range_of_jc_is_exactly_omega_z_fixed(cart):
    """At q2 + q3 = 0 the twists the cart can produce are those with wz = 0 (the paper's reduction, §5.3)."""
    q = np.array([0.4, -0.2, 0.7, 0.3, 0.25, -0.25])
    A = cart.allowed_twists(q)
    np.testing.assert_allclose(A @ A.T, NO_OMEGA_Z @ NO_OMEGA_Z.T, atol=1e-12)


def test_velocity_realises_a_twist_of_the_range_exactly(cart):
    """u = J_c+ T_S reproduces T_S when it lies in range(J_c), with zero residual."""
    q = np.r_[0.0, 0.0, 0.3, PAPER_ARM_Q]
    T = cart.jacobian(q) @ np.array([0.1, -0.2, 0.3, 0.1, -0.1])
    cmd = cart.velocity(q, T)
    assert cmd.status == "ok" and not cmd.limited
    np.testing.assert_allclose(cmd.T_S_applied, T, atol=1e-12)
    assert cmd.residual < 1e-12


def test_velocity_is_scaled_as_a_whole_to_the_input_limits(cart):
    """A twist needing more than the input limits is scaled down, direction kept, and flagged."""
    q = np.r_[0.0, 0.0, 0.3, PAPER_ARM_Q]
    T = cart.jacobian(q) @ np.array([5.0, 0.0, 0.0, 0.0, 0.0])
    cmd = cart.velocity(q, T)
    assert cmd.limited
    assert np.all(np.abs(cmd.u) <= cart.u_max + 1e-12)
    np.testing.assert_allclose(cmd.T_S_applied / np.linalg.norm(cmd.T_S_applied), T / np.linalg.norm(T), atol=1e-9)


def test_velocity_stops_before_an_arm_joint_limit(cart):
    """Driving q2 into its limit stops the cart with status joint_limit and a reason naming the joint."""
    q = np.r_[0.0, 0.0, 0.0, 0.0, cart.q_lower[4] + 0.01, 0.0]
    J = cart.jacobian(q)
    cmd = cart.velocity(q, J @ np.array([0.0, 0.0, 0.0, -1.0, 0.0]), dt=0.04)
    assert cmd.status == "joint_limit" and "q2" in cmd.message
    assert not cmd.u.any()


def test_a_malformed_configuration_is_a_value_error(cart):
    """q must be six finite values."""
    with pytest.raises(ValueError, match="6 finite values"):
        cart.jacobian(np.zeros(5))


def test_mujoco_base_follows_the_unicycle_to_a_millimetre():
    """Constant (v, omega) for 2 s puts the simulated base on the unicycle's arc within 1 mm and 2 mrad."""
    world = CartWorld(width=64, height=48)
    try:
        q0 = np.r_[-1.8, -1.6, 0.2, PAPER_ARM_Q]  # in the room, clear of its walls (they stop the cart)
        world.reset(q0)
        u = np.array([0.3, 0.4, -0.4, 0.1, -0.1])
        for _ in range(50):
            world.step(u, 0.04)
        v, w, T = u[0], u[1], 2.0
        phi = q0[2] + w * T
        x = q0[0] + v / w * (np.sin(phi) - np.sin(q0[2]))
        y = q0[1] - v / w * (np.cos(phi) - np.cos(q0[2]))
        q = world.q
        assert np.hypot(q[0] - x, q[1] - y) < 1e-3
        assert abs(q[2] - phi) < 2e-3
        np.testing.assert_allclose(q[3:], q0[3:] + u[2:] * T, atol=2e-3)
        assert world.collision is None
    finally:
        world.close()


# -- the virtual linkages of §5.3 ------------------------------------------------------------------------


def _task(name: str):
    sc = load_scenario(name)
    return sc, sc.L_desired(), sc.desired_cMo


def test_wall_lines_with_omega_z_fixed_realise_a_prismatic_linkage_along_the_wall(cart):
    """Two skirting-board lines, wz fixed: class 1, the translation along the wall's direction (cf. Eq. 59)."""
    sc, L, cdMo = _task("wall_following")
    lk = analyse(L, allowed=NO_OMEGA_Z)
    assert lk.name == "prismatic" and lk.linkage_class == 1
    wall_in_camera = cdMo[:3, :3] @ np.array([1.0, 0.0, 0.0])
    assert abs(lk.axis_direction @ wall_in_camera) > 1 - 1e-9


def test_wall_kernel_is_the_same_within_the_range_of_jc(cart):
    """Restricting the motions to range(J_c) at q0 instead of wz = 0 gives the same kernel screw."""
    sc, L, _ = _task("wall_following")
    q0 = np.array(sc.section("cart").q0)
    k_wz = analyse(L, allowed=NO_OMEGA_Z).kernel[:, 0]
    k_jc = analyse(L, allowed=cart.allowed_twists(q0)).kernel[:, 0]
    assert abs(k_wz @ k_jc) > 1 - 1e-9


def test_corner_segment_with_omega_z_fixed_realises_a_rotation_about_the_corner_edge(cart):
    """The vertical corner segment, wz fixed: class 1, the rotation about the edge (Eq. 60's form)."""
    sc, L, cdMo = _task("corner")
    lk = analyse(L, allowed=NO_OMEGA_Z)
    assert lk.name == "revolute" and lk.linkage_class == 1
    up_in_camera = cdMo[:3, :3] @ np.array([0.0, 0.0, 1.0])
    assert abs(lk.axis_direction @ up_in_camera) > 1 - 1e-9
    edge = cdMo[:3, 3]  # the object origin is on the corner edge
    off = edge - lk.axis_point
    assert np.linalg.norm(off - (off @ up_in_camera) * up_in_camera) < 1e-9
    q0 = np.array(sc.section("cart").q0)
    k_jc = analyse(L, allowed=cart.allowed_twists(q0)).kernel[:, 0]
    assert abs(lk.kernel[:, 0] @ k_jc) > 1 - 1e-9


def test_corner_kernel_normalised_like_eq60_is_minus_one_zero_x0_over_z0_zero_one_over_z0_zero():
    """Scaled to vx = -1 as Eq. 60, the corner kernel is (-1, 0, x0/z0, 0, 1/z0, 0), (x0, z0) the edge."""
    _, L, cdMo = _task("corner")
    k = analyse(L, allowed=NO_OMEGA_Z).kernel[:, 0]
    k = k / -k[0]
    x0, z0 = cdMo[0, 3], cdMo[2, 3]
    np.testing.assert_allclose(k, [-1.0, 0.0, x0 / z0, 0.0, 1.0 / z0, 0.0], atol=1e-9)


def test_eq58_rows_are_eq9_theta_and_rho_rows_of_two_lines():
    """Eq. 58's rows are (theta1, rho1, theta2, rho2) of Eq. 9: each pair is consistent with one (rho, theta).

    Solving the theta row for (rho, theta) leaves a sign choice (lambda_theta's sign is free); the choice with
    lambda_theta < 0 makes every entry of the rho row agree with Eq. 9 to the printed digits, lambda_rho < 0
    (the lines are in front of the camera).
    """
    for r_theta, r_rho in ((0, 1), (2, 3)):
        lt, lr = EQ58_L[r_theta], EQ58_L[r_rho]
        assert lt[5] == -1.0 and lr[5] == 0.0  # only a theta row has -1 in the wz column (Eq. 9)
        theta = np.arctan2(-lt[1], -lt[0])  # lambda_theta (cos, sin) with lambda_theta < 0
        c, s_ = np.cos(theta), np.sin(theta)
        rho = -lt[3] / c
        lam_theta = lt[0] / c
        lam_rho = lr[0] / c
        assert lam_theta < 0 and lam_rho < 0
        expected_theta = [lam_theta * c, lam_theta * s_, -lam_theta * rho, -rho * c, -rho * s_, -1.0]
        expected_rho = [lam_rho * c, lam_rho * s_, -lam_rho * rho, (1 + rho**2) * s_, -(1 + rho**2) * c, 0.0]
        np.testing.assert_allclose(lt, expected_theta, rtol=2e-4, atol=2e-6)
        np.testing.assert_allclose(lr, expected_rho, rtol=2e-4, atol=2e-6)


# -- the plant's configuration ----------------------------------------------------------------------------


def test_an_unknown_cart_key_is_refused_naming_the_closest_key():
    """[cart] keys are declared in the schema: a typo is refused on load, with the key it resembles."""
    with pytest.raises(ScenarioError, match=r"cart\.q_0: unknown key \(did you mean cart\.q0\?\)"):
        load_scenario("wall_following", {"cart.q_0": [0, 0, 0, 0, 0, 0]})


def test_a_start_pose_that_q0_does_not_give_is_an_error_with_the_right_pose():
    """[start] cMo must be the pose of the cart's q0 (so --ideal starts there too); the error says what to write."""
    sc = load_scenario("wall_following", {"start.cMo": {"t": [0.0, 0.0, 1.0]}})
    with pytest.raises(CartConfigError, match=r"write \[start\] cMo = \{ t = \[2\.96"):
        make_plant(sc)
