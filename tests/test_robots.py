"""Any arm from its description (docs/robots.md): every nameable arm's MuJoCo model moves its camera exactly as its
Pinocchio model says; a user's own URDF runs the cylinder task; bad descriptions are one line at the right key."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from helpers import edited
from vservo_sim.app import cli
from vservo_sim.loop import runner
from vservo_sim.robots.description import NAMED_ARMS, DescriptionError, load_description
from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.sim.arm_model import add_arm
from vservo_sim.sim.arm_plant import ArmConfigError, arm_plant
from vservo_sim.sim.scene import scene_path

#: Joint counts of the named arms (the chain to the default camera link; grippers locked).
JOINTS = {"ur3": 6, "ur5": 6, "ur10": 6, "panda": 7, "kinova": 6, "xarm7": 7, "z1": 6, "so100": 5, "so101": 5}
SMALL = {"camera.width": 320, "camera.height": 240, "camera.fovy_deg": 45.0}


def _built(desc, wMb: np.ndarray | None = None) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(scene_path("ur5_sphere")))
    add_arm(spec, desc, np.eye(4) if wMb is None else wMb)
    return spec.compile()


@pytest.mark.parametrize("name", list(NAMED_ARMS))
def test_named_arm_camera_jacobian_is_mujocos(name):
    """At random configurations within the limits, Pinocchio's camera pose and LOCAL Jacobian equal MuJoCo's
    camera site pose and ``mj_jacSite`` (rotated into the site frame) to 1e-9, with the base moved off the origin;
    MuJoCo's joint ranges are the description's limits."""
    desc = replace(load_description(name, Path(".")), geoms=[])  # kinematics only: no meshes to load
    assert desc.nq == JOINTS[name]
    wMb = np.eye(4)
    wMb[:3, :3] = pin.exp3(np.array([0.1, -0.2, 0.3]))
    wMb[:3, 3] = [0.3, -0.2, 0.1]
    m = _built(desc, wMb)
    d = mujoco.MjData(m)
    jids = [m.joint(j).id for j in desc.joint_names]
    np.testing.assert_allclose(m.jnt_range[jids, 0], desc.model.lowerPositionLimit, atol=1e-12)
    np.testing.assert_allclose(m.jnt_range[jids, 1], desc.model.upperPositionLimit, atol=1e-12)
    qadr, vadr = m.jnt_qposadr[jids], m.jnt_dofadr[jids]
    site = m.site(desc.camera_frame).id
    pdata, fid = desc.model.createData(), desc.model.getFrameId(desc.camera_frame)
    rng = np.random.default_rng(19)
    lo, hi = np.maximum(desc.model.lowerPositionLimit, -np.pi), np.minimum(desc.model.upperPositionLimit, np.pi)
    for _ in range(5):
        q = rng.uniform(lo, hi)
        d.qpos[qadr] = q
        mujoco.mj_forward(m, d)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, site)
        R = d.site_xmat[site].reshape(3, 3)
        J_mj = np.vstack([R.T @ jp[:, vadr], R.T @ jr[:, vadr]])
        J_pin = pin.computeFrameJacobian(desc.model, pdata, q, fid, pin.LOCAL)
        np.testing.assert_allclose(J_mj, J_pin, atol=1e-9)
        pin.framesForwardKinematics(desc.model, pdata, q)
        wMc = wMb @ pdata.oMf[fid].homogeneous
        np.testing.assert_allclose(wMc[:3, :3], R, atol=1e-9)
        np.testing.assert_allclose(wMc[:3, 3], d.site_xpos[site], atol=1e-9)


def test_mujocos_camera_looks_along_the_vision_z_axis():
    """The MuJoCo camera (looking along its -z, y up) is the vision-frame site turned by diag(1, -1, -1)."""
    m = _built(load_description("panda", Path(".")))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    R_site = d.site_xmat[m.site("camera").id].reshape(3, 3)
    R_cam = d.cam_xmat[m.camera("camera").id].reshape(3, 3)
    np.testing.assert_allclose(R_cam @ np.diag([1.0, -1.0, -1.0]), R_site, atol=1e-12)


def test_collada_meshes_become_drawable_geometry():
    """The UR5's visuals are Collada (unreadable by MuJoCo): its links are drawn with their STL collision meshes;
    kinova has only Collada meshes: capsules between its joints. Both models compile with their geometry."""
    ur5 = load_description("ur5", Path("."))
    meshes = [g.mesh for g in ur5.geoms if g.kind == "mesh"]
    assert len(meshes) >= 7 and all(m.suffix == ".stl" and "collision" in m.parts for m in meshes)
    kinova = load_description("kinova", Path("."))
    assert {g.kind for g in kinova.geoms} == {"capsule"}
    for desc in (ur5, kinova):
        m = _built(desc)
        arm_geoms = [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name in desc.link_names]
        assert len(arm_geoms) >= 5, desc.name


# -- a user's own URDF ------------------------------------------------------------------------------------------

#: (joint, parent, child, xyz, rpy, axis, limit): a UR5's kinematics (example-robot-data's ur5_robot.urdf).
_CHAIN = [
    ("j1", "base", "l1", "0 0 0.089159", "0 0 0", "0 0 1", 6.2832),
    ("j2", "l1", "l2", "0 0.13585 0", "0 1.5708 0", "0 1 0", 6.2832),
    ("j3", "l2", "l3", "0 -0.1197 0.425", "0 0 0", "0 1 0", 3.1416),
    ("j4", "l3", "l4", "0 0 0.39225", "0 1.5708 0", "0 1 0", 6.2832),
    ("j5", "l4", "l5", "0 0.093 0", "0 0 0", "0 0 1", 6.2832),
    ("j6", "l5", "l6", "0 0 0.09465", "0 0 0", "0 1 0", 6.2832),
]


def primitive_arm_urdf(joints: int = 6) -> str:
    """A 6-joint arm of boxes and cylinders (a UR5's kinematics), with a flange ``tool0`` (z out of the tool)."""
    links = ["base"] + [c[2] for c in _CHAIN[:joints]] + (["tool0"] if joints == 6 else [])
    text = ['<robot name="mine">']
    for k, name in enumerate(links):
        shape = '<cylinder radius="0.05" length="0.12"/>' if k % 2 else '<box size="0.08 0.08 0.1"/>'
        text.append(
            f'<link name="{name}"><visual><geometry>{shape}</geometry></visual><inertial><mass value="1.0"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
    for j, parent, child, xyz, rpy, axis, lim in _CHAIN[:joints]:
        text.append(
            f'<joint name="{j}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
            f'<limit lower="-{lim}" upper="{lim}" effort="150" velocity="3.15"/></joint>'
        )
    if joints == 6:
        text.append(
            '<joint name="flange" type="fixed"><parent link="l6"/><child link="tool0"/>'
            '<origin xyz="0 0.0823 0" rpy="-1.5708 0 0"/></joint>'
        )
    text.append("</robot>")
    return "\n".join(text)


def _user_cylinder(tmp_path: Path, arm_lines: str, urdf: str | None = None) -> Path:
    if urdf is not None:
        (tmp_path / "arms").mkdir(exist_ok=True)
        (tmp_path / "arms" / "mine.urdf").write_text(urdf)
    return edited(tmp_path, "cylinder", 'scene = "ur5_cylinder"', f'scene = "ur5_cylinder"\n{arm_lines}')


def test_a_users_urdf_mounts_the_camera_on_its_last_link(tmp_path):
    """The camera goes on the chain's last link (the lone flange after the last joint) at the given offset."""
    _user_cylinder(tmp_path, "", primitive_arm_urdf())
    desc = load_description("arms/mine.urdf", tmp_path, camera_t=(0.0, 0.0, 0.03))
    assert desc.camera_link == "tool0" and desc.joint_names == [f"j{k}" for k in range(1, 7)]
    pin.framesForwardKinematics(desc.model, desc.model.createData(), np.zeros(6))
    data = desc.model.createData()
    pin.framesForwardKinematics(desc.model, data, np.zeros(6))
    tool, cam = data.oMf[desc.model.getFrameId("tool0")], data.oMf[desc.model.getFrameId("camera")]
    np.testing.assert_allclose(cam.translation - tool.translation, 0.03 * tool.rotation[:, 2], atol=1e-12)


@pytest.mark.slow
def test_a_users_urdf_runs_the_cylinder_task(tmp_path):
    """A URDF written by the user, named by a path relative to the scenario file, servos the rendered cylinder:
    the error falls tenfold in 120 periods at lambda = 0.5, and the arm ran its own 6 joints."""
    p = _user_cylinder(
        tmp_path, 'model = "arms/mine.urdf"\ncamera_mount = { t = [0.0, 0.0, 0.03] }', primitive_arm_urdf()
    )
    sc = load_scenario(p, overrides={**SMALL, "task.lambda": 0.5})
    plant = arm_plant(sc)
    try:
        result = runner.run(sc, plant=plant, max_iterations=120)
    finally:
        plant.close()
    errors = result.error_norm
    assert result.status == "max_iterations", result.message
    assert errors[-1] < errors[0] / 10
    assert plant.world.arm.joint_names == [f"j{k}" for k in range(1, 7)]


@pytest.mark.slow
def test_a_seven_joint_arm_servos_the_rendered_sphere():
    """The Panda (7 joints, example-robot-data) on the sphere task from a start pose it reaches: over 300 rendered
    periods the error falls fiftyfold, steadily, the run never stopping; the null-space terms keep every joint
    clear of its limits and cond(J) low while the camera holds its task."""
    sc = load_scenario(Path(__file__).parents[1] / "scenarios" / "robots" / "panda_sphere.toml", overrides=SMALL)
    plant = arm_plant(sc)
    try:
        result = runner.run(sc, plant=plant, max_iterations=300)
    finally:
        plant.close()
    errors = result.error_norm
    arm = plant.world.arm
    assert arm.nq == 7
    assert result.status == "max_iterations", result.message
    assert errors[-1] < errors[0] / 50
    assert errors[200] < errors[100] < errors[50] < errors[0]
    q = result.q[:-1]  # the joints after each period (the final row has none)
    assert np.min(np.minimum(q - arm.q_lower, arm.q_upper - q)) > 0.1
    assert result.summary["plant"]["cond_max"] < 100


ROBOT_SCENARIOS = sorted((Path(__file__).parents[1] / "scenarios" / "robots").glob("*.toml"))


@pytest.mark.parametrize("path", ROBOT_SCENARIOS, ids=lambda p: p.stem)
def test_each_arm_scenario_starts_where_it_says(path):
    """Each scenario of `make robots` names its arm, and that arm reaches the scenario's start pose (IK): the
    simulated camera sees the target at [start] cMo, with the joints within their limits."""
    sc = load_scenario(path, overrides=SMALL)
    plant = arm_plant(sc)
    try:
        world = plant.world
        assert world.description is not None and world.description.name == sc.section("arm").model
        np.testing.assert_allclose(world.cMo_true, sc.start_cMo, atol=1e-6)
        assert np.all(world.q > world.arm.q_lower) and np.all(world.q < world.arm.q_upper)
    finally:
        plant.close()


# -- refusals ---------------------------------------------------------------------------------------------------


#: A 4-joint MJCF arm (hinges and a slide) on a zero-pose root body, as Pinocchio 4.1 reads it.
MJCF_ARM = """<mujoco model="mine">
  <compiler angle="radian"/>
  <worldbody>
    <body name="root">
      <body name="b1" pos="0 0 0.1">
        <joint name="q1" type="hinge" axis="0 0 1" range="-3 3"/>
        <geom type="cylinder" size="0.04 0.05"/>
        <body name="b2" pos="0 0.1 0.1" quat="0.7071068 0 0.7071068 0">
          <joint name="q2" type="hinge" axis="0 1 0" range="-2 2"/>
          <geom type="box" size="0.03 0.03 0.2" pos="0 0 0.2"/>
          <body name="b3" pos="0 0 0.4">
            <joint name="q3" type="slide" axis="0 0 1" range="-0.1 0.2"/>
            <geom type="box" size="0.02 0.02 0.1"/>
            <body name="b4" pos="0 0 0.2" quat="0.9238795 0.3826834 0 0">
              <joint name="q4" type="hinge" axis="1 0 0" range="-2.5 2.5"/>
              <geom type="sphere" size="0.03"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_an_mjcf_arm_is_attached_as_it_is_and_its_camera_jacobian_is_mujocos(tmp_path):
    """An MJCF arm: the camera on its last body at the mount pose; MuJoCo's attached model and Pinocchio's agree
    (pose and LOCAL Jacobian to 1e-9), with a position and a velocity actuator on each joint."""
    (tmp_path / "mine.xml").write_text(MJCF_ARM)
    desc = load_description("mine.xml", tmp_path, camera_t=(0.0, 0.0, 0.05), camera_thetau_deg=(0.0, 30.0, 0.0))
    assert desc.camera_link == "b4" and desc.joint_names == ["q1", "q2", "q3", "q4"]
    wMb = np.eye(4)
    wMb[:3, 3] = [0.2, 0.1, -0.1]
    m = _built(desc, wMb)
    d = mujoco.MjData(m)
    assert {m.actuator(a).name for a in range(m.nu)} == {f"q{k}_{x}" for k in range(1, 5) for x in ("pos", "vel")}
    jids = [m.joint(j).id for j in desc.joint_names]
    site, fid = m.site("camera").id, desc.model.getFrameId("camera")
    pdata = desc.model.createData()
    rng = np.random.default_rng(4)
    for _ in range(5):
        q = rng.uniform(desc.model.lowerPositionLimit, desc.model.upperPositionLimit)
        d.qpos[m.jnt_qposadr[jids]] = q
        mujoco.mj_forward(m, d)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, site)
        R = d.site_xmat[site].reshape(3, 3)
        J_mj = np.vstack([R.T @ jp, R.T @ jr])[:, m.jnt_dofadr[jids]]
        np.testing.assert_allclose(J_mj, pin.computeFrameJacobian(desc.model, pdata, q, fid, pin.LOCAL), atol=1e-9)
        pin.framesForwardKinematics(desc.model, pdata, q)
        np.testing.assert_allclose((wMb @ pdata.oMf[fid].homogeneous)[:3, 3], d.site_xpos[site], atol=1e-9)


def _refusal(p: Path) -> str:
    with pytest.raises(ArmConfigError) as info:
        arm_plant(load_scenario(p, overrides=SMALL))
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def test_a_missing_arm_file_is_refused_at_arm_model(tmp_path):
    msg = _refusal(_user_cylinder(tmp_path, 'model = "arms/nowhere.urdf"'))
    assert "arm.model" in msg and "nowhere.urdf" in msg


def test_an_unknown_arm_name_is_refused_listing_the_names(tmp_path):
    msg = _refusal(_user_cylinder(tmp_path, 'model = "kuka"'))
    assert "arm.model" in msg and "panda" in msg and "xarm7" in msg


def test_a_camera_link_not_in_the_chain_is_refused_at_arm_camera_link(tmp_path):
    """A link that does not exist, and a finger link (off the chain to the hand), are both refused."""
    msg = _refusal(_user_cylinder(tmp_path, 'model = "panda"\ncamera_link = "panda_nolink"'))
    assert "arm.camera_link" in msg and "panda_nolink" in msg and "panda_hand" in msg
    msg = _refusal(_user_cylinder(tmp_path, 'model = "panda"\ncamera_link = "panda_leftfinger"'))
    assert "arm.camera_link" in msg and "panda_leftfinger" in msg


def test_a_model_without_joints_is_refused_at_arm_model(tmp_path):
    msg = _refusal(_user_cylinder(tmp_path, 'model = "arms/mine.urdf"', primitive_arm_urdf(joints=0)))
    assert "arm.model" in msg and "no moving joint" in msg


def test_robot_arm_needs_a_model(tmp_path):
    p = edited(tmp_path, "cylinder", 'robot = "ur5"', 'robot = "arm"')
    assert "arm.model" in _refusal(p)


def test_q0_of_the_wrong_length_names_the_arms_joint_count(tmp_path):
    msg = _refusal(_user_cylinder(tmp_path, 'model = "panda"\nq0 = [0, 0, 0, -1.5, 0, 1.5]'))
    assert "arm.q0" in msg and "7" in msg


@pytest.mark.slow
def test_the_command_refuses_a_missing_arm_file_in_one_line_exit_2(tmp_path):
    p = _user_cylinder(tmp_path, 'model = "arms/nowhere.urdf"')
    r = subprocess.run(
        [sys.executable, "-m", "vservo_sim.app.cli", "run", str(p), "--quiet"],
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "arm.model" in r.stderr


def test_description_errors_are_input_errors():
    with pytest.raises(DescriptionError, match="arm.model"):
        load_description("nowhere.urdf", Path("."))


def test_list_shows_the_nameable_arms_with_their_joint_counts(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    for name, n in JOINTS.items():
        assert any(line.split()[:3] == [name, str(n), "joints"] for line in out.splitlines()), (name, out)
