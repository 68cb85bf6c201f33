"""The fixed surroundings of a MuJoCo scene (floor, walls, boards, a pedestal), as boxes: what a recording and
its report draw around the robot. A geom of the world body that is a plane or a box and belongs to no target
is one of them; a plane is a box of no thickness."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["room_boxes", "joint_rate_names"]


def room_boxes(model: Any) -> list[dict[str, Any]]:
    """The planes and boxes of the MuJoCo ``model`` that are fixed to the world (their body welded to it):
    ``{name, kind, centre, half_sizes, R, quat_xyzw}`` (m; ``R`` the box's axes in the world, row-major, and
    as a quaternion) per geom,
    JSON-ready; a geom named ``target*`` is a target's and left out."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    kinds = {int(mujoco.mjtGeom.mjGEOM_PLANE): "plane", int(mujoco.mjtGeom.mjGEOM_BOX): "box"}
    out = []
    for g in range(model.ngeom):
        kind = kinds.get(int(model.geom_type[g]))
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        if kind is None or int(model.body_weldid[model.geom_bodyid[g]]) != 0 or name.startswith("target"):
            continue
        half = np.array(model.geom_size[g], dtype=float)
        if kind == "plane":
            half[2] = 0.0
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, data.geom_xmat[g])  # w, x, y, z
        out.append({"name": name, "kind": kind, "centre": data.geom_xpos[g].tolist(), "half_sizes": half.tolist(),
                    "R": data.geom_xmat[g].tolist(), "quat_xyzw": [*q[1:].tolist(), float(q[0])]})  # fmt: skip
    return out


def joint_rate_names(plant: Any) -> tuple[str, ...] | None:
    """What each component of the plant's ``qdot`` is, with its unit: the plant's ``qdot_names`` (the cart),
    else, for an arm (``plant.world.arm``, a Pinocchio model), ``qJdot`` per joint in rad/s, or m/s for a
    prismatic joint; None for a plant without joints."""
    names = getattr(plant, "qdot_names", None)
    if names is not None:
        return tuple(names)
    arm = getattr(getattr(plant, "world", None), "arm", None)
    model = getattr(arm, "model", None)
    if model is None:
        return None
    out = []
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()  # JointModelRZ, JointModelPX, JointModelPrismaticUnaligned, ...
        unit = "m/s" if kind.startswith(("JointModelP", "JointModelPrismatic")) else "rad/s"
        out.append(f"q{j}dot ({unit})")
    return tuple(out)
