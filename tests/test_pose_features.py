"""PBVS and 2½-D as feature types: their interaction matrices against finite differences, the pose from the
image (exact from exact points, OpenCV's answer from noisy ones, perturbed by a calibration error as a real
PBVS is), a scenario choosing its scheme by its targets, and the known paths of each scheme (straight to
O(dt): the ideal camera integrates ``exp(T_S dt)``, a screw, so each straight line of the continuous law is
followed to first order in ``dt``; halving ``dt`` halves the deviation)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests.helpers import assert_measured_interaction_matches_fd, random_pose
from vservo_sim.errors import InputError
from vservo_sim.features import FeatureSet
from vservo_sim.features.pose import ModelPoints, PoseFeature, pose_from_points
from vservo_sim.features.twohalf_d import TwoHalfD
from vservo_sim.geometry import pose
from vservo_sim.pinhole.calibration import CameraBelief
from vservo_sim.pinhole.intrinsics import Intrinsics
from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.scenario.task import make_task
from vservo_sim.sim.batch import run_batch
from vservo_sim.vision.extractors import extractor_for

SQUARE = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]
CD = pose([0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
START = pose([0.1, -0.05, 1.3], [0.2, -0.1, 1.5])


def _types():
    out = [PoseFeature(SQUARE, "camera"), PoseFeature(SQUARE, "object"), TwoHalfD(SQUARE, 2)]
    for f in out:
        f.at_desired_pose(CD)
    return out


@pytest.mark.parametrize("f", _types(), ids=lambda f: f.describe())
def test_interaction_matches_finite_differences_up_to_large_rotations(f):
    """L(s) (no 3D terms) is ds/dt = L T_S, at random poses and with the rotation to the desired pose near pi."""
    rng = np.random.default_rng(3)
    poses = [random_pose(rng, max_angle_deg=60.0) for _ in range(6)]
    poses += [pose([0.05, 0.02, 1.2], [0.1, -0.1, 2.9]), pose([0.0, 0.0, 1.0], [0.0, 0.0, 3.0])]
    for cMo in poses:
        assert_measured_interaction_matches_fd(f, cMo, rtol=1e-6)


@pytest.mark.parametrize("f", _types(), ids=lambda f: f.describe())
def test_the_image_measures_the_points_and_gives_the_values_back(f):
    """The image measures the target's points (their extractor is the point-set one); the values from the points
    are the exact ones, and the points from the values are the projection (to_measured, for the tracker)."""
    assert isinstance(f.measured(), ModelPoints) and type(extractor_for(f)).__name__ == "ModelPointsExtractor"
    s = f.project(START)
    np.testing.assert_allclose(f.from_measured(f.measured().project(START)), s, atol=1e-10)
    np.testing.assert_allclose(f.to_measured(s), f.measured().project(START), atol=1e-12)
    np.testing.assert_allclose(FeatureSet([f]).project(CD)[3:], 0.0, atol=1e-12)  # no rotation at the desired pose


def test_the_pose_from_points_is_exact_and_agrees_with_opencv_under_noise():
    """Exact points give the exact pose; noisy ones the reprojection optimum that OpenCV's solvePnP finds."""
    m = ModelPoints(SQUARE + [[0.0, 0.05, 0.0]])
    np.testing.assert_allclose(pose_from_points(m, m.project(START)), START, atol=1e-10)
    rng = np.random.default_rng(0)
    s = m.project(START) + rng.normal(0.0, 2e-3, m.size)
    est = pose_from_points(m, s)
    ok, r, t = cv2.solvePnP(m.xyz.T.copy(), s.reshape(-1, 1, 2), np.eye(3), None, flags=cv2.SOLVEPNP_ITERATIVE)
    assert ok
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-15)
    r, t = cv2.solvePnPRefineLM(m.xyz.T.copy(), s.reshape(-1, 1, 2), np.eye(3), None, r, t, crit)
    np.testing.assert_allclose(est[:3, 3], t.ravel(), atol=1e-4)  # OpenCV stops short along the flat direction
    np.testing.assert_allclose(est[:3, :3], cv2.Rodrigues(r)[0], atol=1e-4)
    M_cv = np.eye(4)
    M_cv[:3, :3], M_cv[:3, 3] = cv2.Rodrigues(r)[0], t.ravel()
    assert np.linalg.norm(m.project(est) - s) <= np.linalg.norm(m.project(M_cv) - s) + 1e-12
    assert np.linalg.norm(est[:3, 3] - START[:3, 3]) > 1e-4  # the noise moves the estimate: an estimate


def test_a_calibration_error_acts_on_the_points_the_pose_is_estimated_from():
    """A focal length believed 10 % long: the pose is estimated from the points as the controller reads them, so
    the depth it reads is about 10 % longer; a moved principal point turns the estimated camera."""
    K = Intrinsics.from_fovy(60.0, 640, 480)
    fs = FeatureSet([PoseFeature(SQUARE, "object")])
    fs.set_desired_pose(CD)
    s_true = fs.project(START)
    s = CameraBelief(1.1).perceive_features(fs, START, s_true, K)
    assert s[2] == pytest.approx(1.1 * s_true[2], rel=0.02)
    s_pp = CameraBelief(1.0, (20.0, 0.0)).perceive_features(fs, START, s_true, K)
    assert np.linalg.norm(s_pp[3:] - s_true[3:]) > 0.01
    np.testing.assert_array_equal(CameraBelief().perceive_features(fs, START, s_true, K), s_true)


