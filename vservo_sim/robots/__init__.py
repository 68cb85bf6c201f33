"""Pinocchio models of the camera-carrying robots (only this package and ``vservo_sim.sim`` know about
robot models)."""

from .arm import UR5_HOME, UR5_MJCF, Arm, ArmCommand, ArmModelError, IKError

__all__ = ["Arm", "ArmCommand", "ArmModelError", "IKError", "UR5_HOME", "UR5_MJCF"]
