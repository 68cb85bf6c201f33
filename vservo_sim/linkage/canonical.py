"""The library of canonical vision-based tasks (paper §3.1, "library of canonical vision-based tasks"; §3.2).

Each example is a set of features at its desired location (a :class:`~vservo_sim.features.FeatureSet` and
the desired pose ``cdMo``), or a matrix printed in the paper, with the camera motions the robot allows.
:func:`get` returns a :class:`CanonicalTask`; ``task.interaction()`` is ``L`` at ``s_d`` and
``task.analyse()`` its :class:`~vservo_sim.linkage.kernel.Linkage`. The builder functions (``cylinder(...)``,
``sphere(...)``, ...) take the geometry as arguments, for tests and for users who want other sizes.

Every primitive sits at the object origin and the desired pose puts it ``z_d`` in front of the camera on
the optical axis, so camera-frame points below read ``(0, 0, z_d)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..features import Circle, Cylinder, FeatureSet, Line, Point, Segment, SelectedFeature, Sphere
from ..geometry import pose
from .kernel import Linkage, analyse

__all__ = [
    "CanonicalTask",
    "Realisation",
    "UnknownExampleError",
    "EXAMPLES",
    "get",
    "names",
    "EQ58_L",
    "EQ59_PRINTED",
    "EQ60_PRINTED",
    "NO_OMEGA_Z",
    "point",
    "four_points",
    "three_lines",
    "triangle_lines",
    "circle_and_centre",
    "two_circles",
    "two_circles_in_two_planes",
    "circle_centres",
    "centred_circle",
    "cylinder",
    "mesh_edges",
    "mesh_edge_set",
    "sphere",
    "centring",
    "corner_segment",
]

#: Eq. 58 as printed: the two skirting-board lines of the wall-following task (§5.3), at ``s_d``.
EQ58_L = np.array(
    [
        [-0.156323, 0.236455, -0.0509507, 0.0991288, -0.149942, -1.0],
        [-0.240955, 0.364468, -0.0785346, -0.861134, -0.569307, 0.0],
        [-0.158875, 0.265158, -0.0766261, 0.127409, -0.212643, -1.0],
        [-0.243381, 0.406197, -0.117384, -0.910519, -0.545556, 0.0],
    ]
)
#: Eq. 59 as printed: the kernel of Eq. 58 with ``omega_z`` fixed (its first entry is a typo: 1.18669).
EQ59_PRINTED = np.array([1.118667, 1.0, 1.0, 0.0, 0.0, 0.0])
#: Eq. 60 as printed: the reduced kernel of the corner's vertical segment (§5.3).
EQ60_PRINTED = np.array([-1.0, 0.0000148184, 0.0145816, 0.0, 0.126032, 0.0])
#: The camera twists of a robot whose rotation about the optical axis is fixed (§5.3): I_6 without omega_z.
NO_OMEGA_Z = np.eye(6)[:, :5]


class UnknownExampleError(KeyError):
    """No canonical example has this name; the message lists the valid names."""

    def __str__(self) -> str:  # KeyError quotes its message; show it as written
        return str(self.args[0])


@dataclass(frozen=True, eq=False)
class Realisation:
    """An example made concrete: ``L`` at ``s_d``, and the features and desired pose it came from (if any)."""

    L: np.ndarray
    features: FeatureSet | None = None
    cdMo: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class CanonicalTask:
    """A named canonical task: what it shows, where in the paper, and how to build it.

    Attributes:
        name: the key (``vservo-sim linkage NAME``).
        summary: one line for ``--examples``.
        reference: the paper's section and equations.
        expected: the linkage the paper (or, where it errs, the analysis) says this task realises.
        build: returns the :class:`Realisation`.
        allowed: 6 x m allowed camera twists, or None (all six).
        at: camera-frame point where the report also expresses the kernel (e.g. the axis point, Eq. 35).
    """

    name: str
    summary: str
    reference: str
    expected: str
    build: Callable[[], Realisation] = field(repr=False)
    allowed: np.ndarray | None = None
    at: tuple[float, float, float] | None = None

    def interaction(self) -> np.ndarray:
        """``L`` at ``s_d`` (k x 6)."""
        return self.build().L

    def analyse(self, **kwargs) -> Linkage:
        """The virtual linkage of this task (keyword arguments go to :func:`vservo_sim.linkage.kernel.analyse`)."""
        kwargs.setdefault("allowed", self.allowed)
        kwargs.setdefault("at", self.at)
        return analyse(self.interaction(), **kwargs)


def _from_features(features: list, cdMo: np.ndarray) -> Realisation:
    fs = FeatureSet(features)
    fs.set_desired_pose(cdMo)
    return Realisation(L=fs.interaction(cdMo), features=fs, cdMo=cdMo)


# --- builders ---------------------------------------------------------------------------------------------


def point(xyz=(0.1, -0.05, 1.0)) -> Realisation:
    """One image point (Eq. 5) of the camera-frame point ``xyz``: class 4 (the translation along its ray and
    the rotations about it)."""
    return _from_features([Point((0.0, 0.0, 0.0))], pose(xyz))


def four_points(z_d: float = 1.0, side: float = 0.2) -> Realisation:
    """Four coplanar points, a square parallel to the image (§3.3): rigid."""
    h = side / 2.0
    corners = [(-h, -h, 0.0), (h, -h, 0.0), (h, h, 0.0), (-h, h, 0.0)]
    return _from_features([Point(c) for c in corners], pose((0.0, 0.0, z_d)))


def three_lines(z_d: float = 1.0, direction=(1.0, 0.0, 0.0)) -> Realisation:
    """Three parallel lines of ``direction``, not coplanar (§3.2.2): prismatic along ``direction``."""
    d = np.asarray(direction, dtype=float)
    e1 = np.cross(d, (0.0, 0.0, 1.0)) if abs(d[2]) < 0.9 * np.linalg.norm(d) else np.cross(d, (1.0, 0.0, 0.0))
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1) / np.linalg.norm(d)
    offsets = [0.15 * e1, -0.15 * e1, 0.2 * e2]
    return _from_features([Line(o, d) for o in offsets], pose((0.0, 0.0, z_d)))


def triangle_lines(z_d: float = 1.0) -> Realisation:
    """Three lines of a plane facing the camera, the sides of a triangle, by ``(rho, theta)`` (§3.2.1): rigid.

    Not concurrent and not parallel: the six rows are independent (three lines, like three points, may still
    give several poses with the same image, §3.3)."""
    lines = [Line((0.0, -0.1, 0.0), (1.0, 0.0, 0.0)), Line((0.1, 0.0, 0.0), (0.0, 1.0, 0.0))]
    lines.append(Line((-0.1, 0.05, 0.0), (1.0, 1.0, 0.0)))
    return _from_features(lines, pose((0.0, 0.0, z_d)))


def circle_and_centre(z_d: float = 0.8, radius: float = 0.1) -> Realisation:
    """A centred circle parallel to the image plus the image of its centre (§3.2.3, Fig. 2): revolute about
    the optical axis (Eq. 26)."""
    feats = [Circle((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), radius), Point((0.0, 0.0, 0.0))]
    return _from_features(feats, pose((0.0, 0.0, z_d)))


def two_circles(z_d: float = 0.8, radii=(0.1, 0.15)) -> Realisation:
    """Two concentric circles in one plane parallel to the image (§3.2.3, Fig. 2): revolute about the
    optical axis (Eq. 26)."""
    feats = [Circle((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), r) for r in radii]
    return _from_features(feats, pose((0.0, 0.0, z_d)))


def two_circles_in_two_planes(z_d: float = 0.8, radius: float = 0.1, gap: float = 0.2) -> Realisation:
    """Two centred circles of the same radius in two planes parallel to the image, ``gap`` apart (§3.2.3, Fig. 2,
    the paper's other choice): revolute about the optical axis (Eq. 26)."""
    feats = [Circle((0.0, 0.0, -dz), (0.0, 0.0, 1.0), radius) for dz in (0.0, gap)]
    return _from_features(feats, pose((0.0, 0.0, z_d)))


def circle_centres(z_d: float = 0.8, radius: float = 0.1, gap: float = 0.2) -> Realisation:
    """The image centres ``(Xc, Yc)`` of two circles on the optical axis, in two planes ``gap`` apart (end of
    §3.2.4): cylindrical about the optical axis, the z-axis case of Eq. 29 (``(a, b, c) = (0, 0, 1)``)."""
    feats = [SelectedFeature(Circle((0.0, 0.0, -dz), (0.0, 0.0, 1.0), radius), ["Xc", "Yc"]) for dz in (0.0, gap)]
    return _from_features(feats, pose((0.0, 0.0, z_d)))


def centred_circle(z_d: float = 0.8, radius: float = 0.1) -> Realisation:
    """One centred circle parallel to the image, by its moments (Eqs. 27-28). Its kernel has class 3: the
    rotations about ``(0, 0, z_d (1 + R^2))``, ``R = radius / z_d`` (a spherical linkage, not Eq. 26)."""
    return _from_features([Circle((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), radius)], pose((0.0, 0.0, z_d)))


def cylinder(z_d: float = 0.8, radius: float = 0.1, direction=(0.6, 0.8, 0.0)) -> Realisation:
    """A cylinder whose generating line is parallel to the image and meets ``(0, 0, z_d)`` (Eqs. 30-35):
    cylindrical along that line."""
    return _from_features([Cylinder((0.0, 0.0, 0.0), direction, radius)], pose((0.0, 0.0, z_d)))


def mesh_edges(z_d: float = 1.0, edge: float = 0.1) -> Realisation:
    """The lengths ``l`` of the three edges of a triangle of a regular planar mesh parallel to the image,
    around the image centre (Eq. 37): planar with normal ``z``."""
    R = edge / np.sqrt(3.0)
    v = [(R * np.cos(a), R * np.sin(a), 0.0) for a in np.deg2rad([90.0, 210.0, 330.0])]
    feats = [SelectedFeature(Segment(v[i], v[(i + 1) % 3]), ["l"]) for i in range(3)]
    return _from_features(feats, pose((0.0, 0.0, z_d)))


def mesh_edge_set(z_d: float = 1.0, side: float = 0.2, columns: int = 6, rows: int = 3) -> Realisation:
    """The lengths of every edge of a strip of a regular planar mesh facing the camera (§3.2.5, the larger set
    the paper prefers; ``scenarios/plane_mesh.toml`` weights them in and out of the image): planar."""
    from ..features.segment import MeshTarget

    origin = (-(columns - 1) * side / 2.0, -(rows - 1) * side * np.sqrt(3.0) / 4.0, 0.0)
    mesh = MeshTarget(type="mesh", side=side, columns=columns, rows=rows, origin=list(origin))
    return _from_features([SelectedFeature(e, ["l"]) for e in mesh.build()], pose((0.0, 0.0, z_d)))


def sphere(z_d: float = 0.8, radius: float = 0.1) -> Realisation:
    """A sphere centred at ``(0, 0, z_d)``, seen as ``(Xc, Yc, mu)`` (Eqs. 38-39): spherical about its
    centre."""
    return _from_features([Sphere((0.0, 0.0, 0.0), radius, reduced=True)], pose((0.0, 0.0, z_d)))


def centring(z_c: float = 1.0) -> Realisation:
    """Centring a target: its image centre ``(Xc, Yc) = (0, 0)`` (Eq. 40): class 4."""
    return _from_features([Point((0.0, 0.0, 0.0))], pose((0.0, 0.0, z_c)))


def corner_segment(x0: float = 0.0145816 / 0.126032, z0: float = 1.0 / 0.126032, half: float = 0.3) -> Realisation:
    """The vertical corner segment of §5.3 at ``(x0, ., z0)``, ``(Xc, Yc, l, alpha)``, with ``omega_z`` fixed.

    The paper gives only the kernel (Eq. 60); the segment is placed where that kernel says (the rotation
    axis of Eq. 60 passes through ``(0.1157, 0, 7.934)`` along ``y``): a reconstruction, not the paper's data.
    """
    return _from_features([Segment((x0, -half, z0), (x0, half, z0))], np.eye(4))


def _printed(L: np.ndarray) -> Callable[[], Realisation]:
    return lambda: Realisation(L=np.array(L, dtype=float))


EXAMPLES: dict[str, CanonicalTask] = {
    t.name: t
    for t in [
        CanonicalTask("point", "one image point (X, Y)", "§2.2.1, Eq. 5", "class 4", point, at=(0.1, -0.05, 1.0)),
        CanonicalTask(
            "four-points", "four coplanar points, a square facing the camera", "§3.2.1, §3.3", "rigid", four_points
        ),
        CanonicalTask(
            "three-lines", "three parallel lines (rho, theta), not coplanar", "§3.2.2", "prismatic", three_lines
        ),
        CanonicalTask(
            "triangle-lines", "three lines, the sides of a triangle facing the camera", "§3.2.1", "rigid",
            triangle_lines,
        ),
        CanonicalTask(
            "circle-and-centre",
            "a centred circle and the image of its centre",
            "§3.2.3, Fig. 2",
            "revolute",
            circle_and_centre,
        ),
        CanonicalTask(
            "two-circles", "two concentric centred circles in one plane", "§3.2.3, Fig. 2", "revolute", two_circles
        ),
        CanonicalTask(
            "two-circles-in-two-planes",
            "two centred circles of one radius in two parallel planes",
            "§3.2.3, Fig. 2",
            "revolute",
            two_circles_in_two_planes,
        ),
        CanonicalTask(
            "circle-centres",
            "the image centres of two circles in two planes on the optical axis",
            "§3.2.4 (axis z)",
            "cylindrical",
            circle_centres,
            at=(0.0, 0.0, 0.8),
        ),
        CanonicalTask(
            "centred-circle",
            "one centred circle parallel to the image",
            "§3.2.3, Eqs. 27-28",
            "spherical",
            centred_circle,
            at=(0.0, 0.0, 0.8 * (1.0 + (0.1 / 0.8) ** 2)),
        ),
        CanonicalTask(
            "cylinder",
            "a cylinder whose axis is parallel to the image",
            "§3.2.4, Eqs. 30-35",
            "cylindrical",
            cylinder,
            at=(0.0, 0.0, 0.8),
        ),
        CanonicalTask(
            "mesh-edges",
            "lengths of three edges of a planar mesh facing the camera",
            "§3.2.5, Eq. 37",
            "planar",
            mesh_edges,
        ),
        CanonicalTask(
            "mesh-edge-set",
            "lengths of every edge of a strip of a planar mesh facing the camera",
            "§3.2.5 (the larger set)",
            "planar",
            mesh_edge_set,
        ),
        CanonicalTask(
            "sphere", "a centred sphere (Xc, Yc, mu)", "§3.2.6, Eqs. 38-39", "spherical", sphere, at=(0.0, 0.0, 0.8)
        ),
        CanonicalTask(
            "centring",
            "the image centre of a target at (0, 0)",
            "§3.2.7, Eq. 40",
            "class 4",
            centring,
            at=(0.0, 0.0, 1.0),
        ),
        CanonicalTask(
            "wall-lines",
            "the printed matrix of the two skirting lines, omega_z fixed",
            "§5.3, Eqs. 58-59",
            "prismatic",
            _printed(EQ58_L),
            allowed=NO_OMEGA_Z,
        ),
        CanonicalTask(
            "corner-segment",
            "a vertical segment placed from Eq. 60's kernel, omega_z fixed (reconstructed)",
            "§5.3, Eq. 60",
            "revolute",
            corner_segment,
            allowed=NO_OMEGA_Z,
            at=(0.0145816 / 0.126032, 0.0, 1.0 / 0.126032),
        ),
    ]
}


def names() -> list[str]:
    """The example names, in library order."""
    return list(EXAMPLES)


def get(name: str) -> CanonicalTask:
    """The canonical task called ``name``.

    Raises:
        UnknownExampleError: no such example (the message lists the names).
    """
    try:
        return EXAMPLES[name]
    except KeyError:
        raise UnknownExampleError(f"no canonical example {name!r} (examples: {', '.join(EXAMPLES)})") from None