def test_the_first_order_noise_of_the_pose_matches_monte_carlo():
    """noise_sigma (first order through the points' L) is the spread of the pose estimated from noisy points."""
    f = _types()[0]
    s = f.project(START)
    rng = np.random.default_rng(1)
    draws = np.array([f.from_measured(f.measured().project(START) + rng.normal(0, 1e-4, 8)) for _ in range(300)])
    np.testing.assert_allclose(draws.std(axis=0), f.noise_sigma(s, 1e-4), rtol=0.15)


def test_a_scenario_chooses_its_scheme_by_its_targets():
    """pbvs and twohalf_d name their type; a desired value given as s (no desired pose to be relative to) and a
    reference point that is not one of the points are refused, each in one message."""
    assert type(load_scenario("pbvs").features.features[0]) is PoseFeature
    assert type(load_scenario("twohalf_d").features.features[0]) is TwoHalfD
    with pytest.raises(InputError, match="relative to the desired pose: give it as cMo"):
        load_scenario("pbvs", {"task.desired": {"s": [0.0] * 6}})
    with pytest.raises(InputError, match="reference point 7"):
        load_scenario("twohalf_d", {"targets": [{"type": "twohalf_d", "points": SQUARE, "reference": 7}]})


def _path(name: str, dt: float, start=START) -> np.ndarray:
    sc = load_scenario(name, {"task.dt": dt, "task.stop.max_iterations": int(5.0 / dt)})
    res = run_batch(sc, start_cMo=start[None], interaction="current", task=make_task(sc), trace=True)
    return res.traces[0]["cMo"]


def _bend(P: np.ndarray) -> float:
    """Largest distance of the polyline ``P`` from the chord of its ends, over the chord's length."""
    d = (P[-1] - P[0]) / np.linalg.norm(P[-1] - P[0])
    r = P - P[0]
    return float(np.linalg.norm(r - np.outer(r @ d, d), axis=1).max() / np.linalg.norm(P[-1] - P[0]))


def _centres(C: np.ndarray) -> np.ndarray:
    return -np.einsum("tji,tj->ti", C[:, :3, :3], C[:, :3, 3])


def _image(C: np.ndarray, p) -> np.ndarray:
    c = np.einsum("tij,j->ti", C[:, :3, :3], np.asarray(p, dtype=float)) + C[:, :3, 3]
    return c[:, :2] / c[:, 2:]


def test_pbvs_with_the_camera_translation_moves_the_camera_on_a_straight_line():
    """c*tc: the camera centre follows the straight line to its desired position (O(dt)); IBVS's does not."""
    b04, b01 = _bend(_centres(_path("pbvs", 0.04))), _bend(_centres(_path("pbvs", 0.01)))
    assert b01 < 2e-3 and b01 < 0.4 * b04
    assert _bend(_centres(_path("rigid", 0.01))) > 0.1


def test_ibvs_with_the_current_L_moves_each_point_on_a_straight_image_line():
    """Points in a plane parallel to the image, rolled 30 degrees: each image point goes straight to its desired
    image (O(dt)); under PBVS the same point curves."""
    start = pose([0.1, -0.05, 1.0], [0.0, 0.0, 0.5])
    C01, C04 = _path("rigid", 0.01, start), _path("rigid", 0.04, start)
    for p in SQUARE:
        assert _bend(_image(C01, p)) < 1e-3 and _bend(_image(C01, p)) < 0.4 * _bend(_image(C04, p))
    assert _bend(_image(_path("pbvs", 0.01, start), SQUARE[0])) > 0.02


def test_twohalf_d_keeps_its_reference_point_on_a_straight_image_path():
    """The reference point (point 0) goes straight to its desired image (O(dt)), under a rotation of 86 degrees
    where PBVS makes it curve."""
    b04, b01 = _bend(_image(_path("twohalf_d", 0.04), SQUARE[0])), _bend(_image(_path("twohalf_d", 0.01), SQUARE[0]))
    assert b01 < 3e-3 and b01 < 0.4 * b04
    assert _bend(_image(_path("pbvs", 0.01), SQUARE[0])) > 0.1


def test_a_focal_error_makes_pbvs_converge_to_a_wrong_pose_as_a_real_one_does():
    """With a focal length believed 10 % long (the pose estimated from the points as the controller reads them),
    PBVS still converges, on its estimate, to a camera 1/1.1 of the desired distance away in truth: where IBVS
    with the same error ends too (the points' image read 1.1 times too small)."""
    from vservo_sim.loop.runner import run

    over = {"perturbations.focal_scale": 1.1, "camera.width": 640, "camera.height": 480, "camera.fovy_deg": 60.0,
            "start.cMo": {"t": [0.05, -0.04, 1.3], "thetau_deg": [8.0, -6.0, 25.0]}}
    pbvs = run(load_scenario("pbvs", over))
    assert pbvs.status == "converged"
    assert pbvs.cMo[-1][2, 3] == pytest.approx(1.0 / 1.1, rel=0.01)
    ibvs = run(load_scenario("rigid", {k: v for k, v in over.items() if k != "start.cMo"}))
    assert ibvs.status == "converged" and ibvs.cMo[-1][2, 3] == pytest.approx(1.0 / 1.1, rel=1e-6)
    assert pbvs.cMo[-1][2, 3] == pytest.approx(ibvs.cMo[-1][2, 3], rel=1e-6)
