"""The conventional sliding mode controller the paper compares with, eq. (28)."""

from __future__ import annotations

import numpy as np

from exosmc.control.contract import checked_inputs, register
from exosmc.control.gains import gain, resolve_gains
from exosmc.model.robot import Robot


def conventional_smc_law(e: np.ndarray, de: np.ndarray, ddq_d: np.ndarray, M: np.ndarray, beta: np.ndarray):
    """The law over plain arrays: (a, sigma), each (n,).

    a = ddq_d - beta de - M sign(sigma) rad/s^2 with sigma = de + beta e rad/s; e rad, de rad/s.
    """
    sigma = de + beta * e
    return ddq_d - beta * de - M * np.sign(sigma), sigma


@register
class ConventionalSMC:
    """tau = D0 (ddq_d - beta de - M sign(de + beta e)) + F   (paper eq. 28).

    Its sliding variable sigma = de + beta e obeys dsigma/dt = N - M sign(sigma): it rejects only a
    lumped uncertainty |N| < M (rad/s^2).

    Parameters
    ----------
    robot : Robot
        Nominal model.
    M : float or (n,) array
        Switching gain, rad/s^2, >= 0 (paper: 0.1).
    beta : float or (n,) array
        Surface slope, 1/s, > 0 (paper: 20).
    """

    name = "conventional-smc"
    display_name = "Conventional SMC"
    color = "#d55e00"  # vermilion
    rank = 1
    declared_gains = (
        gain("M", 0.1, low_open=False, unit="rad/s^2", doc="switching gain (paper eq. 29)"),
        gain("beta", 20.0, unit="1/s", doc="sliding-surface slope (paper eq. 29)"),
    )

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)
        self.reset()

    def torque(self, t, q, dq, q_d, dq_d, ddq_d) -> np.ndarray:
        """Torque command, (n,) N m; ValueError for an argument of the wrong shape or not finite."""
        t, q, dq, q_d, dq_d, ddq_d = checked_inputs(self.robot.n, t, q, dq, q_d, dq_d, ddq_d)
        a, self._sigma = conventional_smc_law(q - q_d, dq - dq_d, ddq_d, self.gains["M"], self.gains["beta"])
        # D0 a + F in one recursive Newton-Euler pass, without forming D0
        return self.robot.rnea_unchecked(q, dq, a)

    def reset(self) -> None:
        """Forget the last sliding variable."""
        self._sigma = np.full(self.robot.n, np.nan)

    def signals(self) -> dict[str, np.ndarray]:
        """sigma (sliding variable, rad/s) of the last call."""
        return {"sigma": self._sigma}

    @property
    def diagnostics(self) -> dict:
        """Last sigma."""
        return {"sigma": self._sigma.copy()}
