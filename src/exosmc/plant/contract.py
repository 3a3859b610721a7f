"""What a plant part is, and the names every part shares.

The true plant is the nominal robot plus a list of parts of two kinds:

- :class:`ParameterPart`: changes the rigid-body parameters (parameter error, the wearer's arm);
- :class:`TorquePart`: adds a joint torque (friction, the external perturbation tau_p). A part
  whose torque depends on time only is also a :class:`TimeTorquePart`, which the plant step
  forms a block of samples at a time instead of at every Runge-Kutta stage.

A part is a frozen dataclass whose options are :func:`exosmc.schema.option` fields (that gives the
TOML table ``[plant.<part_name>]``), with the class attributes ``part_name`` and ``rank`` (its
place in reports), and the methods ``scenario_fields(scenario, n)`` (classmethod: its fields in a
named scenario, None when off), ``build(fields, n, rng)`` (classmethod), ``scaled(factor)`` and
``describe()``. It registers itself with :func:`register_part`; a new part is one file in
:mod:`exosmc.plant.parts`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from exosmc.checks import register_class
from exosmc.model.parameters import RobotParameters

#: Named scenarios (see :mod:`exosmc.plant.scenarios`).
SCENARIOS = ("nominal", "paper", "device")
#: The scenarios whose plant is the paper's ("device" adds the end stops and, outside the plant,
#: the device's sensors, drives and safety monitor).
PAPER_PLANT = ("paper", "device")
#: Seed of the plant's generator when none is given.
DEFAULT_SEED = 2023
#: In the "paper" scenario every part tapers by joint, shoulder to wrist.
PAPER_JOINT_TAPER = (1.0, 1.0, 0.6, 0.6, 0.25, 0.1, 0.1)


def paper_sized(peak: float, n: int) -> list[float]:
    """``peak`` tapered by :data:`PAPER_JOINT_TAPER` over n joints, rounded to 1e-6."""
    return np.round(peak * np.asarray(PAPER_JOINT_TAPER[:n]), 6).tolist()


@runtime_checkable
class ParameterPart(Protocol):
    """A part that changes the true rigid-body parameters."""

    def apply(self, params: RobotParameters) -> RobotParameters:
        """New parameters with this part applied; ``params`` is unchanged."""


@runtime_checkable
class TorquePart(Protocol):
    """A part that adds a joint torque to the actuator torque."""

    def joint_torque(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Torque added at the joints at time t s in state q rad, dq rad/s, (n,) N m."""


@runtime_checkable
class TimeTorquePart(Protocol):
    """A torque part that depends on time only, so it can be sampled ahead of a run."""

    def joint_torque(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """As :meth:`TorquePart.joint_torque`; q and dq are ignored."""

    def sample(self, times: np.ndarray) -> np.ndarray:
        """The torque at each of ``times`` s, (m, n) N m."""


#: Part classes by ``part_name``, in registration order.
PART_TYPES: dict[str, type] = {}


def register_part(cls: type) -> type:
    """Class decorator: make a plant part known by its ``part_name``."""
    return register_class(PART_TYPES, cls, "part_name", "plant part")
