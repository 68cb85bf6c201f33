"""The joint-space mapping for any number of joints (issue 19 §2), on example-robot-data arms built straight from
their URDFs (tests/urdf_arms.py): the null-space task of 7-joint arms leaves the camera twist alone and keeps the
joints from their limits; a 5-joint arm runs the cylinder task (rank-4 L) and refuses a 6-DOF one, naming the
motion; every arm stops ``singular`` past ``cond_stop``, with its configuration in the message."""

from __future__ import annotations

import re

import numpy as np
import pytest
from urdf_arms import closest_to_limits, command, periodic_run, urdf_arm

from vservo_sim.control.redundancy import (
    describe_twist,
    joint_limit_cost,
    joint_limit_gradient,
    manipulability_gradient,
    restriction_problem,
    task_rows,
    unrealised_twist,
)
from vservo_sim.features import Cylinder, Point
from vservo_sim.features.feature_set import FeatureSet
from vservo_sim.geometry import inverse, pose
from vservo_sim.robots import UR5_HOME, Arm, ResolvedRate

ARMS7 = ["panda", "xarm7"]


@pytest.fixture(scope="module", params=ARMS7)
def arm7(request):
    return urdf_arm(request.param)


@pytest.fixture(scope="module")
def so100():
    return urdf_arm("so100")


def _inside(arm, rng, margin=0.15) -> np.ndarray:
    """A seeded configuration at least ``margin`` of each range from the limits."""
    lo, hi = arm.q_lower, arm.q_upper
    return rng.uniform(lo + margin * (hi - lo), hi - margin * (hi - lo))






# -- the secondary cost functions ------------------------------------------------------------------------------


def test_joint_limit_gradient_is_that_of_the_cost(arm7):
    """grad H matches the central difference of the joint-range cost; H is 0 mid-range and grows without bound
    towards a limit."""
    rng = np.random.default_rng(1)
    q = _inside(arm7, rng)
    h = 1e-6
    fd = [(joint_limit_cost(q + h * e, arm7.q_lower, arm7.q_upper) - joint_limit_cost(q - h * e, arm7.q_lower,
           arm7.q_upper)) / (2 * h) for e in np.eye(arm7.nq)]  # fmt: skip
    assert np.allclose(joint_limit_gradient(q, arm7.q_lower, arm7.q_upper), fd, rtol=1e-6, atol=1e-8)
    assert joint_limit_cost(arm7.q_mid(), arm7.q_lower, arm7.q_upper) == pytest.approx(0.0, abs=1e-12)
    near = arm7.q_mid()
    costs = []
    for f in [0.1, 0.01, 0.001]:
        near[0] = arm7.q_upper[0] - f * (arm7.q_upper[0] - arm7.q_lower[0])
        costs.append(joint_limit_cost(near, arm7.q_lower, arm7.q_upper))
    assert costs[0] < costs[1] < costs[2] and costs[2] > 200


def test_manipulability_gradient_is_that_of_log_w(arm7):
    """tr(J+ dJ/dq_i) is the central difference of log sqrt(det(J J^T)), with dJ/dq from Pinocchio."""
    q = _inside(arm7, np.random.default_rng(2))
    logw = lambda q: 0.5 * np.log(np.linalg.det(arm7.jacobian(q) @ arm7.jacobian(q).T))  # noqa: E731
    h = 1e-6
    fd = [(logw(q + h * e) - logw(q - h * e)) / (2 * h) for e in np.eye(arm7.nq)]
    assert np.allclose(manipulability_gradient(arm7.jacobian(q), arm7.jacobian_dq(q)), fd, atol=1e-6)


# -- n > 6: the null space -------------------------------------------------------------------------------------


