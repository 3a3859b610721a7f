"""The true plant: D(q) ddq + C(q, dq) dq + G(q) = tau + sum of torque parts  (spec eq. 1).

D, C and G are those of the true rigid body: the nominal parameters with every parameter part
applied (uncertainty, the wearer's arm); the torque parts add tau_p(t) and -tau_f(dq). Controllers
never see this object: they are built from the nominal :class:`exosmc.model.Robot` only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from exosmc.checks import finite_time, joint_vectors
from exosmc.model.robot import Robot
from exosmc.plant.contract import ParameterPart, TimeTorquePart, TorquePart
from exosmc.packing import pack
from exosmc.plant.adapters import torque_part_adapter
from exosmc.plant.kernels import PlantKernel, no_perturbation, pack_perturbation
from exosmc.plant.parts.perturbation import ExternalPerturbation
from exosmc.plant.registry import part_types
from exosmc.plant.slots import TORQUE_PARTS


@dataclass(frozen=True)
class Plant:
    """True dynamics of the exoskeleton with its wearer.

    Attributes
    ----------
    robot : Robot
        The true rigid body (after the parameter parts).
    parts : dict of str to part
        The parts in force, by ``part_name``, in registry order (a part that is off is absent).
    scenario : str
        Name of the scenario it was made from, for reports.
    """

    robot: Robot
    parts: dict = field(default_factory=dict, compare=False)
    scenario: str = "custom"

    @classmethod
    def from_parts(cls, nominal: Robot, parts: dict, scenario: str = "custom") -> "Plant":
        """The nominal robot with ``parts`` (name -> part, applied in the given order)."""
        params = nominal.params
        # a part placed relative to the robot (the end stops at its limits) is bound to it first
        parts = {name: part.bind(nominal) if hasattr(part, "bind") else part for name, part in parts.items()}
        for part in parts.values():
            if isinstance(part, ParameterPart):
                params = part.apply(params)
        robot = nominal if params is nominal.params else nominal.with_parameters(params)
        return cls(robot=robot, parts=dict(parts), scenario=scenario)

    def __post_init__(self):
        # Time-only torques first, then those of the state, so u = (tau + tau_p) - tau_f.
        torque = [p for p in self.parts.values() if isinstance(p, TorquePart)]
        object.__setattr__(self, "_time_parts", tuple(p for p in torque if isinstance(p, TimeTorquePart)))
        # bound methods, looked up once: forced_acceleration runs at every Runge-Kutta stage
        object.__setattr__(self, "_state_torques",
                           tuple(p.joint_torque for p in torque if not isinstance(p, TimeTorquePart)))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.robot.n

    def part(self, name: str):
        """The part called ``name``, or None when it is off."""
        return self.parts.get(name)

    def external_torque(self, t: float) -> np.ndarray:
        """The time-only torques at t s (tau_p), (n,) N m; zeros when there are none."""
        total = np.zeros(self.n)
        for part in self._time_parts:
            total = total + part.joint_torque(t, None, None)
        return total

    def external_torques(self, times: np.ndarray) -> np.ndarray | None:
        """The time-only torques at each of ``times`` s, (m, n) N m, or None when there are none."""
        if not self._time_parts:
            return None
        total = self._time_parts[0].sample(times)
        for part in self._time_parts[1:]:
            total = total + part.sample(times)
        return total

    def acceleration(self, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """ddq of the true plant, (n,) rad/s^2, for actuator torque tau (n,) N m at time t s."""
        t = finite_time("t", t)
        q, dq, tau = joint_vectors(self.n, q=q, dq=dq, tau=tau)
        for part in self._time_parts:
            tau = tau + part.joint_torque(t, q, dq)
        return self.forced_acceleration(q, dq, tau)

    def forced_acceleration(self, q: np.ndarray, dq: np.ndarray, tau_total: np.ndarray) -> np.ndarray:
        """ddq for a given actuator torque plus the time-only torques, (n,) N m; the state-dependent
        parts (friction) are added here."""
        return self.forced_acceleration_unchecked(*joint_vectors(self.n, q=q, dq=dq, tau_total=tau_total))

    def forced_acceleration_unchecked(self, q: np.ndarray, dq: np.ndarray, tau_total: np.ndarray) -> np.ndarray:
        """:meth:`forced_acceleration` for arrays already checked (the Runge-Kutta stages of a plant step,
        whose state the loop's divergence monitor checks after every sample)."""
        for joint_torque in self._state_torques:
            tau_total = tau_total + joint_torque(0.0, q, dq)
        return self.robot.forward_dynamics_unchecked(q, dq, tau_total)

    def with_load(self, times: np.ndarray, amplitudes: np.ndarray) -> "Plant":
        """This plant with steps of load added to tau_p: at each of ``times`` (P,) s, the joint
        torque steps by that row of ``amplitudes`` (P, n) N m (the sudden loads of
        :mod:`exosmc.sim.faults`; the plant's scale does not shrink them)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        if times.size == 0:
            return self
        tau_p = self.parts.get("perturbation")
        if tau_p is None or not tau_p.scale > 0.0:
            tau_p = ExternalPerturbation(n=self.n, step_time=times, step_amplitude=amplitudes)
        else:
            tau_p = tau_p.with_steps(times, amplitudes)
        return dataclasses.replace(self, parts={**self.parts, "perturbation": tau_p})

    def _torque_parts(self) -> list:
        """The torque parts of the plant's slot: every torque part but tau_p (a block of the plant
        step), in the plant's order."""
        return [(name, part) for name, part in self.parts.items()
                if isinstance(part, TorquePart) and not isinstance(part, ExternalPerturbation)]

    def kernel_blocker(self) -> str | None:
        """Why this plant cannot run in the compiled loop (a torque part without a kernel, or more
        than the loop's places for them), or None when it can."""
        parts = self._torque_parts()
        for name, part in parts:
            if not callable(getattr(part, "kernel_slot", None)):
                return f"plant part {name!r} ({type(part).__name__}) has no compiled kernel"
        if len(parts) > TORQUE_PARTS:
            return f"the plant has {len(parts)} torque parts; the compiled loop takes at most {TORQUE_PARTS}"
        return None

    def kernel(self) -> PlantKernel:
        """The plant's slot of the closed loop: the true rigid body, its torque parts (a part without
        a kernel through its Python adapter, for the reference mode) and tau_p's tables."""
        n = self.n
        parts = []
        for _, part in self._torque_parts():
            slot = getattr(part, "kernel_slot", None)
            parts.append(slot(n) if callable(slot) else (torque_part_adapter(part, n), pack(0.0), 1))
        tau_p = next((p for p in self.parts.values() if isinstance(p, ExternalPerturbation)), None)
        tables = no_perturbation(n) if tau_p is None else tau_p.tables()
        return PlantKernel(model=self.robot.tables, parts=tuple(parts), perturbation=pack_perturbation(*tables))

    def lumped_uncertainty(self, nominal: Robot, t: float, q, dq, tau) -> np.ndarray:
        """N of spec eq. (2): ddq_true - D0^-1 (tau - F0), (n,) rad/s^2, as the controller sees it."""
        return self.acceleration(t, q, dq, tau) - nominal.forward_dynamics(q, dq, tau)

    def describe(self) -> dict:
        """Plain-data description: scenario, true mass, and every registered part (None when off)."""
        out = {"scenario": self.scenario, "true_total_mass_kg": self.robot.total_mass}
        for name in part_types():
            part = self.parts.get(name)
            out[name] = None if part is None else part.describe()
        return out
