"""Joint friction of the real actuators (harmonic drives): viscous plus smoothed Coulomb."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from exosmc.plant.contract import paper_sized, register_part
from exosmc.schema import check_length, validate_options, option


@register_part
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

    part_name: ClassVar[str] = "friction"
    rank: ClassVar[int] = 2

    viscous: np.ndarray | float = option(0.0, "numbers", low=0.0, high=10.0, unit="N m s/rad",
                                         doc="viscous friction per joint")
    coulomb: np.ndarray | float = option(0.0, "numbers", low=0.0, high=10.0, unit="N m",
                                         doc="Coulomb friction per joint")
    smoothing_velocity: float = option(0.01, "number", low=0.0, high=1.0, low_open=True, unit="rad/s",
                                       doc="tanh smoothing of the Coulomb term")

    def __post_init__(self):
        object.__setattr__(self, "viscous", np.array(self.viscous, dtype=float))
        object.__setattr__(self, "coulomb", np.array(self.coulomb, dtype=float))
        validate_options(self, "friction")

    @classmethod
    def scenario_fields(cls, scenario: str, n: int) -> dict | None:
        """Harmonic-drive friction in "paper": viscous 0.5 .. 0.05 N m s/rad, Coulomb 0.8 .. 0.08 N m."""
        if scenario != "paper":
            return None
        return {"viscous": paper_sized(0.5, n), "coulomb": paper_sized(0.8, n), "smoothing_velocity": 0.01}

    @classmethod
    def build(cls, fields: dict, n: int, rng) -> "JointFriction":
        """From checked fields; per-joint values must have n entries."""
        part = cls(**fields)
        for key in ("viscous", "coulomb"):
            check_length(f"friction.{key}", getattr(part, key), n)
        return part

    def torque(self, dq: np.ndarray) -> np.ndarray:
        """Friction torque opposing the motion, (n,) N m (subtracted from the actuator torque)."""
        return self.viscous * dq + self.coulomb * np.tanh(dq / self.smoothing_velocity)

    def joint_torque(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """-tau_f(dq), (n,) N m: what friction adds to the actuator torque."""
        return -self.torque(dq)

    def scaled(self, factor: float) -> "JointFriction":
        """Friction factor times as large."""
        return JointFriction(self.viscous * factor, self.coulomb * factor, self.smoothing_velocity)

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"viscous": self.viscous.tolist(), "coulomb": self.coulomb.tolist(),
                "smoothing_velocity": self.smoothing_velocity}
