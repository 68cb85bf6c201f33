"""The MuJoCo world: resets to a camera pose, tracks joint velocities under gravity, renders its target."""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.features.cylinder import Cylinder
from vservo_sim.features.sphere import Sphere
from vservo_sim.geometry import pose
from vservo_sim.robots import UR5_HOME
from vservo_sim.sim.world import SceneError, TargetMismatchError, World


@pytest.fixture(scope="module")
def world():
    w = World("ur5_sphere", width=320, height=240, fovy_deg=50.0)
    yield w
    w.close()


def test_unknown_scene_is_a_scene_error():
    """Asking for a scene that does not exist raises SceneError naming the known scenes."""
    with pytest.raises(SceneError, match="ur5_cylinder"):
        World("no_such_scene")


def test_site_pose_matches_pinocchio(world):
    """The simulator's camera pose equals the Pinocchio model's at the simulated joints."""
    world.reset(UR5_HOME + 0.1)
    assert np.allclose(world.wMc, world.arm.camera_pose(world.q), atol=1e-9)


def test_link_poses_are_the_robot_bodies_base_first_then_the_camera(world):
    """link_poses: each robot body's simulated pose by name, base first, the camera last (= wMc); each call
    gives new matrices."""
    import mujoco

    world.reset(UR5_HOME + 0.2)
    links = world.link_poses()
    names = list(links)
    assert names[-1] == "camera" and len(names) >= 7
    np.testing.assert_array_equal(links["camera"], world.wMc)
    d = world.data
    for name in names[:-1]:
        b = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY, name)
        np.testing.assert_array_equal(links[name][:3, :3], d.xmat[b].reshape(3, 3))
        np.testing.assert_array_equal(links[name][:3, 3], d.xpos[b])
        np.testing.assert_array_equal(links[name][3], [0.0, 0.0, 0.0, 1.0])
    links[names[1]][:] = 0.0
    assert not np.array_equal(world.link_poses()[names[1]], links[names[1]])
    world.reset(UR5_HOME)
    assert not np.allclose(world.link_poses()[names[-2]], links[names[-2]])


def test_reset_to_cMo_places_the_camera(world):
    """After reset_to_cMo the true cMo is the requested one."""
    cMo = pose([0.03, -0.02, 0.9], [0.1, -0.05, 0.4])
    world.reset_to_cMo(cMo)
    assert np.allclose(world.cMo_true, cMo, atol=1e-9)


def test_joint_velocity_is_tracked_under_gravity(world):
    """Holding a joint-velocity command for 1 s moves the joints by qdot * 1 s to 2 mrad."""
    world.reset(UR5_HOME)
    qdot = np.array([0.1, -0.05, 0.08, 0.1, -0.1, 0.2])
    world.step(qdot, 1.0)
    assert np.abs(world.q - (UR5_HOME + qdot)).max() < 2e-3
    assert np.abs(world.qdot - qdot).max() < 2e-3


def test_zero_command_holds_the_arm(world):
    """A zero command keeps the arm where it is (gravity compensated): under 0.1 mrad after 1 s."""
    world.reset(UR5_HOME)
    world.step(np.zeros(6), 1.0)
    assert np.abs(world.q - UR5_HOME).max() < 1e-4


def test_step_takes_control_period_in_physics_steps(world):
    """One control period of 1/30 s is rounded to whole 2 ms physics steps, and time advances by them."""
    world.reset(UR5_HOME)
    n = world.step(np.zeros(6), 1.0 / 30.0)
    assert n == round((1.0 / 30.0) / world.dt_physics)
    assert world.time == pytest.approx(n * world.dt_physics)


def test_fovy_override_sets_intrinsics(world):
    """The fovy passed to the world is the one the intrinsics use."""
    f = (240 / 2) / np.tan(np.deg2rad(50.0) / 2)
    assert world.camera.intrinsics.fy == pytest.approx(f)


def test_scene_target_matches_sphere_scenario(world):
    """The sphere scene's target is the scenario's sphere (centre at the object origin, radius 10 cm)."""
    world.check_targets([Sphere([0.0, 0.0, 0.0], 0.1)])


def test_mismatched_target_is_rejected(world):
    """A scenario sphere of another radius than the scene's raises TargetMismatchError."""
    with pytest.raises(TargetMismatchError, match="sphere"):
        world.check_targets([Sphere([0.0, 0.0, 0.0], 0.08)])


def test_cylinder_scene_target_matches_axis():
    """The cylinder scene holds a cylinder along the object y axis; one along x is rejected."""
    with World("ur5_cylinder", width=64, height=48) as w:
        w.check_targets([Cylinder([0.0, 0.3, 0.0], [0.0, -1.0, 0.0], 0.1)])
        with pytest.raises(TargetMismatchError):
            w.check_targets([Cylinder([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.1)])


def test_target_is_bright_where_it_projects(world):
    """The rendered sphere covers the pixel where its centre projects; the floor far from it is darker."""
    cMo = pose([0.02, 0.01, 0.9], [0.0, 0.0, 0.3])
    world.reset_to_cMo(cMo)
    img = world.render().astype(float).mean(axis=2)
    K = world.camera.intrinsics
    u, v = K.to_pixels(cMo[:2, 3] / cMo[2, 3])
    assert img[int(round(v)), int(round(u))] > img[5, 5] + 100
