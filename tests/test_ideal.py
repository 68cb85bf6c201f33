"""The ideal free-flying camera: exact motion, exact features, seeded perturbations."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import random_pose
from vservo_sim.features import FeatureSet, Point
from vservo_sim.features.line import Line
from vservo_sim.geometry import exp_twist, inverse, move_camera, pose
from vservo_sim.pinhole.intrinsics import Intrinsics
from vservo_sim.scenario.schema import ConstantMotion
from vservo_sim.sim.ideal import IdealPlant
from vservo_sim.sim.motion import target_motion_law

SQUARE = [[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0]]
K = Intrinsics.from_fovy(60.0, 640, 480)


def points() -> FeatureSet:
    return FeatureSet([Point(p) for p in SQUARE])


def test_camera_integrates_the_twist_with_the_exponential_map():
    """wMc <- wMc exp(T_S dt), so the object pose follows move_camera."""
    cMo = pose([0.1, 0.0, 1.2], [0.1, 0.2, 0.3])
    plant = IdealPlant(points(), cMo, 0.04)
    T = np.array([0.1, -0.2, 0.05, 0.3, 0.1, -0.4])
    plant.apply(T)
    np.testing.assert_allclose(plant.wMc, inverse(cMo) @ exp_twist(T, 0.04), atol=1e-14)
    np.testing.assert_allclose(plant.observe().cMo_true, move_camera(cMo, T, 0.04), atol=1e-14)


@pytest.mark.parametrize("make", [points, lambda: FeatureSet([Line([0, 0, 0], [0, 1, 0]), Point([0.1, 0, 0])])])
def test_observed_features_are_the_exact_projection(make):
    """Without perturbations, s equals FeatureSet.project (fast point path and generic path alike)."""
    rng = np.random.default_rng(0)
    fs = make()
    for _ in range(5):
        cMo = random_pose(rng)
        obs = IdealPlant(fs, cMo, 0.04).observe()
        np.testing.assert_allclose(obs.s, fs.project(cMo), atol=1e-14)
        assert obs.status == "ok"


def test_ground_truth_terms_are_labelled():
    """Asked for terms, the plant gives the true 3D terms, labelled ground_truth."""
    cMo = pose([0, 0, 1.5])
    obs = IdealPlant(points(), cMo, 0.04, supply_terms=True).observe()
    assert obs.terms_source == "ground_truth"
    assert obs.terms == points().terms(cMo)


def test_a_point_behind_the_camera_is_reported_lost():
    """A primitive behind the image plane gives status lost with a message, not an exception."""
    obs = IdealPlant(points(), pose([0, 0, -1.0]), 0.04).observe()
    assert obs.status == "lost" and obs.s is None and "behind" in obs.message


def test_with_intrinsics_a_point_leaving_the_image_is_lost_and_named():
    """check_fov: translating the camera sideways until a point leaves the image ends in lost, naming it."""
    plant = IdealPlant(points(), pose([0, 0, 1.0]), 0.04, intrinsics=K, check_fov=True)
    assert plant.observe().status == "ok"
    for _ in range(100):
        plant.apply(np.array([1.0, 0, 0, 0, 0, 0]))  # 4 cm per period to the right
        obs = plant.observe()
        if obs.status != "ok":
            break
    assert obs.status == "lost" and "left the field of view" in obs.message and "(point)" in obs.message


def test_without_check_fov_a_point_outside_the_image_is_still_observed():
    """The field-of-view check is opt-in: by default only a point behind the camera is lost."""
    obs = IdealPlant(points(), pose([5.0, 0, 1.0]), 0.04, intrinsics=K).observe()
    assert obs.status == "ok"


def test_latency_delays_the_observation_by_k_frames():
    """With latency k, the features seen at step n are the exact ones of step n - k (the first repeated)."""
    cMo = pose([0.05, 0, 1.0])
    T = np.array([0.1, 0, 0, 0, 0, 0.2])
    exact, late = IdealPlant(points(), cMo, 0.04), IdealPlant(points(), cMo, 0.04, latency_frames=2)
    seen_exact, seen_late = [], []
    for _ in range(6):
        seen_exact.append(exact.observe().s)
        seen_late.append(late.observe().s)
        exact.apply(T)
        late.apply(T)
    np.testing.assert_allclose(seen_late[2:], seen_exact[:-2])
    np.testing.assert_allclose(seen_late[0], seen_exact[0])


def test_image_noise_has_the_asked_pixel_sigma_and_is_seeded():
    """Noise of sigma pixels is sigma/fx in normalized units, and the same seed gives the same noise."""
    cMo = pose([0, 0, 1.0])
    a = IdealPlant(points(), cMo, 0.04, intrinsics=K, noise_px=0.5, seed=3)
    b = IdealPlant(points(), cMo, 0.04, intrinsics=K, noise_px=0.5, seed=3)
    da = np.array([a.observe().s for _ in range(2000)]) - points().project(cMo)
    db = np.array([b.observe().s for _ in range(2000)]) - points().project(cMo)
    np.testing.assert_array_equal(da, db)
    assert np.std(da * K.fx) == pytest.approx(0.5, rel=0.05)


def test_noise_on_second_moments_is_that_of_a_radius_error_of_sigma():
    """A sphere's moments get 2 R sigma/f of noise (mu ~ R^2), its centre sigma/f, as measured over many draws."""
    from vservo_sim.features import Sphere

    fs, cMo = FeatureSet([Sphere([0, 0, 0], 0.1)]), pose([0, 0, 1.0])
    plant = IdealPlant(fs, cMo, 0.04, intrinsics=K, noise_px=1.0, seed=2)
    s_true = fs.project(cMo)
    S = np.array([plant.observe().s for _ in range(3000)])
    n = 1.0 / K.fx
    R = np.sqrt(s_true[2])
    np.testing.assert_allclose((S - s_true).std(axis=0), [n, n, 2 * R * n, 2 * R * n, 2 * R * n], rtol=0.1)


