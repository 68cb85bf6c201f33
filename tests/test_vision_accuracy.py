"""Extraction accuracy at 640x480: features measured in rendered images against the exact projection of
the same frame (vservo_sim.features), over a few seeded camera poses."""

import numpy as np
import pytest

from vision_support import ACCURACY_CASES, ACCURACY_OBJECTS, look_at, place_camera, scene
from vservo_sim.features import FeatureSet
from vservo_sim.geometry import inverse, pose
from vservo_sim.vision import FeatureTracker, extraction_error


@pytest.fixture(scope="module")
def world():
    model, data, cam = scene(ACCURACY_OBJECTS, 640, 480)
    yield model, data, cam
    cam.close()


def measure(world, name: str, n_poses: int = 3, seed: int = 2) -> dict:
    """Init the tracker from a perturbed exact s at a few poses, then track one frame after a small camera
    motion; return extraction_error over all frames."""
    model, data, cam = world
    feats, target = ACCURACY_CASES[name]
    fs = FeatureSet(feats)
    rng = np.random.default_rng(seed)
    measured, exact = [], []
    for _ in range(n_poses):
        if name == "segment":
            off = [rng.uniform(0.2, 0.4), rng.uniform(-0.5, -0.3), rng.uniform(0.05, 0.2)]
        else:
            off = [rng.uniform(-0.25, 0.25), rng.uniform(-0.45, -0.25), rng.uniform(0.35, 0.55)]
        aim = np.asarray(target) + rng.uniform(-0.04, 0.04, 3)
        wMc = look_at(np.asarray(target) + off, aim, up=(rng.uniform(-0.3, 0.3), 0.3, 1.0))
        tracker = FeatureTracker(fs, cam.intrinsics)
        for step in range(2):
            if step:
                wMc = wMc @ pose([0.002, -0.001, 0.003], [0.002, 0.001, 0.004])  # about 2 px
            place_camera(model, data, wMc)
            s = fs.project(inverse(wMc))
            if step == 0:
                guess = s + rng.normal(size=s.size) * (0.002 * np.abs(s) + 0.002)
                res = tracker.init(cam.rgb(data), guess)
            else:
                res = tracker.update(cam.rgb(data))
            assert res.ok, res.message
            measured.append(res.s)
            exact.append(s)
    m, e = np.array(measured), np.array(exact)
    if name == "sphere_reduced":  # (Xc, Yc, mu): the centre in pixels, mu relative
        centre = np.linalg.norm(cam.intrinsics.to_pixels(m[:, :2]) - cam.intrinsics.to_pixels(e[:, :2]), axis=1)
        mu = np.abs(m[:, 2] - e[:, 2]) / e[:, 2]
        return {k: {"median": float(np.median(v))} for k, v in (("centre_px", centre), ("mu_rel", mu))}
    return extraction_error(fs, m, e, cam.intrinsics)[fs.features[0].kind]


#: Median extraction errors allowed, per case and parameter: about twice the worst median measured over the
#: seeds 0-5 of :func:`measure` (the tests use seed 2), so that a regression to a few tenths of a pixel fails.
#: Measured (2-core CPU, llvmpipe, 640x480), seed 2 [worst of seeds 0-5]:
#: cylinder rho 0.039 px [0.039], theta 0.0006 deg [0.0011]; sphere centre 0.008 px [0.019], moments 0.0008
#: [0.0014]; reduced sphere centre 0.022 px [0.022], mu 0.0009 [0.0009]; disc centre 0.053 px [0.056], moments
#: 0.0010 [0.0017]; dots 0.087 px [0.129]; segment centre 1.02 px [1.06], length 0.72 px [1.30], alpha 0.004
#: deg [0.0064].
BOUNDS = {
    "cylinder": {"rho_px": 0.08, "theta_deg": 0.003},
    "sphere": {"centre_px": 0.04, "mu20_rel": 0.003, "mu11_rel": 0.003, "mu02_rel": 0.003},
    "sphere_reduced": {"centre_px": 0.05, "mu_rel": 0.002},
    "circle": {"centre_px": 0.12, "mu20_rel": 0.004, "mu11_rel": 0.004, "mu02_rel": 0.004},
    "point": {"XY_px": 0.2},
    # end points where either side of the edge first changes (vision/segments.py): over seeds 0-5 the medians
    # are centre 0.23-0.74 px, length 1.44-2.05 px (the box's end points sit on its corners), alpha <= 0.007 deg
    "segment": {"centre_px": 1.2, "length_px": 3.0, "alpha_deg": 0.013},
}


def assert_within_bounds(err: dict, name: str) -> None:
    over = {k: (err[k]["median"], b) for k, b in BOUNDS[name].items() if not err[k]["median"] <= b}
    assert not over, f"{name}: medians over their bounds (median, bound): {over}"


def test_cylinder_limbs_within_a_twelfth_of_a_pixel_and_3_thousandths_of_a_degree(world):
    """Both limbs of a rendered cylinder, in Eq. 21's order: median rho error <= 0.08 px, theta <= 0.003 deg."""
    assert_within_bounds(measure(world, "cylinder"), "cylinder")


def test_sphere_outline_centre_within_a_25th_of_a_pixel_and_moments_within_a_third_of_a_percent(world):
    """A rendered sphere's outline: centre median <= 0.04 px, each moment (Eq. 14) within 0.3 %."""
    assert_within_bounds(measure(world, "sphere"), "sphere")


def test_reduced_sphere_features_within_a_20th_of_a_pixel_and_a_fifth_of_a_percent(world):
    """(Xc, Yc, mu = (mu20 + mu02)/2) of a sphere, measured as its outline then reduced: centre <= 0.05 px,
    mu within 0.2 % (medians)."""
    assert_within_bounds(measure(world, "sphere_reduced"), "sphere_reduced")


def test_disc_ellipse_centre_within_an_eighth_of_a_pixel_and_moments_within_0_4_percent(world):
    """A tilted rendered disc: ellipse centre median <= 0.12 px, each moment within 0.4 % (Circle's s)."""
    assert_within_bounds(measure(world, "circle"), "circle")


def test_four_dots_within_a_fifth_of_a_pixel(world):
    """Four dots on the floor: blob centroids within 0.2 px (median) of their projected centres, in order."""
    assert_within_bounds(measure(world, "point"), "point")


def test_box_corner_edge_as_a_segment(world):
    """A vertical box edge: direction within 0.013 deg, centre within 1.2 px, length within 3 px (medians): the
    end points are only as sharp as the corners, where the adjacent faces' edges pull them (1.5-2 px)."""
    assert_within_bounds(measure(world, "segment"), "segment")
