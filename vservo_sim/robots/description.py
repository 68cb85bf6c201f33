"""An arm from its description: a URDF (by path, or by name from example-robot-data), read once into the Pinocchio
model of the camera's chain and the geometry that the simulator draws.

One description gives both models: :func:`load_description` parses the URDF into a Pinocchio model, reduced to
the joints between the root and the camera's link (the others, e.g. a gripper's fingers, are locked), adds the
camera frame at the mount pose, and lists each link's geometry in its joint's frame. The MuJoCo model is built
from that same reduced model (:mod:`vservo_sim.sim.arm_model`), so that the two Jacobians agree by construction
(tests/test_robots.py checks them against ``mj_jacSite``). Meshes MuJoCo cannot read (Collada ``.dae``) are
replaced by the link's collision geometry, or by capsules between the joints: the drawing changes, never the
kinematics.
"""

from __future__ import annotations

import importlib.metadata
import sysconfig
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..geometry import as_se3, pose
from ._arm_description import DEFAULT_VELOCITY, ArmDescription, DescriptionError, LinkGeom

__all__ = [
    "ArmDescription",
    "DescriptionError",
    "LinkGeom",
    "NAMED_ARMS",
    "NamedArm",
    "example_robot_data_dir",
    "load_description",
]

#: MuJoCo reads these mesh formats (not Collada).
READABLE_MESHES = (".stl", ".obj", ".msh")
#: A revolute joint without limits (URDF ``continuous``) is limited to two turns each way, like the UR5's.
CONTINUOUS_RANGE = 2.0 * np.pi


@dataclass(frozen=True)
class NamedArm:
    """An arm of example-robot-data that a scenario names in ``[arm] model``.

    Attributes:
        urdf: the URDF, relative to example-robot-data's ``robots`` folder.
        camera_link: the link the camera is mounted on by default (its z axis points out of the tool).
        camera_t, camera_thetau_deg: the default mount pose in that link's frame.
    """

    urdf: str
    camera_link: str
    camera_t: tuple[float, float, float] = (0.0, 0.0, 0.03)
    camera_thetau_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)


