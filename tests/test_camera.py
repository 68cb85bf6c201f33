"""Offscreen camera: pose in the vision frame and fovy intrinsics, checked on rendered spheres."""

import logging

import mujoco
import numpy as np
import pytest

from vservo_sim.geometry import inverse
from vservo_sim.sim.camera import CameraSizeError, OffscreenCamera

W, H = 320, 240
CAM_POS = np.array([0.3, -0.2, 1.1])
# MuJoCo camera axes x (right) and y (up), as given to xyaxes: the camera looks along -(x cross y).
MJ_X = np.array([1.0, 0.2, 0.0]) / np.linalg.norm([1.0, 0.2, 0.0])
MJ_Y = np.cross(np.array([0.15, -0.1, 1.0]), MJ_X)
MJ_Y /= np.linalg.norm(MJ_Y)
RADIUS = 0.04

SCENE = f"""
<mujoco>
  <visual>
    <global offwidth="{W}" offheight="{H}"/>
    <headlight ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/>
  </visual>
  <worldbody>
    <camera name="cam" pos="{" ".join(map(str, CAM_POS))}" fovy="50"
            xyaxes="{" ".join(map(str, MJ_X))} {" ".join(map(str, MJ_Y))}"/>
    <body name="ball" mocap="true">
      <geom type="sphere" size="{RADIUS}" rgba="1 1 1 1" material="glow"/>
    </body>
  </worldbody>
  <asset><material name="glow" emission="1" specular="0" shininess="0"/></asset>
</mujoco>
"""


@pytest.fixture(scope="module")
def scene():
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = OffscreenCamera(model, "cam", W, H)
    yield model, data, cam
    cam.close()


def expected_wMc() -> np.ndarray:
    """The vision frame of the camera: x = MuJoCo x, y = -MuJoCo y, z = -MuJoCo z."""
    M = np.eye(4)
    M[:3, :3] = np.column_stack([MJ_X, -MJ_Y, -np.cross(MJ_X, MJ_Y)])
    M[:3, 3] = CAM_POS
    return M


def sphere_outline_centre(c: np.ndarray, r: float) -> np.ndarray:
    """Centre of a sphere's image ellipse (normalized): z0 (x0, y0) / (z0^2 - r^2), from its tangent cone."""
    return c[2] * c[:2] / (c[2] ** 2 - r**2)


def grey_centroid(rgb: np.ndarray) -> np.ndarray:
    """Intensity-weighted centroid (pixels) of a bright blob on black (anti-aliasing makes it sub-pixel)."""
    g = rgb.astype(float).mean(axis=2)
    v, u = np.mgrid[0 : g.shape[0], 0 : g.shape[1]]
    return np.array([(g * u).sum(), (g * v).sum()]) / g.sum()


def test_wMc_is_the_camera_pose_in_the_vision_frame(scene):
    """wMc has z along the viewing direction and y down: MuJoCo's camera axes times diag(1, -1, -1)."""
    _, data, cam = scene
    np.testing.assert_allclose(cam.wMc(data), expected_wMc(), atol=1e-9)


def test_rendered_sphere_centres_match_the_projection_to_a_tenth_of_a_pixel(scene):
    """Spheres placed over the field project where wMc and the fovy intrinsics say (median <= 0.1 px)."""
    model, data, cam = scene
    K = cam.intrinsics
    cMw = inverse(expected_wMc())
    rng = np.random.default_rng(3)
    errors = []
    for _ in range(8):
        c_cam = np.array([rng.uniform(-0.25, 0.25), rng.uniform(-0.18, 0.18), 1.0]) * rng.uniform(0.6, 1.2)
        wMc = expected_wMc()
        data.mocap_pos[0] = wMc[:3, :3] @ c_cam + wMc[:3, 3]
        mujoco.mj_forward(model, data)
        c = cMw[:3, :3] @ data.mocap_pos[0] + cMw[:3, 3]
        uv_exact = K.to_pixels(sphere_outline_centre(c, RADIUS))
        errors.append(np.linalg.norm(grey_centroid(cam.rgb(data)) - uv_exact))
    logging.getLogger(__name__).info("sphere centre errors (px): %s", np.round(errors, 3))
    assert np.median(errors) <= 0.1, errors
    assert np.max(errors) <= 0.3, errors


def test_intrinsics_follow_fovy(scene):
    """fx = fy = (H/2)/tan(fovy/2), principal point at ((W-1)/2, (H-1)/2)."""
    _, _, cam = scene
    f = (H / 2) / np.tan(np.deg2rad(50) / 2)
    K = cam.intrinsics
    np.testing.assert_allclose([K.fx, K.fy, K.cx, K.cy], [f, f, (W - 1) / 2, (H - 1) / 2])


def test_depth_is_metric_z_along_the_optical_axis(scene):
    """The depth at a sphere's image centre is the camera z of its nearest surface point."""
    model, data, cam = scene
    wMc = expected_wMc()
    c_cam = np.array([0.0, 0.0, 0.9])
    data.mocap_pos[0] = wMc[:3, :3] @ c_cam + wMc[:3, 3]
    mujoco.mj_forward(model, data)
    d = cam.depth(data)
    assert d.shape == (H, W)
    np.testing.assert_allclose(d[H // 2, W // 2], 0.9 - RADIUS, atol=1e-3)


def test_segmentation_labels_the_sphere_and_the_background(scene):
    """Ground truth: the sphere's pixels carry its geom id, the background -1."""
    model, data, cam = scene
    wMc = expected_wMc()
    data.mocap_pos[0] = wMc[:3, :3] @ np.array([0.0, 0.0, 0.9]) + wMc[:3, 3]
    mujoco.mj_forward(model, data)
    seg = cam.segmentation(data)
    assert seg.shape == (H, W, 2)
    assert seg[H // 2, W // 2, 0] == 0 and seg[0, 0, 0] == -1


def test_size_above_the_offscreen_buffer_is_rejected(scene):
    """Asking for more than offwidth x offheight raises CameraSizeError naming the fix."""
    model, _, _ = scene
    with pytest.raises(CameraSizeError, match="offwidth"):
        OffscreenCamera(model, "cam", W + 1, H)


def test_unknown_camera_name_is_rejected(scene):
    """A camera name that is not in the model raises ValueError listing the cameras."""
    model, _, _ = scene
    with pytest.raises(ValueError, match="no camera named 'nope'"):
        OffscreenCamera(model, "nope", W, H)
