"""The 3D terms estimated on-line (Eq. 43, ``task.terms = "estimated"``): the filters of
vservo_sim.control.terms recover depths and a cylinder's limb plane from the feature motion and the known twist,
keep their estimate when the motion does not reveal them, and a run carries each estimate beside its ground truth."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from helpers import edited
from vservo_sim.app.outputs import write_trace
from vservo_sim.control.terms import MIN_FLOW, InverseDepth, LimbPlane, OnlineTerms, scaled_terms, terms_filter
from vservo_sim.features import Cylinder, FeatureSet, Point
from vservo_sim.features.cylinder import cylinder_from_limb_plane, cylinder_interaction, limb_plane_interaction
from vservo_sim.geometry import move_camera, pose
from vservo_sim.loop.runner import run
from vservo_sim.record.entities import terms_scalar
from vservo_sim.scenario.scenario import ScenarioError, load_scenario
from vservo_sim.scenario.task import make_task
from vservo_sim.sim.batch import BatchError, run_batch

CMO = pose((-0.15, 0.1, 1.4), (5.0, 10.0, 20.0), degrees=True)
TWISTS = np.array([
    [0.10, -0.20, 0.30, 0.2, -0.1, 0.3],
    [-0.05, 0.10, -0.02, 0.0, 0.3, -0.1],
    [0.20, 0.05, 0.10, -0.2, 0.0, 0.1],
])  # fmt: skip
CYL = Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.1)
PT = Point([0.05, 0.02, 0.1])


def _pi(cMo: np.ndarray) -> np.ndarray:
    x0 = np.asarray(CYL.axis(cMo)[0])
    return x0 / (x0 @ x0 - CYL.radius**2)


def _s_dot(f, cMo: np.ndarray, T: np.ndarray, h: float = 1e-6) -> np.ndarray:
    return (f.project(move_camera(cMo, T, h)) - f.project(move_camera(cMo, T, -h))) / (2 * h)


# -- the geometry the filters rest on -----------------------------------------------------------------------


def test_the_cylinders_L_from_its_limb_plane_is_eq_22():
    x0 = CYL.terms(CMO)["x0"]
    s = CYL.project(CMO)
    np.testing.assert_allclose(limb_plane_interaction(s, _pi(CMO)), cylinder_interaction(s, x0, CYL.radius), atol=1e-15)


def test_the_limb_plane_and_the_image_give_back_the_axis_point_and_the_radius():
    x0, r, u = cylinder_from_limb_plane(CYL.project(CMO), _pi(CMO))
    np.testing.assert_allclose(x0, CYL.axis(CMO)[0], atol=1e-12)
    assert r == pytest.approx(CYL.radius, abs=1e-12)
    assert abs(float(u @ np.asarray(CYL.axis(CMO)[1]))) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("T", TWISTS)
def test_the_filters_rates_are_the_true_rates_of_1_over_z_and_of_the_limb_plane(T):
    h = 1e-6
    rz = [1.0 / PT.terms(move_camera(CMO, T, d))["z"] for d in (h, -h)]
    f, _ = InverseDepth(np.array([1.0])).rate(np.array([1.0 / PT.terms(CMO)["z"]]), PT.project(CMO), T)
    assert f[0] == pytest.approx((rz[0] - rz[1]) / (2 * h), rel=1e-6)
    f, _ = LimbPlane(_pi(CMO)).rate(_pi(CMO), CYL.project(CMO), T)
    np.testing.assert_allclose(f, (_pi(move_camera(CMO, T, h)) - _pi(move_camera(CMO, T, -h))) / (2 * h), atol=1e-7)


# -- the filters ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("n, sigma0, rel", [(1, 1e4, 1e-8), (150, None, 1e-3)], ids=["least-squares", "kalman"])
def test_a_points_depth_is_recovered_from_the_exact_feature_motion(n, sigma0, rel):
    """Without a prior (a huge initial variance) one exact measurement is the least-squares depth; with the
    default prior the guess's weight fades as measurements accumulate."""
    z = PT.terms(CMO)["z"]
    flt = terms_filter(PT, {"z": 1.5 * z})
    if sigma0 is not None:
        flt.P[:] = sigma0**2
    for T in np.tile(TWISTS, (50, 1))[:n]:
        assert flt.correct(PT.project(CMO), _s_dot(PT, CMO, T), T)
    assert 1.0 / flt.theta[0] == pytest.approx(z, rel=rel)


def test_a_cylinders_limb_plane_is_recovered_from_the_exact_motion_of_its_limb_lines():
    true = CYL.terms(CMO)
    flt = terms_filter(CYL, scaled_terms(CYL, true, 1.5))
    flt.P = np.eye(3) * 1e8  # no prior: three twists fix the three parameters (4 rows each)
    for T in TWISTS:
        assert flt.correct(CYL.project(CMO), _s_dot(CYL, CMO, T), T)
    np.testing.assert_allclose(flt.theta, _pi(CMO), rtol=1e-7)
    est = flt.terms(CYL.project(CMO))
    np.testing.assert_allclose(est["x0"], true["x0"], rtol=1e-7)
    assert est["radius"] == pytest.approx(CYL.radius, rel=1e-7)


