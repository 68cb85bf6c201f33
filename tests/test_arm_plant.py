"""The UR5 plant closes the loop on rendered images: it converges like the ideal run, losing nothing."""

from __future__ import annotations

import time

import numpy as np
import pytest

from vservo_sim.loop import runner
from vservo_sim.scenario.plants import make_plant, plant_factory
from vservo_sim.scenario.scenario import ScenarioError, load_scenario
from vservo_sim.sim import vision_plant
from vservo_sim.sim.arm_plant import ArmConfigError, ArmPlant, arm_plant

SMALL = {"robot": "ur5", "camera.width": 320, "camera.height": 240, "camera.fovy_deg": 45.0}


@pytest.fixture(scope="module")
def sphere_runs():
    sc = load_scenario("sphere", overrides=SMALL)
    plant = arm_plant(sc)
    plant.conds = []  # cond(J_c) at each commanded configuration, computed here independently
    apply = plant.apply

    def recording_apply(T_S):
        plant.conds.append(float(np.linalg.cond(plant.world.arm.jacobian(plant.world.q))))
        return apply(T_S)

    plant.apply = recording_apply
    rendered = runner.run(sc, plant=plant, max_iterations=60)
    ideal = runner.run(sc, plant=make_plant(sc, ideal=True), max_iterations=60)
    yield sc, plant, rendered, ideal
    plant.close()


def test_ur5_is_in_the_plant_table():
    """robot = "ur5" is built by arm_plant, imported from the static table when asked for."""
    assert plant_factory("ur5") is arm_plant


def test_starts_at_the_scenario_start_pose(sphere_runs):
    """The arm's reset puts the camera at the scenario's start cMo (by IK)."""
    sc, _, rendered, _ = sphere_runs
    assert np.allclose(rendered.cMo[0], sc.start_cMo, atol=1e-6)


def test_nothing_is_lost_and_error_decays(sphere_runs):
    """On rendered images the sphere is tracked through the run and ||s - s_d|| decays as in the ideal run."""
    _, _, rendered, ideal = sphere_runs
    assert rendered.status == "max_iterations", rendered.summary["message"]
    assert rendered.error_norm[-1] < 0.7 * rendered.error_norm[0]
    assert rendered.error_norm[-1] == pytest.approx(ideal.error_norm[-1], rel=0.1)


def test_camera_follows_the_ideal_trajectory(sphere_runs):
    """After 60 rendered iterations the true camera pose is within 1 cm of the ideal run's."""
    _, _, rendered, ideal = sphere_runs
    assert np.linalg.norm(rendered.cMo[-1][:3, 3] - ideal.cMo[-1][:3, 3]) < 0.01


def test_summary_reports_the_worst_conditioning_of_the_run(sphere_runs):
    """``cond_max`` is the largest condition number of the camera Jacobian over the commanded configurations."""
    _, plant, rendered, _ = sphere_runs
    assert len(plant.conds) == rendered.summary["iterations"]
    assert rendered.summary["plant"]["cond_max"] == pytest.approx(max(plant.conds), rel=1e-9)


def test_summary_reports_the_extraction_error_of_the_measured_sphere(sphere_runs):
    """The reduced sphere is measured as its full outline: its extraction error is the pixel distance between the
    measured and the true centres over the frames (median and max), and the moments relative to mu."""
    sc, plant, rendered, _ = sphere_runs
    err = rendered.summary["plant"]["extraction_error"]["sphere"]
    m, e = np.array(plant._s_meas), np.array(plant._s_true)
    K = plant.intrinsics
    d = np.linalg.norm(K.to_pixels(m[:, :2]) - K.to_pixels(e[:, :2]), axis=1)
    assert err["centre_px"]["median"] == pytest.approx(np.median(d), rel=1e-12)
    assert err["centre_px"]["max"] == pytest.approx(d.max(), rel=1e-12)
    assert set(err) == {"centre_px", "mu20_rel", "mu11_rel", "mu02_rel"}
    assert len(plant.timings["render"]) == rendered.summary["iterations"] + 1


