"""Joint friction of the real actuators (harmonic drives): viscous plus smoothed Coulomb."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exosmc.checks import check_range


@dataclass(frozen=True)
class JointFriction:
    """tau_f(dq) = viscous * dq + coulomb * tanh(dq / smoothing_velocity), (n,) N m.

    Parameters
    ----------
    viscous : float or (n,) array
        N m s/rad, in [0, 10].
    coulomb : float or (n,) array
        N m, in [0, 10].
    smoothing_velocity : float
        rad/s, in (0, 1]; tanh instead of sign keeps the plant an ODE with a Lipschitz right side.
    """

    viscous: np.ndarray | float = 0.0
    coulomb: np.ndarray | float = 0.0
    smoothing_velocity: float = 0.01

    def __post_init__(self):
        object.__setattr__(self, "viscous", np.array(self.viscous, dtype=float))
        object.__setattr__(self, "coulomb", np.array(self.coulomb, dtype=float))
        check_range("friction.viscous", self.viscous, 0.0, 10.0)
        check_range("friction.coulomb", self.coulomb, 0.0, 10.0)
        check_range("friction.smoothing_velocity", self.smoothing_velocity, 0.0, 1.0, low_open=True)

    def torque(self, dq: np.ndarray) -> np.ndarray:
        """Friction torque opposing the motion, (n,) N m (subtracted from the actuator torque)."""
        return self.viscous * dq + self.coulomb * np.tanh(dq / self.smoothing_velocity)

    def scaled(self, factor: float) -> "JointFriction":
        """Friction factor times as large."""
        return JointFriction(self.viscous * factor, self.coulomb * factor, self.smoothing_velocity)
