"""Extraction accuracy at 640x480: features measured in rendered images against the exact projection of
the same frame (vservo_sim.features), over a few seeded camera poses."""

import numpy as np
import pytest
from test_vision_support import inverse, look_at, place_camera, scene

from vservo_sim.features import FeatureSet, Point
from vservo_sim.features.circle import Circle
from vservo_sim.features.cylinder import Cylinder
from vservo_sim.features.segment import Segment
from vservo_sim.features.sphere import Sphere
from vservo_sim.geometry import pose
from vservo_sim.vision import FeatureTracker, extraction_error

DOTS = [(-1.25, -0.05), (-1.15, -0.05), (-1.15, 0.05), (-1.25, 0.05)]
OBJECTS = (
    '<geom type="cylinder" size="0.03 3" pos="0 1.5 0.1" euler="0 90 0" rgba="0.15 0.2 0.5 1"/>'
    '<geom type="sphere" size="0.05" pos="0 0 0.1" rgba="0.15 0.2 0.5 1"/>'
    '<geom type="cylinder" size="0.06 0.001" pos="1.2 0 -0.0208" rgba="0.1 0.1 0.1 1"/>'
    + "".join(f'<geom type="cylinder" size="0.008 0.001" pos="{x} {y} -0.0208" rgba="0.1 0.1 0.1 1"/>' for x, y in DOTS)
    + '<light directional="true" dir="-1 0.4 -0.3" diffuse="0.6 0.6 0.6" castshadow="false"/>'
    '<geom type="box" size="0.05 0.05 0.1" pos="0 -1.5 0.1" rgba="0.7 0.7 0.7 1"/>'
)
#: name -> (features, the point the camera looks at, camera offset ranges)
CASES = {
    "cylinder": ([Cylinder([0, 1.5, 0.1], [1, 0, 0], 0.03)], [0, 1.5, 0.1]),
    "sphere": ([Sphere([0, 0, 0.1], 0.05)], [0, 0, 0.1]),
    "sphere_reduced": ([Sphere([0, 0, 0.1], 0.05, reduced=True)], [0, 0, 0.1]),
    "circle": ([Circle([1.2, 0, -0.0198], [0, 0, 1], 0.06)], [1.2, 0, -0.02]),
    "point": ([Point([x, y, -0.0198]) for x, y in DOTS], [-1.2, 0, -0.02]),
    "segment": ([Segment([0.05, -1.55, 0.0], [0.05, -1.55, 0.2])], [0.05, -1.55, 0.1]),
}


@pytest.fixture(scope="module")
def world():
    model, data, cam = scene(OBJECTS, 640, 480)
    yield model, data, cam
    cam.close()


def measure(world, name: str, n_poses: int = 3, seed: int = 2, search: str = "moving_edges") -> dict:
    """Init the tracker from a perturbed exact s at a few poses, then track one frame after a small camera
    motion (with the given edge search); return extraction_error over all frames."""
    model, data, cam = world
    feats, target = CASES[name]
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
        tracker = FeatureTracker(fs, cam.intrinsics, search=search)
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
    return extraction_error(fs, np.array(measured), np.array(exact), cam.intrinsics)[
        "point" if name == "point" else name
    ]


def test_cylinder_limbs_within_a_third_of_a_pixel_and_a_tenth_of_a_degree(world):
    """Both limbs of a rendered cylinder: median rho error <= 0.3 px, theta <= 0.1 deg, in Eq. 21's order."""
    err = measure(world, "cylinder")
    assert err["rho_px"]["median"] <= 0.3 and err["theta_deg"]["median"] <= 0.1, err


def test_sphere_outline_centre_within_a_third_of_a_pixel_and_moments_within_2_percent(world):
    """A rendered sphere's outline: centre median <= 0.3 px, each moment (Eq. 14) within 2 %."""
    err = measure(world, "sphere")
    assert err["centre_px"]["median"] <= 0.3, err
    assert max(err[k]["median"] for k in ("mu20_rel", "mu11_rel", "mu02_rel")) <= 0.02, err


def test_reduced_sphere_features_within_a_third_of_a_pixel_and_2_percent(world):
    """(Xc, Yc, mu = (mu20 + mu02)/2) of a sphere: centre <= 0.3 px, mu within 2 % (medians)."""
    err = measure(world, "sphere_reduced")
    assert err["centre_px"]["median"] <= 0.3 and err["mu_rel"]["median"] <= 0.02, err


def test_disc_ellipse_centre_within_a_third_of_a_pixel_and_moments_within_2_percent(world):
    """A tilted rendered disc: ellipse centre median <= 0.3 px, each moment within 2 % (Circle's s)."""
    err = measure(world, "circle")
    assert err["centre_px"]["median"] <= 0.3, err
    assert max(err[k]["median"] for k in ("mu20_rel", "mu11_rel", "mu02_rel")) <= 0.02, err


def test_four_dots_within_a_third_of_a_pixel(world):
    """Four dots on the floor: blob centroids within 0.3 px (median) of their projected centres, in order."""
    err = measure(world, "point")
    assert err["XY_px"]["median"] <= 0.3, err


def test_box_corner_edge_as_a_segment(world):
    """A vertical box edge: direction within 0.1 deg; centre and length within 2 px (medians): the end
    points are only as sharp as the corners, where the adjacent faces' edges pull them (about 1-2 px)."""
    err = measure(world, "segment")
    assert err["alpha_deg"]["median"] <= 0.1, err
    assert err["centre_px"]["median"] <= 2.0 and err["length_px"]["median"] <= 2.0, err


@pytest.mark.parametrize("name", ["cylinder", "sphere"])
def test_whole_image_search_kept_for_comparison_is_as_accurate(world, name):
    """update() with search="whole_image" (Canny on the whole frame) meets the same targets as the
    default moving edges: rho 0.3 px and theta 0.1 deg, or centre 0.3 px and moments 2 % (medians)."""
    err = measure(world, name, search="whole_image")
    if name == "cylinder":
        assert err["rho_px"]["median"] <= 0.3 and err["theta_deg"]["median"] <= 0.1, err
    else:
        assert err["centre_px"]["median"] <= 0.3, err
        assert max(err[k]["median"] for k in ("mu20_rel", "mu11_rel", "mu02_rel")) <= 0.02, err
