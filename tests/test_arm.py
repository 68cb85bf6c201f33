"""The UR5's Pinocchio kinematics agree with MuJoCo's, and the resolved-rate control keeps its limits."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vservo_sim.geometry import exp_twist, inverse, log_pose, pose
from vservo_sim.robots import UR5_HOME, UR5_MJCF, Arm, IKError
from vservo_sim.sim.camera import R_MJ_CV


@pytest.fixture(scope="module")
def arm() -> Arm:
    return Arm(UR5_MJCF)


@pytest.fixture(scope="module")
def mj():
    model = mujoco.MjModel.from_xml_path(str(UR5_MJCF))
    return model, mujoco.MjData(model)


def _random_q(rng: np.random.Generator, arm: Arm) -> np.ndarray:
    return rng.uniform(np.maximum(arm.q_lower, -np.pi), np.minimum(arm.q_upper, np.pi))


def test_camera_jacobian_matches_mujoco_jacsite(arm, mj):
    """Pinocchio's LOCAL J_c equals mj_jacSite rotated into the camera site frame, at 200 configurations, to 1e-9."""
    model, data = mj
    sid = model.site("camera").id
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(200):
        q = _random_q(rng, arm)
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jp, jr, sid)
        R = data.site_xmat[sid].reshape(3, 3)
        worst = max(worst, np.abs(arm.jacobian(q) - np.vstack([R.T @ jp, R.T @ jr])).max())
    assert worst < 1e-9


def test_camera_site_pose_is_mujoco_camera_in_vision_frame(arm, mj):
    """The camera site's pose equals the MuJoCo camera's pose times diag(1, -1, -1), at 50 configurations."""
    model, data = mj
    cid = model.camera("camera").id
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = _random_q(rng, arm)
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        wMc_mj = np.eye(4)
        wMc_mj[:3, :3] = data.cam_xmat[cid].reshape(3, 3) @ R_MJ_CV
        wMc_mj[:3, 3] = data.cam_xpos[cid]
        assert np.allclose(arm.camera_pose(q), wMc_mj, atol=1e-9)


def test_home_camera_looks_down(arm):
    """At UR5_HOME the optical axis (camera z) points down the world z axis."""
    assert np.allclose(arm.camera_pose(UR5_HOME)[:3, 2], [0.0, 0.0, -1.0], atol=1e-6)


def test_velocity_realises_twist_away_from_singularities(arm):
    """Away from singularities and limits, J_c qdot reproduces T_S exactly and nothing is limited."""
    T_S = np.array([0.02, -0.01, 0.03, 0.05, -0.02, 0.1])
    cmd = arm.velocity(UR5_HOME, T_S)
    assert cmd.status == "ok" and not cmd.limited and cmd.damping == 0.0
    assert np.allclose(arm.jacobian(UR5_HOME) @ cmd.qdot, T_S, atol=1e-12)
    assert np.allclose(cmd.T_S_applied, T_S, atol=1e-12)


def test_condition_number_is_reported(arm):
    """The reported condition number is sigma_max / sigma_min of J_c."""
    sig = np.linalg.svd(arm.jacobian(UR5_HOME), compute_uv=False)
    assert arm.velocity(UR5_HOME, np.zeros(6)).cond == pytest.approx(sig[0] / sig[-1])


def test_velocity_limit_scales_the_whole_twist(arm):
    """A twist too fast for the joints is scaled as a whole: same direction, fastest joint at its limit."""
    T_S = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 20.0])
    cmd = arm.velocity(UR5_HOME, T_S)
    assert cmd.limited and cmd.status == "ok"
    assert np.max(np.abs(cmd.qdot) / arm.qdot_max) == pytest.approx(1.0)
    k = cmd.T_S_applied @ T_S / (T_S @ T_S)
    assert 0.0 < k < 1.0 and np.allclose(cmd.T_S_applied, k * T_S, atol=1e-9)


def test_damped_near_wrist_singularity(arm):
    """With wrist 2 at zero (wrist singularity) the command is damped, bounded and the status says ok or singular."""
    q = UR5_HOME.copy()
    q[4] = 1e-4
    cmd = arm.velocity(q, np.array([0.0, 0.0, 0.0, 0.1, 0.1, 0.1]))
    assert cmd.cond > 1e3
    assert cmd.damping > 0.0 or cmd.status == "singular"
    assert np.all(np.abs(cmd.qdot) <= arm.qdot_max + 1e-12)


def test_stops_at_joint_limit_with_reason(arm):
    """Driving a joint that sits at its limit further out stops the arm, naming the joint (the shoulder pan: the
    elbow at its limit, pi, is stretched out, a singular configuration, which stops the arm as such)."""
    q = UR5_HOME.copy()
    q[0] = arm.q_upper[0] - 0.5 * arm.rate.joint_margin
    qdot = np.zeros(6)
    qdot[0] = 0.5
    T_S = arm.jacobian(q) @ qdot
    cmd = arm.velocity(q, T_S, dt=0.01)
    assert cmd.status == "joint_limit" and "shoulder_pan_joint" in cmd.message
    assert np.all(cmd.qdot == 0.0)


def test_ik_reaches_camera_pose(arm):
    """IK of a camera pose near home reproduces that pose to 1e-9, within the joint limits."""
    wMc = arm.camera_pose(UR5_HOME) @ exp_twist(np.array([0.05, -0.08, 0.1, 0.2, -0.1, 0.4]))
    q = arm.ik(wMc)
    assert np.all((q >= arm.q_lower) & (q <= arm.q_upper))
    assert np.linalg.norm(log_pose(inverse(arm.camera_pose(q)) @ wMc)) < 1e-9


def test_ik_unreachable_raises(arm):
    """A camera pose 3 m from the base has no IK solution: IKError, not a wrong configuration."""
    with pytest.raises(IKError):
        arm.ik(pose([3.0, 0.0, 0.5]), restarts=3)
