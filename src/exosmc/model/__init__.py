"""Kinematics and dynamics of the exoskeleton (the nominal model controllers see)."""

from exosmc.model.parameters import LinkParameters, RobotFileError, RobotParameters, read_robot_file
from exosmc.model.robot import Robot, load_robot

__all__ = ["LinkParameters", "Robot", "RobotFileError", "RobotParameters", "load_robot", "read_robot_file"]