def test_apply_reports_joint_velocities(sphere_runs):
    """apply() returns the commanded qdot, the condition number and J_c qdot as the applied twist."""
    _, plant, _, _ = sphere_runs
    plant.reset()
    plant.observe()
    T_S = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.02])
    info = plant.apply(T_S)
    assert info.status == "ok" and info.cond > 1.0
    assert np.allclose(info.T_S_applied, T_S, atol=1e-9)
    assert info.qdot.shape == (6,)


def test_each_observation_is_a_new_image_the_plant_never_writes_again(sphere_runs):
    """The runner hands the plant's frame to the recorder without a copy (``copy_image=False``): each
    observation's image is its own array, which later observations leave as it was."""
    _, plant, _, _ = sphere_runs
    plant.reset()
    first = plant.observe().image
    kept = first.copy()
    plant.apply(np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.05]))
    second = plant.observe().image
    assert not np.shares_memory(first, second)
    assert np.array_equal(first, kept) and not np.array_equal(second, kept)


def test_on_frame_is_called_once_between_the_render_and_the_extraction(sphere_runs, monkeypatch):
    """observe(on_frame=...) calls it after the frame is rendered and before the tracker measures it, once per
    observation (where the runner hands the recording its batch), and its time is neither stage's: an on_frame
    that takes an hour on the plant's clock leaves both stages' timings under it."""
    _, plant, _, _ = sphere_runs
    hour = 3600.0
    clock = {"offset": 0.0}

    class Clock:  # the plant's ``time``, whose perf_counter jumps an hour at each on_frame
        def __getattr__(self, name):
            return getattr(time, name)

        def perf_counter(self) -> float:
            return time.perf_counter() + clock["offset"]

    monkeypatch.setattr(vision_plant, "time", Clock())
    plant.reset()
    order: list[str] = []
    render, tracker = plant.world.render, plant.tracker
    plant.world.render = lambda: order.append("render") or render()
    init, update = tracker.init, tracker.update
    tracker.init = lambda *a, **k: order.append("extract") or init(*a, **k)
    tracker.update = lambda *a, **k: order.append("extract") or update(*a, **k)

    def on_frame():
        order.append("frame")
        clock["offset"] += hour

    try:
        for _ in range(2):
            assert plant.observe(on_frame=on_frame).status == "ok"
    finally:
        del plant.world.render, tracker.init, tracker.update
    assert order == ["render", "frame", "extract"] * 2
    assert max(plant.timings["render"]) < hour and max(plant.timings["extract"]) < hour


def test_unknown_arm_key_is_rejected_when_the_file_is_read():
    """An [arm] key the schema does not declare is refused on load, naming it and the valid keys."""
    with pytest.raises(ScenarioError, match=r"arm\.gripper: unknown key \(valid keys here: scene, q0"):
        load_scenario("sphere", overrides={**SMALL, "arm.gripper": True})


def test_unknown_scene_is_a_config_error_naming_the_key_and_the_scenes():
    """arm.scene naming no file: an ArmConfigError (exit 2) that lists the scenes, before anything renders."""
    sc = load_scenario("sphere", overrides={**SMALL, "arm.scene": "ur5_nowhere"})
    with pytest.raises(ArmConfigError, match=r"arm\.scene: .*ur5_cylinder"):
        arm_plant(sc)


def test_plant_needs_a_start():
    """A plant without q0 nor start_cMo is a configuration error."""
    with pytest.raises(ArmConfigError):
        ArmPlant(None, None, 0.04)


@pytest.mark.slow
def test_cylinder_rendered_run_matches_ideal():
    """Cylinder on 640x480 rendered images, 600 iterations: nothing lost, true features within 1e-3 of ideal."""
    sc = load_scenario("cylinder", overrides={"robot": "ur5"})
    plant = arm_plant(sc)
    try:
        rendered = runner.run(sc, plant=plant, max_iterations=600)
    finally:
        plant.close()
    ideal = runner.run(sc, plant=make_plant(sc, ideal=True), max_iterations=600)
    assert rendered.status == "max_iterations", rendered.summary["message"]
    s_r, s_i = sc.features.project(rendered.cMo[-1]), sc.features.project(ideal.cMo[-1])
    assert np.abs(sc.features.error(s_r, s_i)).max() < 1e-3