def test_null_space_term_leaves_the_camera_twist_unchanged(arm7):
    """With the joint-limit and manipulability terms on, J qdot is what it is without them (to 1e-10) at seeded
    configurations: T_S itself where J+ is not damped, the damped least-squares twist where it is; and qdot
    differs from the plain J+ T_S: the term moves the joints, not the camera."""
    rng = np.random.default_rng(3)
    on, off = ResolvedRate(), ResolvedRate(joint_limit_gain=0.0, manipulability_gain=0.0)
    undamped = 0
    for _ in range(20):
        q = _inside(arm7, rng)
        while np.linalg.cond(arm7.jacobian(q)) > 300:  # well inside the singular stop
            q = _inside(arm7, rng)
        T_S = rng.uniform(-1, 1, 6) * [0.05, 0.05, 0.05, 0.2, 0.2, 0.2]
        a, b = command(arm7, on, q, T_S), command(arm7, off, q, T_S)
        assert a.status == b.status == "ok" and not a.limited
        J = arm7.jacobian(q)
        assert np.allclose(J @ a.qdot, J @ b.qdot, atol=1e-10) and np.allclose(a.T_S_applied, J @ a.qdot)
        if a.damping == 0.0:
            undamped += 1
            assert np.allclose(J @ a.qdot, T_S, atol=1e-10)
        assert np.linalg.norm(a.qdot - b.qdot) > 1e-3
    assert undamped >= 5


def test_the_camera_held_still_the_joints_leave_their_limits(arm7):
    """Camera held (T_S = 0) with joint 1 at 3 % of its range from its upper limit: in 10 s the null-space task
    takes the arm to at least 7 % of every range while J qdot = 0 at each step (to 1e-12; the camera's pose
    after the 250 Euler steps is within their second-order drift, 5 mm and 0.3 degree); without it nothing
    moves."""
    rng = np.random.default_rng(4)
    q0 = _inside(arm7, rng, margin=0.2)
    q0[0] = arm7.q_upper[0] - 0.03 * (arm7.q_upper[0] - arm7.q_lower[0])
    wMc0, dt = arm7.camera_pose(q0), 0.04
    for rate, moved in [(ResolvedRate(), True), (ResolvedRate(joint_limit_gain=0.0, manipulability_gain=0.0), False)]:
        q = q0.copy()
        for _ in range(250):
            cmd = command(arm7, rate, q, np.zeros(6), dt)
            assert cmd.status == "ok" and np.abs(arm7.jacobian(q) @ cmd.qdot).max() < 1e-12
            q = q + cmd.qdot * dt
        if moved:
            assert closest_to_limits(arm7, q0) < 0.031 and closest_to_limits(arm7, q) > 0.07
        else:
            assert np.array_equal(q, q0)
        d = inverse(wMc0) @ arm7.camera_pose(q)
        assert np.linalg.norm(d[:3, 3]) < 5e-3 and np.arccos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1)) < 5e-3


@pytest.mark.slow
def test_a_long_periodic_run_drifts_into_a_limit_without_the_joint_limit_task():
    """The Panda from mid-range, 5,000 periods of a periodic camera twist: the plain pseudo-inverse drifts until
    joint 6 meets its limit (the joint_limit stop, after about 4,870 periods); with the joint-limit term the run
    goes on, the joints at least 10 % of their ranges from the limits and cond(J) below 60."""
    panda = urdf_arm("panda")
    plain = periodic_run(panda, ResolvedRate(joint_limit_gain=0.0, manipulability_gain=0.0), panda.q_mid(), 5000)
    kept = periodic_run(panda, ResolvedRate(manipulability_gain=0.0), panda.q_mid(), 5000)
    assert plain[0] == "joint_limit" and plain[1] < 0.01
    assert kept[0] == "ok" and kept[1] > 0.10 and kept[2] < 60


@pytest.mark.slow
def test_a_long_periodic_run_drifts_into_a_singularity_without_the_manipulability_term():
    """The xArm7 from mid-range under another periodic twist: with the plain pseudo-inverse, and with the
    joint-limit term alone, cond(J) passes 1e3 (the singular stop) within 1,400 periods; with the manipulability
    term too, 2,000 periods run with cond(J) below 1e3."""
    xarm7 = urdf_arm("xarm7")
    plain = periodic_run(xarm7, ResolvedRate(joint_limit_gain=0.0, manipulability_gain=0.0), xarm7.q_mid(), 2000)
    limits_only = periodic_run(xarm7, ResolvedRate(manipulability_gain=0.0), xarm7.q_mid(), 2000)
    both = periodic_run(xarm7, ResolvedRate(), xarm7.q_mid(), 2000)
    assert plain[0] == limits_only[0] == "singular"
    assert both[0] == "ok" and both[2] < 1e3, both