#: The arms a scenario names in ``[arm] model`` (``vservo-sim list`` shows them with their joint counts).
NAMED_ARMS: dict[str, NamedArm] = {
    "ur3": NamedArm("ur_description/urdf/ur3_robot.urdf", "tool0"),
    "ur5": NamedArm("ur_description/urdf/ur5_robot.urdf", "tool0"),
    "ur10": NamedArm("ur_description/urdf/ur10_robot.urdf", "tool0"),
    "panda": NamedArm("panda_description/urdf/panda.urdf", "panda_hand_tcp"),
    "kinova": NamedArm("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    "xarm7": NamedArm("xarm_description/urdf/xarm7.urdf", "link_eef", (0.0, 0.0, 0.05)),
    "z1": NamedArm("z1_description/urdf/z1.urdf", "gripperStator", (0.12, 0.0, 0.0), (0.0, 90.0, 0.0)),
    "so100": NamedArm("so_arm_description/urdf/so100.urdf", "gripper", (0.0, -0.1, 0.0), (90.0, 0.0, 0.0)),
    "so101": NamedArm("so_arm_description/urdf/so101.urdf", "gripper_frame_link"),
}


def example_robot_data_dir() -> Path:
    """example-robot-data's ``robots`` folder (a cmeel package: data only, under ``cmeel.prefix/share``)."""
    try:  # the loader package, where it is installed
        import example_robot_data  # type: ignore[import-not-found]

        return Path(example_robot_data.getModelPath("ur_description/urdf/ur5_robot.urdf")) / "robots"
    except (ImportError, AttributeError, ValueError):
        pass
    share = Path("cmeel.prefix") / "share" / "example-robot-data" / "robots"
    try:  # where the distribution's files are, whichever site folder holds it
        found = Path(str(importlib.metadata.distribution("example-robot-data").locate_file(share)))
        if found.is_dir():
            return found
    except importlib.metadata.PackageNotFoundError:
        pass
    return Path(sysconfig.get_paths()["purelib"]) / share


def _vec(text: str | None, n: int = 3, default: float = 0.0) -> np.ndarray:
    return np.array([float(v) for v in text.split()]) if text else np.full(n, default)


def _origin(el: ET.Element | None) -> pin.SE3:
    o = None if el is None else el.find("origin")
    if o is None:
        return pin.SE3.Identity()
    return pin.SE3(pin.rpy.rpyToMatrix(_vec(o.get("rpy"))), _vec(o.get("xyz")))


def resolve_model(model: str, folder: Path) -> tuple[str, Path, NamedArm | None]:
    """``[arm] model`` as a name of :data:`NAMED_ARMS` or a file path (relative: from ``folder``).

    Raises:
        DescriptionError: no such arm or file.
    """
    if model in NAMED_ARMS:
        named = NAMED_ARMS[model]
        path = example_robot_data_dir() / named.urdf
        if not path.is_file():
            raise DescriptionError(f"arm.model: {model!r} needs example-robot-data, whose {path} is missing")
        return model, path, named
    path = Path(model).expanduser()
    path = (folder / path if not path.is_absolute() else path).resolve()
    if path.suffix.lower() not in (".urdf", ".xml"):
        raise DescriptionError(
            f"arm.model: {model!r} is neither an arm name ({', '.join(NAMED_ARMS)}) nor a .urdf or .xml (MJCF) file"
        )
    if not path.is_file():
        raise DescriptionError(f"arm.model: no file {path}")
    return path.stem, path, None


def _package_dirs(path: Path) -> list[str]:
    """Folders from which ``package://`` URIs resolve: example-robot-data's share folder and the file's parents."""
    dirs = [str(example_robot_data_dir().parents[1])]
    dirs += [str(p) for p in list(path.parents)[:4]]
    return dirs


def _mesh_file(filename: str, path: Path) -> Path:
    """A URDF mesh ``filename`` (``package://pkg/rest``, ``file://``, or relative to the URDF) as a path."""
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        for d in _package_dirs(path):
            cand = Path(d) / rest
            if cand.is_file():
                return cand
            cand = Path(d) / rest.split("/", 1)[-1]  # the package's folder is the URDF's parent's parent
            if cand.is_file():
                return cand
        return Path(rest)
    if filename.startswith("file://"):
        return Path(filename[len("file://") :])
    return (path.parent / filename).resolve()


def _shapes(el: ET.Element, path: Path) -> list[tuple[pin.SE3, str, tuple[float, ...], Path | None]] | None:
    """The shapes of a link's ``visual`` or ``collision`` element list, None if one cannot be drawn by MuJoCo."""
    out = []
    for item in el:
        g = item.find("geometry")
        if g is None or len(g) == 0:
            continue
        shape, origin = g[0], _origin(item)
        if shape.tag == "mesh":
            file = _mesh_file(shape.get("filename", ""), path)
            if file.suffix.lower() not in READABLE_MESHES or not file.is_file():
                return None
            out.append((origin, "mesh", tuple(_vec(shape.get("scale"), 3, 1.0)), file))
        elif shape.tag == "box":
            out.append((origin, "box", tuple(_vec(shape.get("size")) / 2), None))
        elif shape.tag == "cylinder":
            out.append((origin, "cylinder", (float(shape.get("radius")), float(shape.get("length")) / 2), None))
        elif shape.tag == "sphere":
            out.append((origin, "sphere", (float(shape.get("radius")),), None))
        else:
            return None
    return out


def _urdf_tree(root: ET.Element) -> tuple[dict[str, ET.Element], str]:
    """Joints by child link, and the root link (the link no joint has as child)."""
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    links = [link.get("name") for link in root.findall("link")]
    roots = [name for name in links if name not in by_child]
    if len(roots) != 1:
        raise DescriptionError(f"arm.model: the URDF must be one tree of links, found roots {roots}")
    return by_child, roots[0]


def _default_link(root: ET.Element, root_link: str) -> str:
    """The last link of the chain: from the root, follow the one child subtree holding moving joints, until the
    moving joints branch (a gripper's fingers) or end; then a lone fixed child (a flange), if there is one."""
    children: dict[str, list[ET.Element]] = {}
    for j in root.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j)

    def moves(link: str) -> bool:
        return any(j.get("type") != "fixed" or moves(j.find("child").get("link")) for j in children.get(link, []))

    link = root_link
    while True:
        moving = [j for j in children.get(link, []) if j.get("type") != "fixed" or moves(j.find("child").get("link"))]
        if not moving and len(children.get(link, [])) == 1:
            moving = children[link]
        if len(moving) != 1:
            return link
        link = moving[0].find("child").get("link")


