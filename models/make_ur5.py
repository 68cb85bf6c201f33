"""Generate ``models/ur5/ur5.xml`` (and copy its meshes) from example-robot-data's UR5 URDF.

Run: ``.venv/bin/python models/make_ur5.py`` (the output is committed; rerun only to regenerate).

What it takes from the URDF: the kinematic chain (joint origins and axes), joint limits (position,
velocity, effort) and inertials. What it adds (STACK-NOTES.md):

- the collision STL meshes as the visual meshes (the .dae visuals are unreadable by MuJoCo and 13x
  heavier), with matte materials;
- a zero-pose root body ``ur5_root`` wrapping ``base_link`` (Pinocchio 4.1 drops the pose of a first
  jointless worldbody body); body and joint names differ;
- an eye-in-hand camera at the tool flange: a site ``camera`` in the VISION frame (z forward out of the
  flange, x right, y down) and a MuJoCo ``<camera>`` at the same place rotated by diag(1, -1, -1);
  both live on ``wrist_3_link`` itself (Pinocchio misplaces sites on nested jointless bodies);
- per joint a position actuator (tracking the integrated velocity command), a velocity actuator
  (tracking the command itself) and ``gravcomp="1"`` on every body, so commanded joint velocities are
  tracked under gravity;
- no contacts (robot geoms have ``contype = conaffinity = 0``).
"""

from __future__ import annotations

import shutil
import sysconfig
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

ERD = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots/ur_description"
URDF = ERD / "urdf/ur5_robot.urdf"
OUT_DIR = Path(__file__).resolve().parent / "ur5"

#: Camera optical centre in front of the flange (m), along the flange normal: clear of the wrist mesh.
CAMERA_OFFSET = 0.03
#: Default vertical field of view (deg); scenarios override it at load time.
CAMERA_FOVY = 45.0
#: Position / velocity actuator gains per joint group (big joints, wrist joints).
KP = {"big": 6000.0, "wrist": 1500.0}
KV = {"big": 600.0, "wrist": 90.0}
ARMATURE = {"big": 0.1, "wrist": 0.02}


def _vec(text: str | None, n: int = 3) -> np.ndarray:
    return np.zeros(n) if text is None else np.array([float(v) for v in text.split()])


def _rpy_to_quat(rpy: np.ndarray) -> np.ndarray:
    """URDF rpy (R = Rz(y) Ry(p) Rx(r)) -> MuJoCo quaternion (w, x, y, z)."""
    r, p, y = rpy / 2.0
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _fmt(v) -> str:
    return " ".join(f"{0.0 if abs(x) < 1e-12 else float(x):.12g}" for x in np.atleast_1d(v))


def _chain(urdf: ET.Element) -> list[tuple[ET.Element, ET.Element]]:
    """The revolute joints from base_link to wrist_3_link, in order, with their child links."""
    links = {link.get("name"): link for link in urdf.findall("link")}
    by_parent = {j.find("parent").get("link"): j for j in urdf.findall("joint") if j.get("type") == "revolute"}
    chain, parent = [], "base_link"
    while parent in by_parent:
        j = by_parent[parent]
        child = j.find("child").get("link")
        chain.append((j, links[child]))
        parent = child
    return chain


def _mesh_name(link: ET.Element) -> str:
    return Path(link.find("collision/geometry/mesh").get("filename")).stem


def _inertial(link: ET.Element, body: ET.Element) -> None:
    inertial = link.find("inertial")
    inertia = inertial.find("inertia")
    ET.SubElement(
        body,
        "inertial",
        pos=_fmt(_vec(inertial.find("origin").get("xyz"))),
        mass=inertial.find("mass").get("value"),
        diaginertia=_fmt([float(inertia.get(k)) for k in ("ixx", "iyy", "izz")]),
    )


