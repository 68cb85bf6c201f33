"""Pinocchio models of the camera-carrying robots (only this package and ``vservo_sim.sim`` know about
robot models): the UR5 arm (§5.1-5.2) and the two-wheeled cart with its 3-DOF arm (§5.3)."""

from ._dls import ResolvedRate
from .arm import UR5_HOME, UR5_MJCF, Arm, ArmCommand, ArmModelError, IKError
from .cart import Cart, CartCommand, CartModelError

__all__ = [
    "Arm",
    "ArmCommand",
    "ArmModelError",
    "Cart",
    "CartCommand",
    "CartModelError",
    "IKError",
    "ResolvedRate",
    "UR5_HOME",
    "UR5_MJCF",
]
