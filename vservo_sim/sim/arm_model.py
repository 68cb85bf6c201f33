"""The MuJoCo model of an arm, built at run time from its description's Pinocchio model, into a scene of targets.

:func:`compose` loads a scene of targets (``models/scenes/*.xml``: floor, lights, the body ``target``; no robot)
as an ``mjSpec`` and adds the arm of an :class:`vservo_sim.robots.description.ArmDescription` to it: one body
per joint of the reduced Pinocchio model at that joint's placement (so the kinematics are Pinocchio's), the
link shapes, the camera site (vision frame) and MuJoCo camera (rotated by diag(1, -1, -1)), and per joint a
position actuator ``<joint>_pos`` and a velocity actuator ``<joint>_vel`` (the actuation of models/make_ur5.py),
every body gravity-compensated. An MJCF arm (``[arm] model`` a .xml) is attached from its own file instead,
with the same camera and actuators added.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from ..robots.description import ArmDescription
from .scene import SceneError

__all__ = ["GAINS", "add_arm", "attach_mjcf"]

#: Actuation of each joint: position gain, velocity gain, armature (those of the UR5's big joints).
GAINS = {"kp": 3000.0, "kv": 300.0, "armature": 0.1}
#: The smallest mass (kg) and principal inertia (kg m^2) given to a moving body (MuJoCo refuses zero).
MIN_MASS, MIN_INERTIA = 1e-3, 1e-6
#: vision frame -> MuJoCo camera frame: Rx(pi), as a quaternion (w, x, y, z)
_VISION_TO_MJ = np.array([0.0, 1.0, 0.0, 0.0])


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


def _add_camera(body, M: np.ndarray, fovy_deg: float, name: str) -> None:
    """A site ``name`` (vision frame) at ``M`` in ``body``'s frame, a MuJoCo camera there, and a small housing."""
    q = _quat(M[:3, :3])
    body.add_site(name=name, pos=M[:3, 3], quat=q, size=[0.005, 0, 0], group=4)
    body.add_camera(name=name, pos=M[:3, 3], quat=_mul(q, _VISION_TO_MJ), fovy=fovy_deg)


def _actuate(spec: mujoco.MjSpec, joints: list[str]) -> None:
    for j in joints:
        spec.add_actuator(
            name=f"{j}_pos", target=j, trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gainprm=[GAINS["kp"]] + [0] * 9, biasprm=[0, -GAINS["kp"], 0] + [0] * 7,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        )
        spec.add_actuator(
            name=f"{j}_vel", target=j, trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gainprm=[GAINS["kv"]] + [0] * 9, biasprm=[0, 0, -GAINS["kv"]] + [0] * 7,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        )