def _chain(by_child: dict[str, ET.Element], link: str) -> list[str]:
    """The links from the root to ``link``, root first."""
    out = [link]
    while out[-1] in by_child:
        out.append(by_child[out[-1]].find("parent").get("link"))
    return out[::-1]


def _prepare_urdf(root: ET.Element) -> None:
    """URDF ``continuous`` joints as revolute joints limited to :data:`CONTINUOUS_RANGE` (Pinocchio would make
    them unit-circle joints with nq = 2); a joint named as a link renamed ``<name>_joint`` (Pinocchio 4.1's
    model reduction cannot tell them apart)."""
    links = {link.get("name") for link in root.findall("link")}
    for j in root.findall("joint"):
        if j.get("name") in links:
            j.set("name", f"{j.get('name')}_joint")
        if j.get("type") == "continuous":
            j.set("type", "revolute")
            lim = j.find("limit")
            if lim is None:
                lim = ET.SubElement(j, "limit", effort="100", velocity=str(DEFAULT_VELOCITY))
            lim.set("lower", str(-CONTINUOUS_RANGE))
            lim.set("upper", str(CONTINUOUS_RANGE))


def load_description(
    model: str,
    folder: Path,
    *,
    camera_link: str | None = None,
    camera_t: tuple[float, float, float] | None = None,
    camera_thetau_deg: tuple[float, float, float] | None = None,
    camera_frame: str = "camera",
) -> ArmDescription:
    """Read ``[arm] model`` (a name of :data:`NAMED_ARMS` or a URDF path) and mount the camera.

    Args:
        model: the arm's name or file (relative paths from ``folder``).
        camera_link: the link carrying the camera; default: the named arm's, else the last link of the chain.
        camera_t, camera_thetau_deg: the camera (vision frame) pose in that link's frame; default: the named
            arm's, else the link's own frame.

    Raises:
        DescriptionError: a missing file, an unreadable URDF, a link that is not in the chain, no joints.
    """
    name, path, named = resolve_model(model, folder)
    if path.suffix.lower() == ".xml":
        from .mjcf_description import load_mjcf_description  # the MJCF reader, only for MJCF files

        return load_mjcf_description(
            path, camera_link=camera_link, camera_t=camera_t, camera_thetau_deg=camera_thetau_deg,
            camera_frame=camera_frame,
        )
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise DescriptionError(f"arm.model: {path} is no readable URDF: {exc}") from exc
    if root.tag != "robot":
        raise DescriptionError(f"arm.model: {path} is no URDF (its root element is <{root.tag}>, not <robot>)")
    _prepare_urdf(root)
    by_child, root_link = _urdf_tree(root)
    if camera_link is None:
        camera_link = named.camera_link if named else _default_link(root, root_link)
        camera_t = camera_t if camera_t is not None else (named.camera_t if named else None)
        if camera_thetau_deg is None and named is not None:
            camera_thetau_deg = named.camera_thetau_deg
    main_chain = _chain(by_child, _default_link(root, root_link))
    chain_links = set(main_chain)
    for j in root.findall("joint"):  # links fixed to the chain (flanges, tool frames) belong to it too
        if j.get("type") == "fixed" and j.find("parent").get("link") in chain_links:
            chain_links.add(j.find("child").get("link"))
    if named is not None:
        chain_links.update(_chain(by_child, named.camera_link))
    if camera_link not in chain_links:
        raise DescriptionError(
            f"arm.camera_link: {camera_link!r} is not a link of {name}'s chain "
            f"(links: {', '.join(sorted(chain_links))})"
        )
    path_links = _chain(by_child, camera_link)
    moving_on_path = {by_child[link].get("name") for link in path_links if link in by_child}
    try:
        full = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
    except (RuntimeError, ValueError) as exc:
        raise DescriptionError(f"arm.model: Pinocchio cannot read {path}: {exc}") from exc
    if full.nq != full.nv:
        raise DescriptionError(f"arm.model: {path} has joints other than revolute and prismatic ones")
    locked = [j for j in range(1, full.njoints) if full.names[j] not in moving_on_path]
    q_lock = np.clip(np.zeros(full.nq), full.lowerPositionLimit, full.upperPositionLimit)
    reduced = pin.buildReducedModel(full, locked, q_lock) if locked else full
    if reduced.njoints <= 1:
        raise DescriptionError(f"arm.model: {name} has no moving joint between its root and {camera_link!r}")
    for j in range(1, reduced.njoints):
        if reduced.joints[j].nq != 1:
            raise DescriptionError(f"arm.model: joint {reduced.names[j]} of {name} is neither revolute nor prismatic")
    if reduced.existFrame(camera_frame):
        raise DescriptionError(f"arm.model: {name} already has a frame named {camera_frame!r}")
    link_frame = reduced.frames[reduced.getFrameId(camera_link, pin.FrameType.BODY)]
    mount = as_se3(pose(camera_t or (0, 0, 0), camera_thetau_deg or (0, 0, 0), degrees=True))
    reduced.addFrame(
        pin.Frame(camera_frame, link_frame.parentJoint, link_frame.placement * mount, pin.FrameType.OP_FRAME)
    )
    qdot_max = np.array(reduced.velocityLimit, dtype=float)
    qdot_max = np.where(np.isfinite(qdot_max) & (qdot_max > 0), qdot_max, DEFAULT_VELOCITY)
    link_names = [by_child_name(by_child, reduced.names[j]) for j in range(1, reduced.njoints)]
    geoms = _geoms(root, reduced, path)
    return ArmDescription(
        name, path, reduced, camera_frame, camera_link, qdot_max, geoms, link_names, sorted(chain_links)
    )


