"""The components between the true plant and the controller: sensors (what the controller measures)
and actuators (what the plant receives).

A built-in component packs its slot of the closed loop (a kernel, its parameters and a fresh state,
:mod:`exosmc.sim.slots`); an outside one may instead implement the Python contracts below
(:class:`Sensor`, :class:`Actuator`), and then runs through an adapter in the loop's reference
mode (:mod:`exosmc.sim.adapters`).

    true plant -> sensor -> controller -> actuator -> true plant
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from exosmc.sim.actuators import TABLE_ROWS, drive_slot, saturation_counts
from exosmc.sim.faults import no_faults
from exosmc.sim.sensors import ideal_slot


@runtime_checkable
class Sensor(Protocol):
    """Turns the true joint state into what the controller sees."""

    def reset(self, n: int, rng: np.random.Generator | None) -> None:
        """Forget all state before a run of n joints; draw any noise from ``rng``."""

    def measure(self, t: float, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q_measured rad, dq_measured rad/s), each (n,), from the true state at time t s."""


@runtime_checkable
class Actuator(Protocol):
    """Turns the commanded torque into the torque applied to the plant over the next sample."""

    def reset(self, n: int, rng: np.random.Generator | None) -> None:
        """Forget all state before a run of n joints."""

    def apply(self, t: float, tau: np.ndarray) -> np.ndarray:
        """Applied torque, (n,) N m, held over [t, t + dt), for the command tau (n,) N m."""

    def counters(self) -> dict:
        """End-of-run counters (plain data)."""


class IdealSensor:
    """The controller sees the true q and dq (and, asking for the previous torque, its command)."""

    def slot(self, run) -> tuple:
        """(kernel, params, state) of the sensor slot (see :meth:`exosmc.sim.EncoderSensor.slot`)."""
        return ideal_slot(run.n)

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"kind": "ideal"}


class IdealActuator:
    """The commanded torque is applied at once and exactly, optionally clipped to a limit.

    Parameters
    ----------
    limit : None or (n,) array
        Saturation, N m; None for none.
    """

    def __init__(self, limit: np.ndarray | None = None):
        self.limit = None if limit is None else np.ascontiguousarray(limit, dtype=float)

    def slot(self, run) -> tuple:
        """(kernel, params, state) of the actuator slot: the device actuator's kernel with nothing
        but the saturation."""
        n = run.n
        return drive_slot(np.zeros((len(TABLE_ROWS), n)), np.zeros(1), no_faults(), self.limit, n, 0)

    def counters_of(self, state: np.ndarray, n: int) -> dict:
        """``saturated_samples``: per joint, the samples whose command was clipped."""
        return saturation_counts(state, n)

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"kind": "ideal", "torque_limit": None if self.limit is None else self.limit.tolist()}
