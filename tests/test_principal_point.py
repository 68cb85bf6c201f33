"""An intrinsics error, per feature class: what each class says a believed principal point and focal length do
to its values (``shift_principal_point``, ``dims``) against re-reading its image through those intrinsics
(true pixels, normalized with the believed camera), and the plants that apply it."""

import numpy as np
import pytest

from helpers import random_pose
from vservo_sim.features import (
    Circle,
    Cylinder,
    DegenerateGeometryError,
    FeatureSet,
    Line,
    Point,
    Segment,
    SelectedFeature,
    Sphere,
)
from vservo_sim.features.shapes import ImageConic, ImageLine, ImagePoint, ImageSegment
from vservo_sim.pinhole.calibration import CameraBelief
from vservo_sim.pinhole.intrinsics import Intrinsics
from vservo_sim.sim.ideal import IdealPlant
from vservo_sim.sim.vision_plant import VisionPlant

K = Intrinsics.from_fovy(45.0, 640, 480)
FEATURES = {
    "point": Point([0.05, -0.03, 0.02]),
    "segment": Segment([-0.1, 0.02, 0.0], [0.12, -0.05, 0.03]),
    "line": Line([0.02, 0.0, 0.0], [0.3, 1.0, 0.1]),
    "cylinder": Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.1),
    "circle": Circle([0.0, 0.0, 0.0], [0.1, 0.2, 1.0], 0.08),
    "sphere": Sphere([0.0, 0.0, 0.0], 0.1),
    "sphere_reduced": Sphere([0.0, 0.0, 0.0], 0.1, reduced=True),
}
BELIEFS = {"principal point": CameraBelief(1.0, (5.0, -3.0)), "both": CameraBelief(1.1, (-4.0, 6.0))}


def reread(XY: np.ndarray, believed: Intrinsics) -> np.ndarray:
    """Normalized coordinates through the true camera's pixels, read back with the believed intrinsics."""
    return believed.to_normalized(K.to_pixels(np.asarray(XY, dtype=float)))


def shape_params(shape, believed: Intrinsics | None = None) -> np.ndarray:
    """A shape's parameters, or (with ``believed``) those of the shape re-read point by point through it."""
    if believed is None:
        return np.array([getattr(shape, f) for f in shape.__dataclass_fields__], dtype=float)
    if isinstance(shape, ImagePoint):
        return reread([shape.X, shape.Y], believed)
    if isinstance(shape, ImageSegment):
        return np.concatenate([reread([shape.X1, shape.Y1], believed), reread([shape.X2, shape.Y2], believed)])
    if isinstance(shape, ImageLine):
        n = np.array([np.cos(shape.theta), np.sin(shape.theta)])
        foot, d = shape.rho * n, np.array([-n[1], n[0]])
        p1, p2 = (np.append(reread(foot + t * d, believed), 1.0) for t in (-0.3, 0.4))
        a, b, c = np.cross(p1, p2)
        k = np.hypot(a, b) * np.sign(a * n[0] + b * n[1])  # the same orientation: the map does not rotate
        return np.array([-c / k, np.arctan2(b / k, a / k)])
    if isinstance(shape, ImageConic):
        t = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
        mu = np.array([[shape.mu20, shape.mu11], [shape.mu11, shape.mu02]])
        pts = np.array([shape.Xc, shape.Yc]) + (np.linalg.cholesky(mu) @ np.stack([np.cos(t), np.sin(t)])).T
        q = reread(pts, believed)
        c = np.cov(q.T, bias=True)  # uniform samples of an affine image of the unit circle: cov = mu / 2
        return np.array([*q.mean(axis=0), 2 * c[0, 0], 2 * c[0, 1], 2 * c[1, 1]])
    raise TypeError(shape)


@pytest.mark.parametrize("belief", BELIEFS.values(), ids=list(BELIEFS))
@pytest.mark.parametrize("name", FEATURES)
def test_each_class_reads_its_image_as_the_believed_intrinsics_do(name, belief):
    """CameraBelief.perceive (the class's shift_principal_point, then k^-dims) gives the image shapes that
    re-reading the true image through the believed intrinsics gives, at seeded random poses."""
    f = FEATURES[name]
    Kb = belief.believed(K)
    rng = np.random.default_rng(4)
    for _ in range(5):
        cMo = random_pose(rng, depth=(0.8, 1.6), lateral=0.2)
        s = f.project(cMo)
        got = [shape_params(sh) for sh in f.image_shapes(belief.perceive(f, s, K))]
        want = [shape_params(sh, Kb) for sh in f.image_shapes(s)]
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g, w, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(belief.true_of(f, belief.perceive(f, s, K), K), s, rtol=1e-12, atol=1e-14)


