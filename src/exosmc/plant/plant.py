"""The true plant: D(q) ddq + C(q, dq) dq + G(q) = tau + tau_p(t) - tau_f(dq)  (spec eq. 1).

D, C and G are those of the true rigid body (nominal parameters with uncertainty and the wearer's
arm); tau_f is joint friction and tau_p the external perturbation. Controllers never see this
object: they are built from the nominal :class:`exosmc.model.Robot` only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exosmc.model.robot import Robot
from exosmc.plant.friction import JointFriction
from exosmc.plant.perturbation import ExternalPerturbation
from exosmc.plant.uncertainty import ParameterUncertainty
from exosmc.plant.wearer import WearerArm


@dataclass(frozen=True)
class Plant:
    """True dynamics of the exoskeleton with its wearer.

    Attributes
    ----------
    robot : Robot
        The true rigid body (after uncertainty and the wearer's arm).
    friction : JointFriction or None
    perturbation : ExternalPerturbation or None
    scenario : str
        Name of the scenario it was made from, for reports.
    parts : dict
        The parts it was made from (uncertainty, wearer, friction, perturbation), for reports.
    """

    robot: Robot
    friction: JointFriction | None = None
    perturbation: ExternalPerturbation | None = None
    scenario: str = "custom"
    parts: dict = field(default_factory=dict, compare=False)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.robot.n

    def external_torque(self, t: float) -> np.ndarray:
        """tau_p(t), (n,) N m (zero when there is no perturbation)."""
        return np.zeros(self.n) if self.perturbation is None else self.perturbation(t)

    def friction_torque(self, dq: np.ndarray) -> np.ndarray:
        """tau_f(dq), (n,) N m (zero when there is no friction)."""
        return np.zeros(self.n) if self.friction is None else self.friction.torque(dq)

    def acceleration(self, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """ddq of the true plant, (n,) rad/s^2, for actuator torque tau (n,) N m at time t s."""
        if self.perturbation is not None:
            tau = tau + self.perturbation(t)
        return self.forced_acceleration(q, dq, tau)

    def forced_acceleration(self, q: np.ndarray, dq: np.ndarray, tau_total: np.ndarray) -> np.ndarray:
        """ddq for a given total joint torque tau + tau_p (n,) N m; friction is applied here.

        With :meth:`external_torques` sampled in advance, this lets the closed loop integrate
        without evaluating tau_p inside each Runge-Kutta stage.
        """
        if self.friction is not None:
            tau_total = tau_total - self.friction.torque(dq)
        return self.robot.forward_dynamics(q, dq, tau_total)

    def external_torques(self, times: np.ndarray) -> np.ndarray | None:
        """tau_p at each of ``times`` s, (m, n) N m, or None when there is no perturbation."""
        return None if self.perturbation is None else self.perturbation.sample(times)

    def lumped_uncertainty(self, nominal: Robot, t: float, q, dq, tau) -> np.ndarray:
        """N of spec eq. (2): ddq_true - D0^-1 (tau - F0), (n,) rad/s^2, as the controller sees it."""
        return self.acceleration(t, q, dq, tau) - nominal.forward_dynamics(q, dq, tau)

    def describe(self) -> dict:
        """Plain-data description of the scenario, for summaries and reports."""
        out = {"scenario": self.scenario, "true_total_mass_kg": self.robot.total_mass}
        for name, part in self.parts.items():
            out[name] = None if part is None else _plain(part)
        return out


def _plain(part) -> dict:
    out = {}
    for name in part.__dataclass_fields__:
        value = getattr(part, name)
        if isinstance(value, np.random.Generator):
            continue
        out[name] = value.tolist() if isinstance(value, np.ndarray) else value
    if isinstance(part, WearerArm):
        out["arm_mass_kg"] = part.total_mass()
    return out


__all__ = ["ExternalPerturbation", "JointFriction", "ParameterUncertainty", "Plant", "WearerArm"]
