"""Support for the vision tests: small MuJoCo scenes and the exact image of their primitives.

The exact projections here are written from the geometry (tangent cones and planes, homographies), not
from the paper's formulas, so that the vision tests do not depend on the feature classes; the tests at the
bottom check them against elementary cases.
"""

from __future__ import annotations

import numpy as np

from vservo_sim.geometry import inverse, pose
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


def to_cam(wMc: np.ndarray, p_w) -> np.ndarray:
    cMw = inverse(wMc)
    return cMw[:3, :3] @ np.asarray(p_w, float) + cMw[:3, 3]


def conic_to_moments(C: np.ndarray) -> np.ndarray:
    """``(Xc, Yc, mu20, mu11, mu02)`` of the conic ``m^T C m = 0``, ``m = (X, Y, 1)``; mu = inverse of
    the ellipse's ``Q`` in ``(X - Xc)^T Q (X - Xc) = 1``."""
    A, b, d = C[:2, :2], C[:2, 2], C[2, 2]
    xc = -np.linalg.solve(A, b)
    k = xc @ A @ xc - d
    mu = k * np.linalg.inv(A)
    return np.array([xc[0], xc[1], mu[0, 0], mu[0, 1], mu[1, 1]])


def sphere_moments(c: np.ndarray, r: float) -> np.ndarray:
    """Exact moments of a sphere's outline (camera-frame centre ``c``): its tangent cone
    ``(m . c)^2 = |m|^2 (|c|^2 - r^2)``."""
    C = np.outer(c, c) - (c @ c - r * r) * np.eye(3)
    return conic_to_moments(C)


def circle_moments(centre: np.ndarray, normal: np.ndarray, R: float) -> np.ndarray:
    """Exact moments of the image of a 3D circle (camera frame), through the plane-to-image homography."""
    nrm = np.asarray(normal, float) / np.linalg.norm(normal)
    e1 = np.cross(nrm, [1.0, 0.0, 0.0] if abs(nrm[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(nrm, e1)
    H = np.column_stack([e1, e2, centre])
    Hi = np.linalg.inv(H)
    C = Hi.T @ np.diag([1.0, 1.0, -R * R]) @ Hi
    return conic_to_moments(C)


def cylinder_lines(P: np.ndarray, u: np.ndarray, r: float) -> np.ndarray:
    """Exact limbs ``(rho1, theta1, rho2, theta2)`` of a cylinder (axis through ``P``, direction ``u``,
    camera frame): the image lines of the two tangent planes through the optical centre."""
    u = np.asarray(u, float) / np.linalg.norm(u)
    x0 = P - (P @ u) * u
    d = np.linalg.norm(x0)
    e1 = x0 / d
    e2 = np.cross(u, e1)
    out = []
    for sgn in (-1.0, 1.0):
        n = (r / d) * e1 + sgn * np.sqrt(1.0 - (r / d) ** 2) * e2
        s = np.hypot(n[0], n[1])
        out += [-n[2] / s, np.arctan2(n[1], n[0])]
    return np.array(out)


def test_sphere_on_the_axis_is_a_circle_of_radius_tan_of_half_angle():
    """A sphere on the optical axis images as mu20 = mu02 = r^2 / (z^2 - r^2), mu11 = 0."""
    s = sphere_moments(np.array([0.0, 0.0, 2.0]), 0.5)
    np.testing.assert_allclose(s, [0, 0, 0.25 / 3.75, 0, 0.25 / 3.75], atol=1e-12)


def test_fronto_parallel_circle_is_a_circle_of_radius_R_over_z():
    """A circle parallel to the image plane images as a circle of radius R/z at (x/z, y/z)."""
    s = circle_moments(np.array([0.2, -0.1, 2.0]), np.array([0.0, 0.0, 1.0]), 0.3)
    np.testing.assert_allclose(s, [0.1, -0.05, 0.0225, 0, 0.0225], atol=1e-12)


def test_cylinder_limbs_are_tangent_to_the_image_of_a_cross_section():
    """Each limb line lies at distance r/z from the axis' image for a fronto-parallel cylinder."""
    rho1, th1, rho2, th2 = cylinder_lines(np.array([0.1, 0.0, 2.0]), np.array([0.0, 1.0, 0.0]), 0.2)
    xs = sorted([rho1 * np.cos(th1), rho2 * np.cos(th2)])
    np.testing.assert_allclose(np.sin([th1, th2]), 0.0, atol=1e-12)
    # tangent planes through the origin touch the circle of radius 0.2 at distance 2 from the axis
    half = np.arcsin(0.2 / np.hypot(0.1, 2.0))
    base = np.arctan2(0.1, 2.0)
    np.testing.assert_allclose(xs, np.tan([base - half, base + half]), atol=1e-12)
