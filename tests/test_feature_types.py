"""What a feature type is, said once, in its class: every layer outside ``features/`` reads a type's needs from
its class (sizes, angles, powers of length, image shapes, the feature the image measures), so a selection of
components works wherever its base does."""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.features import (
    Circle,
    Cylinder,
    DegenerateGeometryError,
    Feature,
    FeatureSet,
    Line,
    Point,
    Segment,
    SelectedFeature,
    Sphere,
    point_interaction,
)
from vservo_sim.features.pose import PoseFeature
from vservo_sim.features.shapes import ImagePoint, SolidPoint
from vservo_sim.features.twohalf_d import TwoHalfD
from vservo_sim.geometry import pose
from vservo_sim.pinhole.draw import draw_feature, draw_target
from vservo_sim.pinhole.intrinsics import Intrinsics
from vservo_sim.pinhole.visibility import out_of_view
from vservo_sim.sim.ideal import IdealPlant
from vservo_sim.vision import FeatureTracker, extractor_for, extractors

K = Intrinsics.from_fovy(60.0, 640, 480)
CMO = pose([0.02, -0.01, 1.0], [0.05, -0.03, 0.1])
TYPES = [
    Point([0.05, 0.02, 0.0]),
    Line([0.0, 0.0, 0.0], [1.0, 0.2, 0.1]),
    Segment([-0.1, 0.0, 0.0], [0.1, 0.05, 0.0]),
    Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.05),
    Circle([0.0, 0.0, 0.0], [0.1, 0.0, 1.0], 0.08),
    Sphere([0.0, 0.0, 0.0], 0.05),
    Sphere([0.0, 0.0, 0.0], 0.05, reduced=True),
    PoseFeature([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]),
    TwoHalfD([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]),
]
for _f in TYPES[-2:]:  # relative to a desired pose (PBVS, 2½-D)
    _f.at_desired_pose(pose([0.0, 0.0, 1.0], [0.0, 0.0, 0.0]))


@pytest.mark.parametrize("f", TYPES, ids=lambda f: f.describe())
def test_a_type_declares_one_angle_flag_and_one_power_of_length_per_component(f):
    """labels, angles and dims have one entry per component; the angles are components of power 0, and so are
    all of them but a ratio's log (2½-D's log Z/Z*)."""
    assert len(f.labels) == len(f.angles) == len(f.dims) == f.project(CMO).size
    assert all(d == 0 for d, a in zip(f.dims, f.angles) if a)
    assert [d == 0 for d in f.dims] == [a or label == "logZ" for a, label in zip(f.angles, f.labels)]


@pytest.mark.parametrize("f", TYPES, ids=lambda f: f.describe())
def test_every_type_has_an_extractor_found_by_its_class_and_measures_itself_back(f):
    """The vision side finds each type's extractor by the class of the feature the image measures, and the
    measured values give the feature's own: from_measured(to_measured(s)) = s."""
    assert type(f.measured()) in extractors() and extractor_for(f) is extractors()[type(f.measured())]
    s = f.project(CMO)
    np.testing.assert_allclose(f.from_measured(f.to_measured(s)), s, rtol=1e-12)
    np.testing.assert_allclose(f.from_measured(f.measured().project(CMO)), s, rtol=1e-12)


def test_a_selection_is_measured_as_its_base_and_keeps_its_components():
    """A selection's measured feature is its base's; it picks its components from the base's values and sets
    them back into a prior, since its components alone do not give the base."""
    cyl = Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.05)
    sel = SelectedFeature(cyl, ["rho2", "rho1"])
    full = cyl.project(CMO)
    assert sel.measured() is cyl and sel.dims == (1, 1) and sel.angles == (False, False)
    np.testing.assert_array_equal(sel.from_measured(full), full[[2, 0]])
    np.testing.assert_array_equal(sel.to_measured(np.array([0.3, 0.1]), full), [0.1, full[1], 0.3, full[3]])
    with pytest.raises(DegenerateGeometryError, match="start the tracker from a pose"):
        sel.to_measured(np.array([0.3, 0.1]))


