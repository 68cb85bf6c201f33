"""Tracking over frames at 320x240: continuity of line orientation, loss reported with the frame index
(leaving the image, occlusion), and the tracker's input checks."""

import numpy as np
import pytest

from vision_support import TRACKING_OBJECTS, look_at, place_camera, scene
from vservo_sim.features import Feature, FeatureSet, Line, Point
from vservo_sim.features.cylinder import Cylinder
from vservo_sim.features.sphere import Sphere
from vservo_sim.geometry import inverse, pose
from vservo_sim.vision import FeatureTracker, UnknownFeatureKind, extraction_error
from vservo_sim.vision.ellipses import ellipse_to_pixels

W, H = 320, 240
SPHERE = Sphere([0, 0, 0.1], 0.05)


@pytest.fixture(scope="module")
def world():
    model, data, cam = scene(TRACKING_OBJECTS, W, H)
    yield model, data, cam
    cam.close()


def outline_inside(s, K) -> bool:
    """The tracker's own in-image criterion for an ellipse: its bounding box 1 px inside the image."""
    c, mu = ellipse_to_pixels(s, K)
    ext = np.sqrt(np.diag(mu))
    return bool((c - ext >= 1.0).all() and c[0] + ext[0] <= K.width - 2.0 and c[1] + ext[1] <= K.height - 2.0)


def test_sphere_leaving_the_image_is_lost_at_the_frame_it_reaches_the_border(world):
    """A sphere drifting out of view is tracked while inside, then 'lost' with that frame's index."""
    model, data, cam = world
    fs, K = FeatureSet([SPHERE]), cam.intrinsics
    wMc0 = look_at([0.0, -0.3, 0.5], [0.0, 0.0, 0.1])
    tracker = FeatureTracker(fs, K)
    first_out = None
    for k in range(60):
        wMc = wMc0 @ pose([0.006 * k, 0.0, 0.0])  # camera slides right: the sphere moves left in the image
        place_camera(model, data, wMc)
        s = fs.project(inverse(wMc))
        res = tracker.init(cam.rgb(data), s) if k == 0 else tracker.update(cam.rgb(data))
        if outline_inside(s, K):
            assert res.ok, res.message
            assert np.linalg.norm(K.to_pixels(res.s[:2]) - K.to_pixels(s[:2])) < 0.5
        elif first_out is None:
            first_out = k
            assert not res.ok and res.s is None
            assert res.lost[0].index == 0 and f"frame {k}:" in res.message and "leaves the image" in res.message
            break
    assert first_out is not None


def test_occluded_sphere_is_lost_at_the_frame_the_occluder_covers_it(world):
    """An occluder sliding in front of the sphere makes it 'lost' once it covers too much of its outline."""
    model, data, cam = world
    fs, K = FeatureSet([SPHERE]), cam.intrinsics
    wMc = look_at([0.0, -0.3, 0.5], [0.0, 0.0, 0.1])
    place_camera(model, data, wMc)
    s = fs.project(inverse(wMc))
    tracker = FeatureTracker(fs, K)
    assert tracker.init(cam.rgb(data), s).ok
    centre = wMc[:3, :3] @ [0.0, 0.0, 0.28] + wMc[:3, 3]  # a point between the camera and the sphere
    lost_at = None
    occ = int(model.body("occluder").mocapid[0])
    for k in range(1, 40):
        data.mocap_pos[occ] = centre + wMc[:3, :3] @ [0.2 - 0.01 * k, 0.0, 0.0]
        place_camera(model, data, wMc)
        res = tracker.update(cam.rgb(data))
        if not res.ok:
            lost_at = k
            assert f"frame {k}:" in res.message and "sphere" in res.message
            break
        # until then (partly covered included) the fit is of what remains: centre < 0.5 px, moments < 5 %
        assert np.linalg.norm(K.to_pixels(res.s[:2]) - K.to_pixels(s[:2])) < 0.5
        np.testing.assert_allclose(res.s[2:], s[2:], atol=0.05 * s[2])
    data.mocap_pos[occ] = [0, 0, -5]
    assert lost_at is not None and lost_at < 25


def test_cylinder_limbs_keep_their_order_and_continuous_theta_through_pi(world):
    """Rolling the camera about its axis carries theta across +-pi: the measured theta stays continuous
    (no 2 pi jump) and each limb stays the limb of Eq. 21 (equal to the exact one modulo the wrap)."""
    model, data, cam = world
    cyl = Cylinder([0, 1.5, 0.1], [1, 0, 0], 0.03)
    fs, K = FeatureSet([cyl]), cam.intrinsics
    base = look_at([0.05, 1.05, 0.5], [0.0, 1.5, 0.1])
    tracker = FeatureTracker(fs, K)
    prev = None
    thetas = []
    for k in range(40):
        wMc = base @ pose([0, 0, 0], [0, 0, np.deg2rad(5.0 * k)])
        place_camera(model, data, wMc)
        s = fs.project(inverse(wMc))
        res = tracker.init(cam.rgb(data), s) if k == 0 else tracker.update(cam.rgb(data))
        assert res.ok, res.message
        if prev is not None:
            assert np.all(np.abs(np.angle(np.exp(1j * (res.s[[1, 3]] - prev[[1, 3]])))) < np.deg2rad(8))
        err = extraction_error(fs, res.s, s, K)["cylinder"]
        assert err["rho_px"]["max"] < 0.5 and err["theta_deg"]["max"] < 0.2, err
        prev = res.s
        thetas.append(res.s[1])
    assert np.ptp(np.unwrap(thetas)) > np.pi  # the roll did carry theta1 through the wrap