# -- n < 6: the restricted arm ---------------------------------------------------------------------------------


def _so100_cylinder(so100):
    """A cylinder seen by the so100's camera at q_d (mid-range, moved a little), its axis along the camera's y
    axis 0.25 m ahead: ``(features, wMo, q_d)``; every pose the task asks for is one the arm reaches (q_d)."""
    q_d = so100.q_mid() + np.array([0.2, -0.3, 0.3, 0.2, 0.1])
    cdMo = pose([0.0, 0.0, 0.25])
    wMo = so100.camera_pose(q_d) @ cdMo
    fs = FeatureSet([Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.02)])
    fs.set_desired_pose(cdMo)
    return fs, wMo, q_d


def test_the_so100_has_five_arm_joints(so100):
    """example-robot-data's so100: five arm joints once the gripper is locked (the URDF has six)."""
    assert so100.nq == 5 and "gripper" not in so100.joint_names


def test_a_restricted_arm_refuses_a_six_dof_task_naming_the_motion(so100):
    """Four points (L of rank 6) on the 5-joint so100: refused; the motion named is orthogonal to every twist
    the joints give (t^T J = 0) and its words are describe_twist(t)."""
    q = so100.q_mid()
    L = FeatureSet([Point(p) for p in [[-0.05, -0.05, 0], [0.05, -0.05, 0], [0.05, 0.05, 0], [-0.05, 0.05, 0]]])
    L = L.interaction(pose([0.0, 0.0, 0.3]))
    W = task_rows(L)
    J = so100.jacobian(q)
    assert W.shape == (6, 6)
    cond, t = unrealised_twist(W, J)
    assert np.isinf(cond) and np.allclose(t @ J, 0.0, atol=1e-12)
    problem = restriction_problem(W, J, cond_stop=1e3)
    assert problem is not None and "the 5-joint arm cannot realise the task's" in problem
    assert describe_twist(t) in problem and "no joint velocity gives it" in problem and "3.2.7" in problem


def test_a_restricted_arm_accepts_the_cylinder_task(so100):
    """The cylinder's L has rank 4, and L J has rank 4 on the so100: accepted (no problem)."""
    fs, wMo, q_d = _so100_cylinder(so100)
    L = fs.interaction(inverse(so100.camera_pose(q_d)) @ wMo)
    assert np.linalg.matrix_rank(L) == 4 and np.linalg.matrix_rank(L @ so100.jacobian(q_d)) == 4
    assert restriction_problem(task_rows(L), so100.jacobian(q_d), cond_stop=1e3) is None


def test_the_restricted_mapping_drives_the_task_error_as_six_joints_would(so100):
    """The so100 on the cylinder task with a secondary motion along Ker L (Eq. 42): each step realises
    L J qdot = L T_S exactly (the error of Eq. 43 follows Eq. 44), which the least-squares J+ T_S does not;
    in ideal kinematics ||s - s_d|| falls as Eq. 44's (1 - lambda dt)^k to within 5 % over 10 s. (The damping
    threshold is set to this small arm's scale: with the UR5's 0.02, W J would be damped, and L J qdot = L T_S
    only within the damping.)"""
    fs, wMo, q_d = _so100_cylinder(so100)
    L = fs.interaction(inverse(so100.camera_pose(q_d)) @ wMo)
    W, K = task_rows(L), np.linalg.pinv(L)
    P = np.eye(6) - K @ L
    rate, lam, dt = ResolvedRate(sigma_damp=1e-3), 0.5, 0.04
    q = q_d + np.array([0.05, 0.04, -0.05, 0.06, 0.0])
    e0 = None
    for k in range(250):
        cMo = inverse(so100.camera_pose(q)) @ wMo
        e = fs.error(fs.project(cMo))
        e0 = np.linalg.norm(e) if e0 is None else e0
        if k in (25, 125, 249):
            assert np.linalg.norm(e) == pytest.approx(e0 * (1 - lam * dt) ** k, rel=0.05)  # Eq. 44, Euler steps
        T_S = -lam * (K @ e + P @ np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0]))  # with a secondary motion
        J = so100.jacobian(q)
        cmd = command(so100, rate, q, T_S, dt, W)
        assert cmd.status == "ok" and cmd.damping == 0.0
        assert np.allclose(L @ J @ cmd.qdot, L @ T_S, atol=1e-12)
        if k == 0:
            ls = command(so100, rate, q, T_S, dt)  # no W: the least-squares twist
            assert not np.allclose(L @ J @ ls.qdot, L @ T_S, atol=1e-4)
        q = q + cmd.qdot * dt
    assert np.linalg.norm(e) < 0.01 * e0


