"""Field-of-view check of the ideal camera (vservo_sim.pinhole.visibility)."""

import numpy as np

from vservo_sim.features import Cylinder, FeatureSet, Point, Segment, Sphere
from vservo_sim.geometry import pose
from vservo_sim.pinhole.intrinsics import Intrinsics
from vservo_sim.pinhole.visibility import out_of_view

K = Intrinsics.from_fovy(60.0, 640, 480)


def _check(feature, cMo):
    fs = FeatureSet([feature])
    return out_of_view(fs, fs.project(cMo), K)


def test_features_in_front_of_the_camera_are_in_view():
    """A point, a segment, a cylinder and a sphere near the optical axis 1 m away are all in view."""
    cMo = pose([0.0, 0.0, 1.0])
    for f in (Point([0.05, 0, 0]), Segment([-0.1, 0, 0], [0.1, 0, 0]), Cylinder([0, 0, 0], [0, 1, 0], 0.1),
              Sphere([0, 0, 0], 0.1, reduced=True)):
        assert _check(f, cMo) is None, f.describe()


def test_a_point_far_to_the_side_is_out_of_view_and_named():
    """A point at 60 degrees off the axis (fovy 60) is reported, naming the feature."""
    msg = _check(Point([np.tan(np.radians(60)), 0, 0]), pose([0.0, 0.0, 1.0]))
    assert msg is not None and "feature 0 (point)" in msg


def test_a_line_that_misses_the_image_is_out_of_view():
    """A cylinder beside the field of view: its limb lines miss the image."""
    assert "misses the image" in _check(Cylinder([3.0, 0, 0], [0, 1, 0], 0.1), pose([0.0, 0.0, 1.0]))


def test_a_segment_with_one_end_outside_is_out_of_view():
    """Both end points of a segment must be in the image."""
    assert "end of the segment" in _check(Segment([0, 0, 0], [3.0, 0, 0]), pose([0.0, 0.0, 1.0]))


def test_the_fast_line_test_agrees_with_clipping_the_line_to_the_image():
    """FieldOfView.line_crosses gives the same answer as draw.clip_line_to_image on random lines."""
    from vservo_sim.pinhole.draw import clip_line_to_image
    from vservo_sim.pinhole.visibility import FieldOfView

    fov, rng = FieldOfView(K), np.random.default_rng(0)
    for _ in range(500):
        rho, theta = rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi)
        assert fov.line_crosses(rho, theta) == (clip_line_to_image(rho, theta, K) is not None)