def test_a_line_moves_by_the_principal_point_along_its_normal():
    """rho changes by -(du cos theta + dv sin theta)/f; theta, a segment's length and angle, moments do not."""
    line = FEATURES["line"]
    s = line.project(random_pose(np.random.default_rng(1)))
    dX, dY = 5.0 / K.fx, -3.0 / K.fy
    np.testing.assert_allclose(
        line.shift_principal_point(s, dX, dY), [s[0] - (dX * np.cos(s[1]) + dY * np.sin(s[1])), s[1]]
    )
    seg = FEATURES["segment"].project(random_pose(np.random.default_rng(1)))
    np.testing.assert_array_equal(FEATURES["segment"].shift_principal_point(seg, dX, dY)[2:], seg[2:])
    ell = FEATURES["circle"].project(random_pose(np.random.default_rng(1)))
    np.testing.assert_array_equal(FEATURES["circle"].shift_principal_point(ell, dX, dY)[2:], ell[2:])


def test_a_selection_shifts_as_its_base_where_its_components_say_how():
    """A segment's length and a line's theta do not move; a line's rho alone cannot be shifted (it needs
    theta): the selection says so instead of guessing."""
    s_len = SelectedFeature(Segment([0.0, 0.0, 0.0], [0.2, 0.0, 0.0]), ["l"])
    np.testing.assert_array_equal(s_len.shift_principal_point(np.array([0.2]), 0.01, 0.02), [0.2])
    rho = SelectedFeature(FEATURES["line"], ["rho"])
    with pytest.raises(DegenerateGeometryError, match="needs the others"):
        rho.shift_principal_point(np.array([0.1]), 0.01, 0.0)


def test_the_ideal_camera_reads_a_selection_through_its_measured_base():
    """A line's rho alone, on the ideal camera with a principal-point error: the shift of the full line
    (its theta known to the image), reduced to rho."""
    line = FEATURES["line"]
    fs = FeatureSet([SelectedFeature(line, ["rho"]), Point([0.0, 0.0, 0.0])])
    cMo = random_pose(np.random.default_rng(2), depth=(1.0, 1.5), lateral=0.1)
    plant = IdealPlant(fs, cMo, 0.04, intrinsics=K, principal_point_px=(5.0, -3.0))
    belief = CameraBelief(1.0, (5.0, -3.0))
    s = plant.observe().s
    assert s[0] == pytest.approx(belief.perceive(line, line.project(cMo), K)[0], abs=1e-15)
    np.testing.assert_allclose(s[1:], belief.perceive(Point([0, 0, 0]), fs.features[1].project(cMo), K))
    assert abs(s[0] - line.project(cMo)[0]) > 1e-3  # the error is there: 5 px is ~9e-3 normalized


def test_a_principal_point_error_in_pixels_needs_the_intrinsics():
    with pytest.raises(ValueError, match="need the camera intrinsics"):
        IdealPlant(FeatureSet([Point([0.0, 0.0, 0.0])]), np.eye(4), 0.04, principal_point_px=(1.0, 0.0))


class _StubWorld:
    """What a VisionPlant in exact-feature mode reads of its world: the camera's intrinsics and the true pose."""

    def __init__(self, cMo):
        self.camera = type("Camera", (), {"intrinsics": K})()
        self.cMo_true = cMo


class _ExactPlant(VisionPlant):
    def __init__(self, features, cMo, p):
        self._setup(_StubWorld(cMo), features, 0.04, None, rendered=False, supply_terms=False, perturbations=p, seed=3)
        self._reset_tracking()


def test_the_exact_feature_mode_of_a_robot_reads_the_projection_through_the_belief_with_noise_and_latency():
    """A robot's exact-feature mode (the cart's ``features = "exact"``): the features as the believed intrinsics
    read them (a selection through its base), the seeded feature noise, and the first observation repeated."""
    from vservo_sim.scenario.schema import Perturbations

    line = FEATURES["line"]
    fs = FeatureSet([SelectedFeature(line, ["rho"]), Point([0.0, 0.0, 0.0])])
    cMo = random_pose(np.random.default_rng(2), depth=(1.0, 1.5), lateral=0.1)
    p = Perturbations(noise_px=0.5, focal_scale=1.1, principal_point_px=[5.0, -3.0], latency_frames=1)
    plant = _ExactPlant(fs, cMo, p)
    belief = CameraBelief.of(p)
    dot = fs.features[1]
    read = np.r_[belief.perceive(line, line.project(cMo), K)[0], belief.perceive(dot, dot.project(cMo), K)]
    noise = 0.5 / K.fx * np.random.default_rng(3).standard_normal(3)
    s0 = plant.observe().s
    np.testing.assert_allclose(s0, read + noise, atol=1e-15)
    np.testing.assert_array_equal(plant.observe().s, s0)  # one frame late: the first observation again