# -- the singular stop ----------------------------------------------------------------------------------------


def test_the_singular_stop_is_at_cond_stop_with_the_configuration_in_the_message(arm7):
    """At a configuration of condition number c: cond_stop just above c runs, just below stops with status
    singular, a zero command and the joint values in the message."""
    q = _inside(arm7, np.random.default_rng(5))
    sv = np.linalg.svd(arm7.jacobian(q), compute_uv=False)
    c = sv[0] / sv[-1]
    T_S = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.05])
    assert command(arm7, ResolvedRate(cond_stop=c * (1 + 1e-9)), q, T_S).status == "ok"
    cmd = command(arm7, ResolvedRate(cond_stop=c * (1 - 1e-9)), q, T_S)
    assert cmd.status == "singular" and np.all(cmd.qdot == 0) and np.all(cmd.T_S_applied == 0)
    assert f"cond {c:.3g}" in cmd.message and "q = [" + ", ".join(f"{x:.4f}" for x in q) + "]" in cmd.message


def test_the_restricted_arm_stops_singular_past_cond_stop(so100):
    """The so100's own J (6 x 5) past cond_stop stops it too, with the configuration."""
    fs, wMo, q_d = _so100_cylinder(so100)
    W = task_rows(fs.interaction(inverse(so100.camera_pose(q_d)) @ wMo))
    sv = np.linalg.svd(so100.jacobian(q_d), compute_uv=False)
    cmd = command(so100, ResolvedRate(cond_stop=0.99 * sv[0] / sv[-1]), q_d, np.zeros(6), W=W)
    assert cmd.status == "singular" and re.search(r"at q = \[[-0-9., ]+\]$", cmd.message)


def test_the_ur5_stops_at_its_wrist_singularity_and_refuses_a_task_there():
    """The UR5 with wrist 2 at 1e-6 rad (cond about 1e5): stopped singular, and a 6-DOF task refused at that
    configuration (set_task), naming the motion and the configuration."""
    arm = Arm()
    q = UR5_HOME.copy()
    q[4] = 1e-6
    cmd = arm.velocity(q, np.array([0.0, 0.0, 0.0, 0.1, 0.1, 0.1]))
    assert cmd.status == "singular" and "q = [0.0000, -1.9000, 1.9000, -1.5708, 0.0000, 0.0000]" in cmd.message
    fs = FeatureSet([Point(p) for p in [[-0.05, -0.05, 0], [0.05, -0.05, 0], [0.05, 0.05, 0], [-0.05, 0.05, 0]]])
    from vservo_sim.robots.arm import RestrictedTaskError

    with pytest.raises(RestrictedTaskError, match=r"6-joint arm cannot realise the task's .* at q = \[0\.0000"):
        arm.set_task(fs.interaction(pose([0.0, 0.0, 0.5])), q)
    arm.set_task(fs.interaction(pose([0.0, 0.0, 0.5])), UR5_HOME)  # away from the singularity: taken
    assert arm.task_W.shape == (6, 6)


def test_describe_twist_names_an_axis_or_a_combination():
    """One axis in words; a combination with its weights; the sign of the largest component positive."""
    assert describe_twist(np.array([0, 0, -2.0, 0, 0, 0])) == "translation along z"
    assert describe_twist(np.array([0, 0, 0, 1.0, 0, 0])) == "rotation about x"
    assert describe_twist(np.array([1.0, 0, 0, 0, -1.0, 0])) == "0.71 translation along x - 0.71 rotation about y"


# -- the scenario's [arm] keys and the check at the start (sim/arm_plant.py) ----------------------------------