@pytest.mark.parametrize("feature", [PT, CYL], ids=["point", "cylinder"])
def test_a_pure_rotation_tells_nothing_and_leaves_the_estimate_as_it_was(feature):
    flt = terms_filter(feature, scaled_terms(feature, feature.terms(CMO), 1.5))
    before = flt.theta.copy()
    T = np.array([0.0, 0.0, 0.0, 0.2, -0.1, 0.3])
    assert not flt.correct(feature.project(CMO), _s_dot(feature, CMO, T), T)
    np.testing.assert_array_equal(flt.theta, before)
    assert (flt.updates, flt.skipped) == (0, 1)


def test_a_translation_below_the_observability_bound_does_not_update():
    flt = terms_filter(PT, {"z": 2.0})
    T = np.array([0.3 * MIN_FLOW, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert not flt.correct(PT.project(CMO), _s_dot(PT, CMO, T), T)


def test_over_sampled_periods_the_estimates_follow_the_true_terms_from_a_guess_50_percent_off():
    """Periods of 40 ms, the camera moving by each twist in turn: the filter sees s_k and the twist only."""
    fs = FeatureSet([Point([0.1, -0.1, 0.0]), Point([-0.1, 0.1, 0.05]), CYL])
    est = OnlineTerms(fs, 0.04, 1.5)
    cMo = CMO
    terms = est.observe(fs.project(cMo), fs.terms(cMo))
    assert est.values_of(terms)[0] == pytest.approx(1.5 * fs.terms(cMo)[0]["z"])
    for k in range(60):
        T = 0.3 * TWISTS[k % 3]
        est.moved(T)
        cMo = move_camera(cMo, T, 0.04)
        terms = est.observe(fs.project(cMo), None)
    errors = est.errors(est.values_of(terms), est.values_of(fs.terms(cMo)))
    assert max(errors.values()) < 5e-3, errors


# -- a run ----------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def rigid_estimated():
    sc = load_scenario("rigid", {"task.interaction": "current", "task.terms": "estimated", "task.terms_guess": 1.5})
    return sc, run(sc)


def test_an_ideal_run_from_depths_50_percent_off_converges_with_small_final_depth_errors(rigid_estimated):
    sc, r = rigid_estimated
    t = r.summary["terms"]
    assert r.status == "converged"
    assert t["source"] == "estimated" and t["guess"] == 1.5
    assert t["max_relative_error"] < 5e-3
    assert t["within_1pct_at"] is not None and t["within_1pct_at"] < 20
    np.testing.assert_allclose(r.terms_estimated[0], 1.5 * r.terms_true[0])  # the guess, at the first row


def test_the_control_uses_the_estimate_its_first_twist_is_that_of_L_with_the_guessed_depths(rigid_estimated):
    sc, r = rigid_estimated
    fs = sc.features
    s0 = fs.project(sc.start_cMo)
    guessed = [{"z": 1.5 * t["z"]} for t in fs.terms(sc.start_cMo)]
    task = make_task(sc)
    np.testing.assert_allclose(r.T_S[0], task.step(fs.error(s0), fs.interaction_from(s0, guessed)), atol=1e-12)
    task.reset()
    true_twist = task.step(fs.error(s0), fs.interaction_from(s0, fs.terms(sc.start_cMo)))
    assert np.abs(r.T_S[0] - true_twist).max() > 1e-2


def test_the_ground_truth_run_has_no_estimates_and_converges_like_the_estimated_one(rigid_estimated):
    sc, r = rigid_estimated
    gt = run(load_scenario("rigid", {"task.interaction": "current"}))
    assert "terms" not in gt.summary and gt.terms_labels is None
    assert abs(gt.summary["converged_at"] - r.summary["converged_at"]) <= 5


def test_the_trace_carries_each_estimate_with_its_ground_truth(rigid_estimated, tmp_path):
    sc, r = rigid_estimated
    assert r.terms_labels == ["point0.z", "point1.z", "point2.z", "point3.z"]
    assert r.terms_estimated.shape == r.terms_true.shape == (len(r.iters), 4)
    z_true = np.array([[t["z"] for t in sc.features.terms(M)] for M in r.cMo])
    np.testing.assert_allclose(r.terms_true, z_true, rtol=1e-12)
    assert np.abs(r.terms_estimated[-1] - z_true[-1]).max() < 5e-3
    rows = list(csv.DictReader(open(write_trace(r, tmp_path / "trace.csv"))))
    assert float(rows[-1]["est_point2.z"]) == r.terms_estimated[-1, 2]
    assert float(rows[0]["true_point2.z"]) == r.terms_true[0, 2]


class _Spy:
    def __init__(self) -> None:
        self.steps: list[dict] = []

    def log_step(self, **kw) -> None:
        self.steps.append(kw)

    def log_robot(self, links) -> None:
        pass

    def log_phase(self, name) -> None:
        pass

    def hand_over(self) -> None:
        pass


def test_the_recording_gets_each_estimate_and_its_ground_truth_as_scalars():
    sc = load_scenario("rigid", {"task.interaction": "mean", "task.terms": "estimated", "task.stop.max_iterations": 5})
    spy = _Spy()
    r = run(sc, recorder=spy)
    last = spy.steps[-1]["scalars"]
    assert last[terms_scalar("point1.z", "estimated")] == r.terms_estimated[-1, 1]
    assert last[terms_scalar("point1.z", "true")] == r.terms_true[-1, 1]


def test_the_cylinder_on_the_ideal_camera_estimates_its_axis_and_radius_from_a_guess_50_percent_off():
    sc = load_scenario("cylinder", {"robot": "ideal", "task.interaction": "current", "task.terms": "estimated",
                                    "task.stop.max_iterations": 400})  # fmt: skip
    r = run(sc)
    t = r.summary["terms"]
    assert t["labels"] == ["cylinder0.x0_x", "cylinder0.x0_y", "cylinder0.x0_z", "cylinder0.radius"]
    assert r.terms_estimated[0, 3] == pytest.approx(0.15)
    assert t["max_relative_error"] < 1e-2
    assert r.error_norm[-1] < 0.25 * r.error_norm[0]  # lambda = 0.1: 400 periods are 1.6 time constants


# -- what is refused ------------------------------------------------------------------------------------------


def test_the_batch_refuses_estimated_terms_in_one_line():
    sc = load_scenario("rigid", {"task.interaction": "current", "task.terms": "estimated"})
    with pytest.raises(BatchError, match=r"task.terms = 'estimated'.*not supported by the batch") as exc:
        run_batch(sc, start_cMo=np.stack([sc.start_cMo] * 2))
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize(
    "overrides, expected",
    [
        ({"task.terms": "estimated"}, r"task: terms: 'estimated' 3D terms are for interaction = 'current' or 'mean'"),
        ({"task.terms": "guessed", "task.interaction": "current"}, r"task.terms"),
        ({"task.terms": "estimated", "task.interaction": "current", "task.terms_guess": 0.0}, r"task.terms_guess"),
        ({"task.terms": "estimated", "task.interaction": "current",
          "target_motion": {"law": "constant", "velocity": [0.01, 0, 0, 0, 0, 0]}}, r"static target"),
    ],
    ids=["desired-L", "unknown-source", "zero-guess", "moving-target"],
)
def test_bad_terms_keys_are_one_clear_line(overrides, expected):
    with pytest.raises(ScenarioError, match=expected) as exc:
        load_scenario("rigid", overrides)
    assert "\n" not in str(exc.value)


def test_phases_with_estimated_terms_are_refused_in_one_line():
    with pytest.raises(ScenarioError, match=r"task.terms: 'estimated' is not supported with \[\[phases\]\]") as exc:
        load_scenario("wall_and_corner", {"task.interaction": "current", "task.terms": "estimated"})
    assert "\n" not in str(exc.value)


def test_a_feature_without_an_estimator_is_named(tmp_path):
    path = edited(tmp_path, "sphere", 'interaction = "desired"', 'interaction = "current"\nterms = "estimated"')
    with pytest.raises(ScenarioError, match=r"task.terms: 'estimated' estimates the 3D terms of points and "
                                            r"cylinders, not of a sphere") as exc:  # fmt: skip
        load_scenario(path)
    assert "\n" not in str(exc.value)


@pytest.mark.slow
def test_on_the_rendered_ur5_the_four_points_depths_converge_from_a_guess_50_percent_off():
    """Measured features (320x240 images), the arm's applied twist: the depths come within a few per cent of
    the truth while the image error falls (docs/studies/estimated_terms.md has the whole runs)."""
    from vservo_sim.scenario.plants import make_plant

    sc = load_scenario("rigid", {"robot": "ur5", "arm.scene": "ur5_points", "camera.width": 320,
                                 "camera.height": 240, "camera.fovy_deg": 45.0, "task.interaction": "current",
                                 "task.terms": "estimated", "task.stop.max_iterations": 120})  # fmt: skip
    plant = make_plant(sc)
    try:
        r = run(sc, plant=plant)
    finally:
        plant.close()
    assert r.summary["plant"]["terms_source"] == "ground_truth"  # for the comparison only; L used the estimate
    assert r.summary["terms"]["max_relative_error"] < 0.03
    assert r.error_norm[-1] < 0.05 * r.error_norm[0]


def test_estimated_terms_with_latency_are_refused_in_one_line():
    """The filter pairs each image with its own period's twist: an older image would bias it, so the pair is
    refused (naming both keys)."""
    from vservo_sim.scenario.scenario import ScenarioError, load_scenario

    with pytest.raises(ScenarioError, match=r"task.terms.*latency_frames"):
        load_scenario("rigid", {"task.interaction": "current", "task.terms": "estimated",
                                "perturbations.latency_frames": 1,
                                "camera": {"width": 640, "height": 480, "fovy_deg": 45.0}})