def build() -> ET.ElementTree:
    urdf = ET.parse(URDF).getroot()
    links = {link.get("name"): link for link in urdf.findall("link")}
    chain = _chain(urdf)
    tool0 = next(j for j in urdf.findall("joint") if j.find("child").get("link") == "tool0")

    root = ET.Element("mujoco", model="ur5")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    # implicitfast integrates the velocity actuators' damping stably at a 2 ms step.
    ET.SubElement(root, "option", timestep="0.002", integrator="implicitfast")
    default = ET.SubElement(ET.SubElement(root, "default"), "default", {"class": "ur5"})
    ET.SubElement(default, "geom", type="mesh", contype="0", conaffinity="0", group="2", material="ur5_grey")
    ET.SubElement(default, "joint", damping="0", frictionloss="0")
    ET.SubElement(default, "site", size="0.005", group="4")

    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "material", name="ur5_grey", rgba="0.62 0.64 0.66 1", specular="0", shininess="0")
    ET.SubElement(asset, "material", name="ur5_blue", rgba="0.25 0.45 0.70 1", specular="0", shininess="0")
    ET.SubElement(asset, "material", name="ur5_black", rgba="0.08 0.08 0.08 1", specular="0", shininess="0")
    names = [_mesh_name(links["base_link"])] + [_mesh_name(child) for _, child in chain]
    for name in names:
        ET.SubElement(asset, "mesh", name=f"ur5_{name}", file=f"meshes/{name}.stl")

    world = ET.SubElement(root, "worldbody")
    mount = ET.SubElement(world, "body", name="ur5_root", childclass="ur5")
    body = ET.SubElement(mount, "body", name="base_link", gravcomp="1")
    _inertial(links["base_link"], body)
    ET.SubElement(body, "geom", name="base_link_geom", mesh=f"ur5_{names[0]}", material="ur5_blue")

    actuators = ET.SubElement(root, "actuator")
    velocity_limits = []
    for k, (joint, child) in enumerate(chain):
        origin = joint.find("origin")
        group = "big" if k < 3 else "wrist"
        body = ET.SubElement(
            body,
            "body",
            name=child.get("name"),
            pos=_fmt(_vec(origin.get("xyz"))),
            quat=_fmt(_rpy_to_quat(_vec(origin.get("rpy")))),
            gravcomp="1",
        )
        _inertial(child, body)
        limit = joint.find("limit")
        jname = joint.get("name")
        velocity_limits.append(limit.get("velocity"))
        ET.SubElement(
            body,
            "joint",
            name=jname,
            axis=_fmt(_vec(joint.find("axis").get("xyz"))),
            range=f"{limit.get('lower')} {limit.get('upper')}",
            actuatorfrcrange=f"-{limit.get('effort')} {limit.get('effort')}",
            armature=str(ARMATURE[group]),
        )
        material = "ur5_blue" if k % 2 == 0 else "ur5_grey"
        ET.SubElement(body, "geom", name=f"{child.get('name')}_geom", mesh=f"ur5_{names[k + 1]}", material=material)
        ET.SubElement(actuators, "position", name=f"{jname}_pos", joint=jname, kp=str(KP[group]))
        ET.SubElement(actuators, "velocity", name=f"{jname}_vel", joint=jname, kv=str(KV[group]))

    # Flange (tool0) and the camera, on wrist_3_link itself.
    t_flange = _vec(tool0.find("origin").get("xyz"))
    q_flange = _rpy_to_quat(_vec(tool0.find("origin").get("rpy")))
    R_flange = _quat_to_mat(q_flange)
    ET.SubElement(body, "site", name="flange", pos=_fmt(t_flange), quat=_fmt(q_flange))
    t_cam = t_flange + R_flange[:, 2] * CAMERA_OFFSET
    ET.SubElement(body, "site", name="camera", pos=_fmt(t_cam), quat=_fmt(q_flange))
    q_mj = _quat_mul(q_flange, np.array([0.0, 1.0, 0.0, 0.0]))  # vision -> MuJoCo camera: Rx(pi)
    ET.SubElement(body, "camera", name="camera", pos=_fmt(t_cam), quat=_fmt(q_mj), fovy=str(CAMERA_FOVY))
    # A camera housing between the flange and the optical centre (behind the image plane).
    t_housing = t_flange + R_flange[:, 2] * (CAMERA_OFFSET / 2 - 0.002)
    ET.SubElement(
        body,
        "geom",
        name="camera_housing",
        type="cylinder",
        size=f"0.03 {CAMERA_OFFSET / 2 - 0.002:.4f}",
        pos=_fmt(t_housing),
        quat=_fmt(q_flange),
        material="ur5_black",
    )

    # Joint velocity limits (rad/s): MuJoCo has no such attribute; robots.arm reads this numeric.
    custom = ET.SubElement(root, "custom")
    ET.SubElement(custom, "numeric", name="ur5_velocity_limit", data=" ".join(velocity_limits))
    ET.indent(root)
    return ET.ElementTree(root)


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def main() -> None:
    mesh_dir = OUT_DIR / "meshes"
    mesh_dir.mkdir(parents=True, exist_ok=True)
    for stl in sorted((ERD / "meshes/ur5/collision").glob("*.stl")):
        shutil.copyfile(stl, mesh_dir / stl.name)
    tree = build()
    with open(OUT_DIR / "ur5.xml", "wb") as f:
        f.write(b"<!-- Generated by models/make_ur5.py from example-robot-data's ur5_robot.urdf: do not edit. -->\n")
        tree.write(f, encoding="utf-8")


if __name__ == "__main__":
    main()