def test_the_arm_keys_reach_the_mapping():
    """[arm] cond_stop, joint_limit_gain and manipulability_gain set the arm's ResolvedRate; unset, its defaults."""
    from vservo_sim.scenario.scenario import load_scenario
    from vservo_sim.sim.arm_plant import set_rate

    arm = Arm()
    set_rate(arm, load_scenario("cylinder").section("arm"))
    assert (arm.rate.cond_stop, arm.rate.joint_limit_gain, arm.rate.manipulability_gain) == (1e3, 0.5, 1.0)
    keys = {"arm.cond_stop": 250.0, "arm.joint_limit_gain": 0.0, "arm.manipulability_gain": 2.0}
    set_rate(arm, load_scenario("cylinder", keys).section("arm"))
    assert (arm.rate.cond_stop, arm.rate.joint_limit_gain, arm.rate.manipulability_gain) == (250.0, 0.0, 2.0)


def test_the_plant_refuses_at_the_start_a_task_the_joints_cannot_realise():
    """check_task: the cylinder scenario's task on the UR5 at its wrist singularity is an input error (exit 2)
    naming the key, the motion and the configuration; at UR5_HOME the arm takes the task (W: L's 4 rows); an
    arm of fewer than six joints refuses a scenario with phases."""
    from types import SimpleNamespace

    from vservo_sim.errors import InputError
    from vservo_sim.scenario.scenario import load_scenario
    from vservo_sim.sim.arm_plant import ArmConfigError, check_task

    sc, arm = load_scenario("cylinder"), Arm()
    q = UR5_HOME.copy()
    q[4] = 0.0
    with pytest.raises(ArmConfigError, match=r"cylinder\.toml: task: the 6-joint arm cannot realise the task's .*"
                       r"no joint velocity gives it.* at q = \[0\.0000, -1\.9000") as exc:  # fmt: skip
        check_task(arm, sc, q)
    assert isinstance(exc.value, InputError)
    check_task(arm, sc, UR5_HOME)
    assert arm.task_W.shape == (4, 6)
    with pytest.raises(ArmConfigError, match="phases: an arm of 5 joints runs one visual task only"):
        check_task(SimpleNamespace(nq=5), load_scenario("wall_and_corner"), None)


@pytest.mark.slow
def test_a_rendered_ur5_run_stops_singular_past_the_scenarios_cond_stop(tmp_path):
    """The shipped cylinder on the rendered UR5 with [arm] cond_stop = 10 (its start has cond 15): the run ends at
    its first twist with status singular, the configuration in the message."""
    from helpers import edited
    from vservo_sim.loop.runner import run
    from vservo_sim.scenario.plants import make_plant
    from vservo_sim.scenario.scenario import load_scenario

    sc = load_scenario(edited(tmp_path, "cylinder", '[arm]\n', "[arm]\ncond_stop = 10\n"))
    plant = make_plant(sc)
    try:
        result = run(sc, plant=plant, max_iterations=3)
    finally:
        plant.close()
    assert result.status == "singular" and result.summary["iterations"] == 1
    assert re.search(r"cond 15\.\d > 10 at q = \[0\.5017, -1\.0152, [-0-9., ]+\]", result.summary["message"])


def test_task_rows_are_the_row_space_of_L_and_the_fixed_dofs():
    """W spans row(L) (orthonormal rows, Ker W = Ker L); with task.fixed, the row space of L S among the free DOFs
    plus each fixed DOF (held at zero: a motion the task prescribes too)."""
    L = FeatureSet([Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.1)]).interaction(pose([0.0, 0.0, 1.0]))
    W = task_rows(L)
    assert W.shape == (4, 6) and np.allclose(W @ W.T, np.eye(4), atol=1e-12)
    assert np.allclose(L @ (np.eye(6) - W.T @ W), 0.0, atol=1e-12)  # the same kernel
    S = np.eye(6)[:, [0, 1, 2, 3, 4]]  # wz fixed
    Wf = task_rows(L, S)
    r = np.linalg.matrix_rank(L @ S) + 1
    assert Wf.shape == (r, 6) and np.allclose(Wf @ Wf.T, np.eye(r), atol=1e-12)
    assert np.allclose(Wf[-1], [0, 0, 0, 0, 0, 1]) and np.allclose(Wf[:-1, 5], 0.0)
    assert np.allclose((L @ S) @ (np.eye(5) - (Wf[:-1] @ S).T @ (Wf[:-1] @ S)), 0.0, atol=1e-12)  # Ker (L S)
