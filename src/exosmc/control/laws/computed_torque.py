"""Computed torque with PD feedback: the textbook baseline (not in the paper)."""

from __future__ import annotations

import numpy as np

from exosmc.control.contract import checked_inputs, register
from exosmc.control.gains import gain, resolve_gains
from exosmc.model.robot import Robot


def computed_torque_law(e: np.ndarray, de: np.ndarray, ddq_d: np.ndarray, kp: np.ndarray, kd: np.ndarray):
    """The law over plain arrays: a = ddq_d - kp e - kd de, (n,) rad/s^2."""
    return ddq_d - kp * e - kd * de


@register
class ComputedTorquePD:
    """Computed torque with PD feedback: tau = D0 (ddq_d - kp e - kd de) + F.

    Exact linearisation on the nominal model, no robust term.

    Parameters
    ----------
    robot : Robot
        Nominal model.
    kp : float or (n,) array
        1/s^2, > 0 (default 400: natural frequency 20 rad/s).
    kd : float or (n,) array
        1/s, > 0 (default 40: critically damped).
    """

    name = "computed-torque"
    display_name = "Computed torque PD"
    color = "#009e73"  # bluish green
    rank = 2
    declared_gains = (
        gain("kp", 400.0, unit="1/s^2", doc="stiffness (natural frequency 20 rad/s)"),
        gain("kd", 40.0, unit="1/s", doc="damping (critically damped with kp = 400)"),
    )

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)

    def torque(self, t, q, dq, q_d, dq_d, ddq_d) -> np.ndarray:
        """Torque command, (n,) N m; ValueError for an argument of the wrong shape or not finite."""
        t, q, dq, q_d, dq_d, ddq_d = checked_inputs(self.robot.n, t, q, dq, q_d, dq_d, ddq_d)
        a = computed_torque_law(q - q_d, dq - dq_d, ddq_d, self.gains["kp"], self.gains["kd"])
        return self.robot.rnea_unchecked(q, dq, a)

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def signals(self) -> dict[str, np.ndarray]:
        """No internal signals."""
        return {}

    @property
    def diagnostics(self) -> dict:
        """No internal signals."""
        return {}