def add_arm(spec: mujoco.MjSpec, desc: ArmDescription, wMb: np.ndarray, fovy_deg: float = 45.0) -> None:
    """Add the arm ``desc`` to the scene ``spec``, its base at ``wMb``: one body per Pinocchio joint (a URDF
    description), or its own MJCF attached (an MJCF description)."""
    if desc.mjcf is not None:
        attach_mjcf(spec, desc.mjcf, wMb, desc, fovy_deg)
        return
    model = desc.model
    spec.compiler.degree = False  # joint ranges in radians (the scenes give no angles, only quaternions)
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    root = spec.worldbody.add_body(name=f"{desc.name}_root", pos=wMb[:3, 3], quat=_quat(wMb[:3, :3]))
    bodies = [root]
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    for j in range(1, model.njoints):
        M = model.jointPlacements[j]
        body = bodies[model.parents[j]].add_body(
            name=desc.link_names[j - 1], pos=M.translation, quat=_quat(M.rotation), gravcomp=1.0
        )
        inertia = model.inertias[j]
        mass = max(float(inertia.mass), MIN_MASS)
        evals, evecs = np.linalg.eigh(np.array(inertia.inertia))
        if np.linalg.det(evecs) < 0:
            evecs[:, 0] *= -1
        body.mass = mass
        body.ipos = np.array(inertia.lever)
        body.iquat = _quat(evecs)
        body.inertia = np.maximum(evals, MIN_INERTIA)
        body.explicitinertial = True
        S = np.array(pin.getJointJacobian(model, data, j, pin.LOCAL))[:, model.joints[j].idx_v]
        hinge = np.linalg.norm(S[3:]) > 1e-9
        jname = model.names[j]
        lo, hi = float(model.lowerPositionLimit[j - 1]), float(model.upperPositionLimit[j - 1])
        body.add_joint(
            name=jname,
            type=mujoco.mjtJoint.mjJNT_HINGE if hinge else mujoco.mjtJoint.mjJNT_SLIDE,
            axis=S[3:] if hinge else S[:3],
            range=[lo, hi],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            armature=GAINS["armature"],
        )
        bodies.append(body)
    for k, g in enumerate(desc.geoms):
        body = bodies[g.joint]
        kw = dict(pos=g.placement[:3, 3], quat=_quat(g.placement[:3, :3]), contype=0, conaffinity=0, group=2,
                  rgba=[0.62, 0.64, 0.66, 1.0] if g.joint % 2 else [0.25, 0.45, 0.70, 1.0], mass=0)
        if g.kind == "mesh":
            mesh = spec.add_mesh(name=f"{desc.name}_mesh{k}", file=str(g.mesh), scale=list(g.size))
            if g.mesh.suffix.lower() == ".stl":
                mesh.content_type = "model/stl"
            body.add_geom(name=f"{g.link}_geom{k}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh.name, **kw)
        else:
            gtype = getattr(mujoco.mjtGeom, f"mjGEOM_{g.kind.upper()}")
            size = list(g.size) + [0.0] * (3 - len(g.size))
            body.add_geom(name=f"{g.link}_geom{k}", type=gtype, size=size, **kw)
    cam = model.frames[model.getFrameId(desc.camera_frame)]
    _add_camera(bodies[cam.parentJoint], np.array(cam.placement.homogeneous), fovy_deg, desc.camera_frame)
    _actuate(spec, desc.joint_names)


def attach_mjcf(
    spec: mujoco.MjSpec, mjcf: Path, wMb: np.ndarray, desc: ArmDescription | None = None, fovy_deg: float = 45.0
) -> None:
    """Attach the arm MJCF ``mjcf`` to the scene ``spec`` at ``wMb``: as it is (the shipped UR5, whose file has
    its camera and actuators), or, for the description ``desc`` of a user's MJCF, with the camera at its mount,
    the position and velocity actuators of each joint, and gravity compensation."""
    try:
        child = mujoco.MjSpec.from_file(str(mjcf))
    except ValueError as exc:
        raise SceneError(f"MuJoCo cannot load the arm {mjcf}: {' '.join(str(exc).split())}") from exc
    if desc is None:
        _attach(spec, child, wMb)
        return
    for body in child.bodies:
        body.gravcomp = 1.0
    for g in child.geoms:
        g.contype, g.conaffinity = 0, 0
    link = child.body(desc.camera_link)
    _add_camera(link, desc.mount, fovy_deg, desc.camera_frame)
    for act in list(child.actuators):
        child.delete(act)
    _actuate(child, desc.joint_names)
    for j in child.joints:
        j.armature = max(j.armature, GAINS["armature"])
    _attach(spec, child, wMb)


def _attach(spec: mujoco.MjSpec, child: mujoco.MjSpec, wMb: np.ndarray, prefix: str = "arm:") -> None:
    """Attach ``child`` at ``wMb`` keeping its element names (MuJoCo warns on an empty prefix: a prefix is
    given, then taken off the names that the world looks up; meshes and materials keep it)."""
    frame = spec.worldbody.add_frame(pos=wMb[:3, 3], quat=_quat(wMb[:3, :3]))
    spec.attach(child, frame=frame, prefix=prefix)
    for group in (spec.bodies, spec.joints, spec.actuators, spec.sites, spec.cameras, spec.geoms):
        for e in group:
            e.name = e.name.removeprefix(prefix)
    for a in spec.actuators:
        a.target = a.target.removeprefix(prefix)
