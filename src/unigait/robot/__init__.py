"""Robots: URDF + spec -> Robot (legs by role, soles, limits, mirror map); bundled robots."""

from unigait.robot.robot import CORNERS, MIRROR, Leg, Robot, Sole, load_robot
from unigait.robot.spec import ROLES, SIDES

__all__ = ["CORNERS", "MIRROR", "Leg", "Robot", "Sole", "load_robot", "ROLES", "SIDES"]
