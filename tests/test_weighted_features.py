"""§3.2.5: features weighted smoothly in and out of the task as they enter and leave the image (the larger edge set
the paper prefers to one triangle), W = D L and C = (D L)+ D."""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.control.task import TaskFunction
from vservo_sim.features import FeatureSet, Point
from vservo_sim.geometry import pose
from vservo_sim.linkage.kernel import analyse
from vservo_sim.loop.runner import run
from vservo_sim.pinhole.intrinsics import Intrinsics
from vservo_sim.pinhole.visibility import FieldOfView, smoothstep
from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.sim.batch import BatchError, run_batch

K = Intrinsics.from_fovy(45.0, 640, 480)


def test_smoothstep_rises_from_0_to_1_with_zero_slope_at_both_ends():
    x = np.array([-1.0, 0.0, 0.25, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(smoothstep(x), [0.0, 0.0, 0.15625, 0.5, 1.0, 1.0])
    h = 1e-6
    assert smoothstep(np.array([h]))[0] < 1e-11 and 1.0 - smoothstep(np.array([1 - h]))[0] < 1e-11


def test_a_feature_weighs_by_its_distance_to_the_image_border():
    """1 from the band's width inside, 0 on the border and outside, smoothstep between; per component."""
    fov = FieldOfView(K)
    band_px = 40.0
    u = [320.0, 19.5, -0.5, -30.0]  # centre, 20 px inside the border at -0.5 px (half the band), on it, outside
    pts = [Point((0.0, 0.0, 0.0)) for _ in u]
    fs = FeatureSet(pts)
    xy = K.to_normalized(np.array([[x, 240.0] for x in u]))
    w = fov.weights(fs, xy.reshape(-1), None, band_px)
    np.testing.assert_allclose(w, np.repeat([1.0, 0.5, 0.0, 0.0], 2), atol=1e-9)


def test_the_weighted_task_with_every_weight_1_is_the_task():
    fs = FeatureSet([Point(p) for p in [(-0.1, -0.1, 0), (0.1, -0.1, 0), (0.1, 0.1, 0), (-0.1, 0.1, 0)]])
    fs.set_desired_pose(pose((0, 0, 1.0)))
    L_d = fs.interaction(pose((0, 0, 1.0)))
    e = np.random.default_rng(0).normal(scale=0.01, size=8)
    a, b = TaskFunction(L_d, 1.0, 0.04), TaskFunction(L_d, 1.0, 0.04)
    np.testing.assert_allclose(a.step(e), b.step(e, weights=np.ones(8)), atol=1e-14)


def test_a_component_of_weight_0_has_no_effect():
    fs = FeatureSet([Point(p) for p in [(-0.1, -0.1, 0), (0.1, -0.1, 0), (0.1, 0.1, 0), (-0.1, 0.1, 0), (0, 0, 0.1)]])
    fs.set_desired_pose(pose((0, 0, 1.0)))
    L_d = fs.interaction(pose((0, 0, 1.0)))
    w = np.ones(10)
    w[8:] = 0.0
    e = np.random.default_rng(1).normal(scale=0.01, size=10)
    e2 = e.copy()
    e2[8:] += 0.3
    T1 = TaskFunction(L_d, 1.0, 0.04).step(e, weights=w)
    T2 = TaskFunction(L_d, 1.0, 0.04).step(e2, weights=w)
    np.testing.assert_allclose(T1, T2, atol=1e-14)
    # ... and equals the task of the other features alone
    T4 = TaskFunction(L_d[:8], 1.0, 0.04).step(e[:8])
    np.testing.assert_allclose(T1, T4, atol=1e-12)


def test_the_edge_set_is_a_planar_linkage():
    sc = load_scenario("plane_mesh")
    lk = analyse(sc.L_desired())
    assert lk.name == "planar" and lk.kernel.shape[1] == 3


@pytest.fixture(scope="module")
def slide():
    return run(load_scenario("plane_mesh"))


def test_the_camera_slides_a_metre_as_edges_come_and_go(slide):
    """The slide along the plane runs its whole course: edges leave and enter, the task holds depth and tilt."""
    r = slide
    w = r.summary["plant"]["weighted_features"]
    assert r.status == "converged" and r.summary["iterations"] == 500
    travel = np.linalg.norm(r.cMo[-1][:3, 3] - r.cMo[0][:3, 3])
    assert travel > 0.8
    assert w["changes"] >= 10 and w["in_task_min"] >= 10 and w["in_task_max"] > w["in_task_min"]
    assert r.error_norm[-1] < 1e-6
    np.testing.assert_allclose(r.cMo[-1][2, 3], 1.0, atol=1e-6)


def test_smooth_weights_keep_the_twist_smooth_where_a_hard_switch_jumps():
    """While the task converges (the first 6 s, edges leaving as the camera comes down and slides), the largest
    second difference of T_S from period to period is several times smaller with the smooth band than when each
    edge switches in or out of the task at once."""

    def jerk(band_px: float) -> float:
        r = run(load_scenario("plane_mesh", {"task.visibility_band_px": band_px, "task.stop.max_iterations": 150}))
        assert r.summary["plant"]["weighted_features"]["changes"] >= 5
        return float(np.abs(np.diff(r.T_S[:-1], n=2, axis=0)).max())

    assert jerk(60.0) < 0.4 * jerk(1e-3)


def test_one_triangle_loses_its_edges_on_the_same_slide():
    sc = load_scenario(
        "plane",
        {
            "camera": {"width": 640, "height": 480, "fovy_deg": 45.0},
            "task.secondary": {"type": "screw", "screw": [1, 0, 0, 0, 0, 0], "speed": 0.05},
            "task.stop.at_convergence": False,
            "task.stop.max_iterations": 500,
        },
    )
    r = run(sc)
    assert r.status == "lost" and r.summary["iterations"] < 500


def test_weighting_is_refused_where_it_is_not_supported(capsys):
    from vservo_sim.app import cli

    sc = load_scenario("plane_mesh")
    with pytest.raises(BatchError, match="visibility_band_px"):
        run_batch(sc, start_cMo=np.stack([sc.start_cMo]))
    with pytest.raises(Exception, match="visibility_band_px"):
        run(load_scenario("plane_mesh", {"robot": "ur5", "arm": {"scene": "ur5_plane"}}))
    with pytest.raises(Exception, match=r"visibility_band_px.*camera"):
        run(load_scenario("plane_mesh", {"camera": None}))
    assert cli.main(["run", "plane_mesh", "--quiet", "--max-iter", "2"]) == 0
