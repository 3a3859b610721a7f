"""The options of the rectangle task, with their defaults, in one place (also the ``[task]`` table)."""

from __future__ import annotations

from dataclasses import dataclass

from exosmc.schema import option, validate_options

#: Default preferred posture, deg: arm raised 55 deg forward, turned 30 deg out, elbow at 80 deg.
DEFAULT_POSTURE_DEG = (30.0, 55.0, 0.0, 80.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class TaskOptions:
    """Options of :class:`exosmc.task.RectangleTask` (see there for their meaning)."""

    width: float = option(0.15, "number", low=0.0, high=0.5, low_open=True, unit="m", doc="side along u")
    height: float = option(0.10, "number", low=0.0, high=0.5, low_open=True, unit="m", doc="side along v")
    centre: list | None = option(None, "vector3", unit="m", doc="rectangle centre, base frame (default: FK of posture)")
    u: list = option(kind="vector3", factory=lambda: [0.0, 1.0, 0.0], doc="direction of the width side")
    v: list = option(kind="vector3", factory=lambda: [0.5, 0.0, -1.0], doc="direction of the height side")
    posture: list | None = option(None, "numbers", unit="rad", doc="preferred posture (default: DEFAULT_POSTURE_DEG)")
    duration: float = option(8.0, "number", low=0.0, high=120.0, low_open=True, unit="s", doc="one lap")
    # below 10 us an 8 s task needs about a million IK solves: minutes of work for nothing
    node_spacing: float = option(0.005, "number", low=1e-5, high=0.05, unit="s",
                                 doc="time between inverse-kinematics nodes")
    joint_margin: float = option(0.1, "number", low=0.0, high=0.5, unit="rad", doc="kept from the joint limits")

    def __post_init__(self):
        validate_options(self, "task")