def by_child_name(by_child: dict[str, ET.Element], joint: str) -> str:
    """The link a joint moves (its URDF child)."""
    return next(child for child, j in by_child.items() if j.get("name") == joint)


def _geoms(root: ET.Element, model: pin.Model, path: Path) -> list[LinkGeom]:
    """Each link's shapes in its joint's frame: its visuals if MuJoCo reads them all, else its collisions, else a
    capsule towards each child joint (a sketch of the link)."""
    out: list[LinkGeom] = []
    child_origins: dict[str, list[np.ndarray]] = {}
    for j in root.findall("joint"):
        child_origins.setdefault(j.find("parent").get("link"), []).append(_origin(j).translation)
    for link in root.findall("link"):
        lname = link.get("name")
        if not model.existFrame(lname, pin.FrameType.BODY):
            continue
        frame = model.frames[model.getFrameId(lname, pin.FrameType.BODY)]
        shapes = _shapes(link.findall("visual"), path)
        if not shapes:
            shapes = _shapes(link.findall("collision"), path)
        if not shapes:
            shapes = [_capsule(end) for end in child_origins.get(lname, []) if np.linalg.norm(end) > 1e-3]
        for origin, kind, size, mesh in shapes:
            M = frame.placement * origin
            out.append(LinkGeom(lname, int(frame.parentJoint), np.array(M.homogeneous), kind, size, mesh))
    return out


def _capsule(end: np.ndarray, radius: float = 0.025) -> tuple[pin.SE3, str, tuple[float, ...], None]:
    """A capsule from the link's origin to ``end`` (a child joint's origin)."""
    length = float(np.linalg.norm(end))
    z = end / length
    axis = np.cross([0.0, 0.0, 1.0], z)
    angle = np.arctan2(np.linalg.norm(axis), z[2])
    R = pin.exp3(axis / np.linalg.norm(axis) * angle) if np.linalg.norm(axis) > 1e-9 else (
        np.eye(3) if z[2] > 0 else np.diag([1.0, -1.0, -1.0])
    )
    return pin.SE3(R, end / 2), "capsule", (radius, length / 2), None