def test_noise_needs_intrinsics():
    """Pixel noise without a camera model is refused."""
    with pytest.raises(ValueError, match="intrinsics"):
        IdealPlant(points(), pose([0, 0, 1.0]), 0.04, noise_px=1.0)


def test_intrinsics_error_scales_normalized_positions():
    """A controller believing a focal length k times too long sees points at 1/k of their position, line
    angles unchanged."""
    cMo = pose([0.1, 0.05, 1.0], [0.1, 0, 0.2])
    fs = FeatureSet([Point([0.1, 0.1, 0]), Line([0, 0, 0], [0, 1, 0])])
    obs = IdealPlant(fs, cMo, 0.04, intrinsics=K, focal_scale=1.25).observe()
    exact = fs.project(cMo)
    np.testing.assert_allclose(obs.s[[0, 1, 2]], exact[[0, 1, 2]] / 1.25)
    assert obs.s[3] == exact[3]
    np.testing.assert_allclose(obs.s_true, exact)


def test_moving_target_follows_its_law():
    """A constant-velocity target: wMo(t) = exp(V t), and cMo = wMc^-1 wMo."""
    V = np.array([0.05, 0, 0, 0, 0, 0.1])
    law = target_motion_law(ConstantMotion(law="constant", velocity=list(V)))
    plant = IdealPlant(points(), pose([0, 0, 1.0]), 0.04, wMo_law=law)
    for _ in range(10):
        plant.apply(np.zeros(6))
    np.testing.assert_allclose(plant.wMo, exp_twist(V, 0.4), atol=1e-12)
    np.testing.assert_allclose(plant.observe().cMo_true, inverse(plant.wMc) @ plant.wMo, atol=1e-12)


def test_reset_restores_the_start():
    """reset() brings back the start pose and the noise sequence."""
    plant = IdealPlant(points(), pose([0, 0, 1.0]), 0.04, intrinsics=K, noise_px=1.0, seed=1)
    first = plant.observe().s
    plant.apply(np.ones(6) * 0.1)
    plant.reset()
    np.testing.assert_array_equal(plant.observe().s, first)
