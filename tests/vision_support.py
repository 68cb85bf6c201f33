"""Test support for the vision: small MuJoCo scenes with a free camera, and the scene of the tracking tests."""

from __future__ import annotations

import numpy as np

from vservo_sim.features import Point
from vservo_sim.features.circle import Circle
from vservo_sim.features.cylinder import Cylinder
from vservo_sim.features.segment import Segment
from vservo_sim.features.sphere import Sphere
from vservo_sim.geometry import pose
from vservo_sim.sim.camera import R_MJ_CV, OffscreenCamera, mujoco

BACKGROUND = """
    <geom name="wall" type="plane" size="5 5 0.01" pos="0 0 -0.02" rgba="0.85 0.85 0.85 1"/>
"""


def scene(objects_xml: str, width: int = 640, height: int = 480, fovy: float = 50.0):
    """A free (mocap) camera ``cam`` above a bright floor ``z = -0.02`` with the given objects.

    Spheres and cylinders are tessellated finely (128 slices): with MuJoCo's default 28 their outline is
    a polygon whose mean radius is about 0.6 % short, which the accuracy tests would measure.
    """
    xml = f"""
    <mujoco>
      <visual>
        <global offwidth="{width}" offheight="{height}"/>
        <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
        <quality shadowsize="0" numslices="128" numstacks="64"/>
      </visual>
      <worldbody>
        <light pos="0.3 -0.4 2" dir="-0.15 0.2 -1" diffuse="0.3 0.3 0.3" castshadow="false"/>
        {BACKGROUND}
        {objects_xml}
        <body name="rig" mocap="true"><camera name="cam" fovy="{fovy}"/></body>
      </worldbody>
    </mujoco>
    """
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    return model, data, OffscreenCamera(model, "cam", width, height)


def place_camera(model, data, wMc: np.ndarray) -> None:
    """Put the camera at ``wMc`` (vision frame) and run ``mj_forward``."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, (wMc[:3, :3] @ R_MJ_CV).ravel())
    i = int(model.body("rig").mocapid[0])
    data.mocap_pos[i] = wMc[:3, 3]
    data.mocap_quat[i] = q
    mujoco.mj_forward(model, data)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``wMc`` of a camera at ``eye`` looking at ``target`` (vision frame: z forward, y down)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    M = pose(eye)
    M[:3, :3] = np.column_stack([x, y, z])
    return M


#: The objects of the tracking tests' scene (at 320x240): a sphere, a long cylinder, a dark dot (1.2, 0,
#: -0.0198) on the floor, and an occluder parked out of view.
TRACKING_OBJECTS = (
    '<geom type="sphere" size="0.05" pos="0 0 0.1" rgba="0.15 0.2 0.5 1"/>'
    '<geom type="cylinder" size="0.03 3" pos="0 1.5 0.1" euler="0 90 0" rgba="0.15 0.2 0.5 1"/>'
    '<geom type="cylinder" size="0.01 0.001" pos="1.2 0 -0.0208" rgba="0.1 0.1 0.1 1"/>'
    '<body name="occluder" mocap="true" pos="0 0 -5"><geom type="box" size="0.1 0.1 0.01" rgba="0.9 0.4 0.1 1"/></body>'
)


#: The accuracy tests' scene (at 640x480, also bench_vision's): four dots, a disc, a sphere, a long cylinder, a box.
DOTS = [(-1.25, -0.05), (-1.15, -0.05), (-1.15, 0.05), (-1.25, 0.05)]
ACCURACY_OBJECTS = (
    '<geom type="cylinder" size="0.03 3" pos="0 1.5 0.1" euler="0 90 0" rgba="0.15 0.2 0.5 1"/>'
    '<geom type="sphere" size="0.05" pos="0 0 0.1" rgba="0.15 0.2 0.5 1"/>'
    '<geom type="cylinder" size="0.06 0.001" pos="1.2 0 -0.0208" rgba="0.1 0.1 0.1 1"/>'
    + "".join(f'<geom type="cylinder" size="0.008 0.001" pos="{x} {y} -0.0208" rgba="0.1 0.1 0.1 1"/>' for x, y in DOTS)
    + '<light directional="true" dir="-1 0.4 -0.3" diffuse="0.6 0.6 0.6" castshadow="false"/>'
    '<geom type="box" size="0.05 0.05 0.1" pos="0 -1.5 0.1" rgba="0.7 0.7 0.7 1"/>'
)
#: name -> (features, the point the camera looks at, camera offset ranges)
ACCURACY_CASES = {
    "cylinder": ([Cylinder([0, 1.5, 0.1], [1, 0, 0], 0.03)], [0, 1.5, 0.1]),
    "sphere": ([Sphere([0, 0, 0.1], 0.05)], [0, 0, 0.1]),
    "sphere_reduced": ([Sphere([0, 0, 0.1], 0.05, reduced=True)], [0, 0, 0.1]),
    "circle": ([Circle([1.2, 0, -0.0198], [0, 0, 1], 0.06)], [1.2, 0, -0.02]),
    "point": ([Point([x, y, -0.0198]) for x, y in DOTS], [-1.2, 0, -0.02]),
    "segment": ([Segment([0.05, -1.55, 0.0], [0.05, -1.55, 0.2])], [0.05, -1.55, 0.1]),
}