def test_point_leaving_the_image_is_lost(world):
    """A dot that slides out of view is reported lost, naming the point and the frame."""
    model, data, cam = world
    fs, K = FeatureSet([Point([1.2, 0.0, -0.0198])]), cam.intrinsics
    wMc0 = look_at([1.2, -0.2, 0.4], [1.2, 0.0, -0.02])
    tracker = FeatureTracker(fs, K)
    for k in range(80):
        wMc = wMc0 @ pose([0.004 * k, 0.0, 0.0])
        place_camera(model, data, wMc)
        s = fs.project(inverse(wMc))
        res = tracker.init(cam.rgb(data), s) if k == 0 else tracker.update(cam.rgb(data))
        if not res.ok:
            assert f"frame {k}:" in res.message and "point" in res.message
            assert K.to_pixels(s)[0] < 8.0  # lost only when the dot reaches the left border
            return
        assert np.linalg.norm(K.to_pixels(res.s) - K.to_pixels(s)) < 0.5
    pytest.fail("the point never left the image")


class _Torus(Feature):
    """A feature type that the vision side has no extractor for."""

    labels = ("X", "Y")
    angles = (False, False)
    dims = (1, 1)

    def project(self, cMo):
        return np.zeros(2)

    def terms(self, cMo):
        return {}

    def interaction_from(self, s, **terms):
        return np.zeros((2, 6))

    def shift_principal_point(self, s, dX, dY):
        return np.array(s, dtype=float)

    def image_shapes(self, s):
        return []

    def solids(self):
        return []


def test_a_feature_type_without_an_extractor_is_rejected_naming_the_known_ones():
    """A feature whose measured class has no extractor raises UnknownFeatureKind naming the known classes;
    a non-Feature is rejected too."""
    with pytest.raises(UnknownFeatureKind, match="no extractor for _Torus"):
        FeatureTracker([_Torus()], None)
    with pytest.raises(UnknownFeatureKind, match="not a Feature"):
        FeatureTracker(["point"], None)


def test_update_before_init_is_rejected(world):
    """update() before init() raises a clear error."""
    tracker = FeatureTracker([Point([0, 0, 0])], world[2].intrinsics)
    with pytest.raises(RuntimeError, match="before init"):
        tracker.update(np.zeros((H, W, 3), np.uint8))


def test_guess_of_the_wrong_size_is_rejected(world):
    """init() with a guess that does not match the kinds raises ValueError naming the expected size."""
    tracker = FeatureTracker([Cylinder([0, 0, 0], [0, 1, 0], 0.1), Point([0, 0, 0])], world[2].intrinsics)
    with pytest.raises(ValueError, match="expected 6"):
        tracker.init(np.zeros((H, W, 3), np.uint8), np.zeros(5))


def test_extraction_error_of_a_line_shifted_by_one_pixel_is_one_pixel(world):
    """extraction_error reports a line's rho error as its normal shift in pixels, theta in degrees."""
    K = world[2].intrinsics
    s = np.array([0.1, 0.7])
    shifted = s + [1.0 / K.fx, np.deg2rad(0.05)]
    err = extraction_error([Line([0, 0, 1], [0, 1, 0])], shifted, s, K)["line"]
    np.testing.assert_allclose([err["rho_px"]["median"], err["theta_deg"]["max"]], [1.0, 0.05], rtol=1e-9)


def test_both_limbs_guessed_on_one_edge_are_lost_not_measured_twice(world):
    """A cylinder guess whose two limbs lie on the same edge is a loss ("both limbs snapped to the same
    edge"), not one edge reported as both limbs; the same guess in the right places is tracked."""
    model, data, cam = world
    fs, K = FeatureSet([Cylinder([0, 1.5, 0.1], [1, 0, 0], 0.03)]), cam.intrinsics
    wMc = look_at([0.05, 1.05, 0.5], [0.0, 1.5, 0.1])
    place_camera(model, data, wMc)
    s = fs.project(inverse(wMc))
    assert FeatureTracker(fs, K).init(cam.rgb(data), s).ok
    res = FeatureTracker(fs, K).init(cam.rgb(data), np.r_[s[:2], s[:2]])
    assert not res.ok and "same edge" in res.message, res.message
