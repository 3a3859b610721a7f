"""References for the closed loop: the rehabilitation task and the inverse kinematics behind it."""

from exosmc.task.ik import IKError, PositionIK
from exosmc.task.rectangle import DEFAULT_POSTURE_DEG, RectangleTask

__all__ = ["DEFAULT_POSTURE_DEG", "IKError", "PositionIK", "RectangleTask"]