def test_a_selection_of_a_reduced_sphere_is_measured_as_the_full_sphere():
    """Selections compose: (mu) of a reduced sphere is measured as the sphere's five moments."""
    red = Sphere([0.0, 0.0, 0.0], 0.05, reduced=True)
    sel = SelectedFeature(red, ["mu"])
    assert type(sel.measured()) is Sphere and not sel.measured().reduced
    np.testing.assert_allclose(sel.from_measured(sel.measured().project(CMO)), red.project(CMO)[[2]], rtol=1e-12)


def test_the_tracker_sizes_a_selection_as_itself_and_tracks_its_base():
    """FeatureTracker stacks a selection by its own size and measures its base (a selection sized as its whole
    base once crashed the tracker)."""
    seg = Segment([-0.1, 0.0, 0.0], [0.1, 0.05, 0.0])
    tracker = FeatureTracker([SelectedFeature(seg, ["l"]), Point([0.0, 0.0, 0.0])], K)
    assert tracker.size == 3 and tracker.measured[0] is seg
    with pytest.raises(DegenerateGeometryError, match="start the tracker from a pose"):
        tracker.init(np.zeros((K.height, K.width, 3), np.uint8), np.zeros(3))


def test_a_selection_is_in_view_when_its_base_is():
    """With the pose, a segment kept for its length alone is out of view when one of its ends is; from its
    values alone (the length) nothing can be said."""
    seg = SelectedFeature(Segment([0.0, 0.0, 0.0], [3.0, 0.0, 0.0]), ["l"])
    fs = FeatureSet([seg])
    cMo = pose([0.0, 0.0, 1.0])
    assert "an end of the segment is outside the image" in out_of_view(fs, fs.project(cMo), K, cMo)
    assert out_of_view(fs, fs.project(cMo), K) is None


def test_a_selection_draws_the_shapes_its_components_determine():
    """One limb of a cylinder draws one line; the centre of a circle draws a point; a length alone, nothing."""
    cyl = Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.05)
    one_limb = SelectedFeature(cyl, ["rho1", "theta1"])
    d = draw_feature(one_limb, one_limb.project(CMO), K)
    assert len(d.strips) == 1 and not d.points
    circle = SelectedFeature(Circle([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.08), ["Xc", "Yc"])
    d = draw_feature(circle, circle.project(CMO), K)
    np.testing.assert_allclose(d.points, [K.to_pixels(circle.project(CMO))])
    assert not d.strips
    length = SelectedFeature(Segment([-0.1, 0.0, 0.0], [0.1, 0.0, 0.0]), ["l"])
    d = draw_feature(length, length.project(CMO), K)
    assert d.strips == [] and d.points == []


def test_a_selection_target_is_drawn_in_3d_as_its_base():
    """The 3D view draws a selection's primitive: a segment kept for its length is still its two ends joined."""
    seg = Segment([-0.1, 0.0, 0.0], [0.1, 0.05, 0.0])
    (strip,) = draw_target(SelectedFeature(seg, ["l"]), np.eye(4)).strips
    np.testing.assert_allclose(strip, [seg.p1, seg.p2])


def test_the_ideal_plants_focal_error_scales_each_component_by_its_power_of_length():
    """With focal_scale k, a position scales by 1/k, a second moment by 1/k^2 and an angle not at all, for a
    selection as for a whole feature."""
    feats = [
        SelectedFeature(Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.05), ["theta1", "rho1"]),
        SelectedFeature(Circle([0.0, 0.0, 0.0], [0.1, 0.0, 1.0], 0.08), ["mu11", "Xc"]),
    ]
    fs = FeatureSet(feats)
    plant = IdealPlant(fs, CMO, 0.04, intrinsics=K, focal_scale=2.0)
    s_true = fs.project(CMO)
    np.testing.assert_allclose(plant.observe().s, s_true * [1.0, 0.5, 0.25, 0.5], rtol=1e-12)


