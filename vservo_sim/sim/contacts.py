"""Collisions of a robot with its room, from MuJoCo's contact list (ground truth, never used for control).

A robot touches the room through its supports (the wheels' tyres and the caster on the floor): those contacts
are its normal state. Any other contact between one of the robot's geoms and a geom that is not the robot's
is a **collision**: the plant stops the run there with status ``collision``, naming the two bodies
(``vservo_sim.sim.cart``).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["Collision", "CollisionWatch", "robot_bodies"]


@dataclass(frozen=True)
class Collision:
    """One contact between the robot and something that is not one of its supports.

    Attributes:
        robot_body, robot_geom: the robot's body and geom in the contact.
        other_body, other_geom: what it touched (a wall, the floor, a skirting board).
        position: the contact point in the world (m).
        time: the simulation time (s).
        depth: the penetration (m, >= 0).
    """

    robot_body: str
    robot_geom: str
    other_body: str
    other_geom: str
    position: np.ndarray
    time: float
    depth: float

    @property
    def message(self) -> str:
        p = ", ".join(f"{x:.3f}" for x in self.position)
        return (
            f"the robot's body {self.robot_body!r} (geom {self.robot_geom!r}) hit {self.other_body!r} "
            f"(geom {self.other_geom!r}) at t = {self.time:.3f} s, at ({p}) m, {1e3 * self.depth:.2f} mm deep"
        )


def robot_bodies(model: mujoco.MjModel, root: str) -> set[int]:
    """Ids of the body ``root`` and every body below it."""
    rid = model.body(root).id
    out = {rid}
    for b in range(model.nbody):
        a = b
        while a > 0:
            if a == rid:
                out.add(b)
                break
            a = int(model.body_parentid[a])
    return out


class CollisionWatch:
    """Finds the first contact of the robot's bodies other than its supports.

    Args:
        model: the MuJoCo model.
        roots: the robot's top body names (their subtrees are the robot).
        supports: ``(robot geom, other geom)`` name pairs that are allowed to touch (a tyre on the floor).
    """

    def __init__(self, model: mujoco.MjModel, roots: Iterable[str], supports: Iterable[tuple[str, str]] = ()) -> None:
        self.model = model
        self.robot: set[int] = set()
        for r in roots:
            self.robot |= robot_bodies(model, r)
        self.supports = {frozenset((model.geom(a).id, model.geom(b).id)) for a, b in supports}

    def first(self, data: mujoco.MjData) -> Collision | None:
        """The deepest contact of the robot that is not a support now, or None."""
        m = self.model
        found = None
        for c in data.contact[: data.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
            in1, in2 = b1 in self.robot, b2 in self.robot
            if in1 == in2 or frozenset((g1, g2)) in self.supports:
                continue
            if in2:
                g1, g2, b1, b2 = g2, g1, b2, b1
            depth = max(0.0, -float(c.dist))
            if found is None or depth > found.depth:
                found = Collision(
                    m.body(b1).name, m.geom(g1).name, m.body(b2).name, m.geom(g2).name,
                    np.array(c.pos, dtype=float), float(data.time), depth,
                )
        return found
