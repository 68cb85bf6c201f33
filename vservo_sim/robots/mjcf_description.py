"""An arm given as an MJCF file (``[arm] model = "my_arm.xml"``): the Pinocchio model of its chain, read from the
same file that MuJoCo attaches to the scene (:func:`vservo_sim.sim.arm_model.attach_mjcf`).

The chain is the joints from the root to the camera's body (``camera_link``: a body name; default the body of the
last joint before the joints branch or end); joints off the chain are locked at 0 in the Pinocchio model and
left unactuated in MuJoCo. Pinocchio 4.1's MJCF reader has known limits (docs/robots.md): wrap the arm in a
zero-pose root body, name bodies and joints differently.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..geometry import as_se3, pose
from ._arm_description import DEFAULT_VELOCITY, ArmDescription, DescriptionError
from ._mjcf import custom_numeric

__all__ = ["load_mjcf_description"]


def _default_joint(model: pin.Model) -> int:
    """The last joint of the chain: from the first joint, follow the only child joint while there is one."""
    children = {j: [c for c in range(1, model.njoints) if model.parents[c] == j] for j in range(model.njoints)}
    j = 0
    while len(children[j]) == 1:
        j = children[j][0]
    return j


def load_mjcf_description(
    path: Path,
    *,
    camera_link: str | None,
    camera_t: tuple[float, float, float] | None,
    camera_thetau_deg: tuple[float, float, float] | None,
    camera_frame: str = "camera",
) -> ArmDescription:
    """Read an MJCF arm (see the module's docstring) and mount the camera on ``camera_link``.

    Raises:
        DescriptionError: Pinocchio cannot read it, no joints, a body that is not in the chain.
    """
    try:
        full = pin.buildModelFromMJCF(str(path))
    except (RuntimeError, ValueError) as exc:
        raise DescriptionError(f"arm.model: Pinocchio cannot read the MJCF {path}: {exc}") from exc
    if full.njoints <= 1:
        raise DescriptionError(f"arm.model: {path.name} has no moving joint")
    if full.nq != full.nv:
        raise DescriptionError(f"arm.model: {path.name} has joints other than hinges and slides")
    bodies = [f.name for f in full.frames if f.type == pin.FrameType.BODY]
    if camera_link is None:
        last = _default_joint(full)
        camera_link = next(f.name for f in full.frames if f.type == pin.FrameType.BODY and f.parentJoint == last)
    if camera_link not in bodies:
        raise DescriptionError(
            f"arm.camera_link: {path.name} has no body {camera_link!r} (bodies: {', '.join(bodies)})"
        )
    frame = full.frames[full.getFrameId(camera_link, pin.FrameType.BODY)]
    on_path = set(full.supports[frame.parentJoint])
    locked = [j for j in range(1, full.njoints) if j not in on_path]
    q_lock = np.clip(np.zeros(full.nq), full.lowerPositionLimit, full.upperPositionLimit)
    model = pin.buildReducedModel(full, locked, q_lock) if locked else full
    if model.njoints <= 1:
        raise DescriptionError(f"arm.model: {path.name} has no moving joint between its root and {camera_link!r}")
    if model.existFrame(camera_frame):
        raise DescriptionError(f"arm.model: {path.name} already has a frame named {camera_frame!r}")
    link = model.frames[model.getFrameId(camera_link, pin.FrameType.BODY)]
    mount = pose(camera_t or (0, 0, 0), camera_thetau_deg or (0, 0, 0), degrees=True)
    model.addFrame(pin.Frame(camera_frame, link.parentJoint, link.placement * as_se3(mount), pin.FrameType.OP_FRAME))
    qdot_max = custom_numeric(path, lambda name: name.endswith("velocity_limit"), model.nq)
    if qdot_max is None:
        qdot_max = np.full(model.nq, DEFAULT_VELOCITY)
    link_names = [
        next(f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j)
        for j in range(1, model.njoints)
    ]
    return ArmDescription(
        path.stem, path, model, camera_frame, camera_link, qdot_max, [], link_names, bodies, mjcf=path, mount=mount
    )
