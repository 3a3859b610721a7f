"""The conventional sliding mode controller the paper compares with, eq. (28)."""

from __future__ import annotations

import numpy as np

from exosmc.control.gains import GainRule, resolve_gains
from exosmc.model.robot import Robot

_RULES = {"M": GainRule(0.0, low_open=False), "beta": GainRule(0.0)}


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

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, _RULES, robot.n, gains)
        self.reset()

    def torque(self, t, q, dq, q_d, dq_d, ddq_d) -> np.ndarray:
        """Torque command, (n,) N m."""
        e = q - q_d
        de = dq - dq_d
        beta = self.gains["beta"]
        sigma = de + beta * e
        self._sigma = sigma
        # D0 a + F in one recursive Newton-Euler pass, without forming D0
        return self.robot.inverse_dynamics(q, dq, ddq_d - beta * de - self.gains["M"] * np.sign(sigma))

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


class ComputedTorquePD:
    """Computed torque with PD feedback: tau = D0 (ddq_d - kp e - kd de) + F.

    The textbook baseline: exact linearisation on the nominal model, no robust term.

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
    _rules = {"kp": GainRule(0.0), "kd": GainRule(0.0)}

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self._rules, robot.n, gains)

    def torque(self, t, q, dq, q_d, dq_d, ddq_d) -> np.ndarray:
        """Torque command, (n,) N m."""
        return self.robot.inverse_dynamics(q, dq, ddq_d - self.gains["kp"] * (q - q_d) - self.gains["kd"] * (dq - dq_d))

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def signals(self) -> dict[str, np.ndarray]:
        """No internal signals."""
        return {}

    @property
    def diagnostics(self) -> dict:
        """No internal signals."""
        return {}