def test_pixel_noise_on_a_second_moment_is_twice_the_radius_times_sigma():
    """mu ~ R^2 takes 2 R sigma (a radius error of sigma), positions and angles sigma: the class's noise_sigma."""
    sphere = Sphere([0.0, 0.0, 0.0], 0.05, reduced=True)
    s = sphere.project(CMO)
    np.testing.assert_allclose(sphere.noise_sigma(s, 1e-3), [1e-3, 1e-3, 2.0 * np.sqrt(s[2]) * 1e-3])


class _Dot(Feature):
    """A new feature type written as a user would add one: a dot ``(X, Y)`` (Eqs. 4-5), not derived from Point."""

    kind = "dot"
    labels = ("X", "Y")
    angles = (False, False)
    dims = (1, 1)

    def __init__(self, xyz) -> None:
        self.xyz = np.asarray(xyz, dtype=float)

    def project(self, cMo):
        x, y, z = cMo[:3, :3] @ self.xyz + cMo[:3, 3]
        return np.array([x / z, y / z])

    def terms(self, cMo):
        return {"z": float((cMo[:3, :3] @ self.xyz + cMo[:3, 3])[2])}

    def interaction_from(self, s, *, z):
        return point_interaction(float(s[0]), float(s[1]), z)

    def shift_principal_point(self, s, dX, dY):
        return np.array([s[0] - dX, s[1] - dY])

    def image_shapes(self, s):
        return [ImagePoint(float(s[0]), float(s[1]))]

    def solids(self):
        return [SolidPoint(tuple(self.xyz))]


def test_a_new_type_needs_only_its_class_and_its_extractor(monkeypatch):
    """With its class and its entry in the extractor table, a new type is tracked in a rendered image, drawn in 2D and
    3D, checked in view and perturbed by the ideal camera's noise, selections included: no other edit."""
    from vision_support import TRACKING_OBJECTS, look_at, place_camera, scene
    from vservo_sim.geometry import inverse
    from vservo_sim.vision.extractors import PointExtractor

    monkeypatch.setitem(extractors(), _Dot, PointExtractor())
    dot = _Dot([1.2, 0.0, -0.0198])  # the dark dot of the tracking scene
    model, data, cam = scene(TRACKING_OBJECTS, 320, 240)
    try:
        wMc = look_at([1.2, -0.2, 0.4], [1.2, 0.0, -0.02])
        place_camera(model, data, wMc)
        cMo = inverse(wMc)
        for f in (dot, SelectedFeature(dot, ["Y"])):
            res = FeatureTracker([f], cam.intrinsics).init(cam.rgb(data), cMo=cMo)
            assert res.ok, res.message
            px = cam.intrinsics.to_pixels
            np.testing.assert_allclose(px(res.s_measured), px(dot.project(cMo)), atol=0.5)
            np.testing.assert_array_equal(res.s, f.from_measured(res.s_measured))
    finally:
        cam.close()
    near = _Dot([0.05, 0.02, 0.0])  # near the optical axis of CMO
    s = near.project(CMO)
    assert len(draw_feature(near, s, K).points) == 1 and len(draw_target(near, np.eye(4)).points) == 1
    fs = FeatureSet([near])
    assert out_of_view(fs, s, K) is None and out_of_view(fs, s + [5.0, 0.0], K) is not None
    noisy = IdealPlant(fs, CMO, 0.04, intrinsics=K, noise_px=1.0, seed=3).observe().s
    assert 0.0 < np.abs(noisy - s).max() < 5.0 / K.fx


class _LineLabelledDot(_Dot):
    """A dot whose component labels are a line's, ``(rho, theta)``: only its class says it is a point."""

    labels = ("rho", "theta")


def test_the_recording_draws_a_feature_from_its_class_not_from_its_labels():
    """The recorder draws a feature's image shapes: a dot labelled like a line is one point, no line."""
    from vservo_sim.record.writer import _Writer

    fs = FeatureSet([_LineLabelledDot([0.05, 0.02, 0.0]), Line([0.0, 0.0, 0.0], [1.0, 0.2, 0.1])])
    d = _Writer(None, fs, K, 90)._draw(fs.project(CMO), K)
    assert len(d.points) == 1 and len(d.strips) == 1
    np.testing.assert_allclose(d.points[0], K.to_pixels(fs.project(CMO)[:2]))
