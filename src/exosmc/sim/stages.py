"""The stages between the true plant and the controller: sensors (what the controller measures)
and actuators (what the plant receives). Each is a small object with its own state and ``reset``;
its numerical core is a function over plain arrays, so a compiled loop can call the same code.

    true plant -> Sensor.measure -> controller.torque -> Actuator.apply -> true plant
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from exosmc.sim.actuators import actuate_kernel, ideal_arrays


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
    """The controller sees the true q and dq."""

    def reset(self, n: int, rng=None) -> None:
        """Stateless."""

    def measure(self, t: float, q: np.ndarray, dq: np.ndarray):
        """The true state, unchanged."""
        return q, dq

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"kind": "ideal"}


class IdealActuator:
    """The commanded torque is applied at once and exactly, optionally clipped to a limit.

    Parameters
    ----------
    limit : None or (n,) array
        Saturation, N m; None for none.

    Attributes
    ----------
    saturated : (n,) int64
        Per joint, the samples whose command was clipped since :meth:`reset`.
    """

    def __init__(self, limit: np.ndarray | None = None):
        self.limit = None if limit is None else np.ascontiguousarray(limit, dtype=float)
        self.saturated = np.zeros(0, dtype=np.int64)

    def reset(self, n: int, rng=None) -> None:
        """Zero the saturation counts."""
        self.saturated = np.zeros(n, dtype=np.int64)
        self._arrays, self._stages = ideal_arrays(n), np.zeros((1, 3, n))

    def apply(self, t: float, tau: np.ndarray) -> np.ndarray:
        """The command, clipped to the limit if there is one (the device actuator's kernel with
        nothing but the saturation, as the compiled loop runs it)."""
        if self.limit is None:
            return tau
        table, jitter, faults, state = self._arrays
        out = np.empty(tau.shape[0])
        actuate_kernel(table, jitter, faults, 0, float(t), state, np.ascontiguousarray(tau, dtype=float), self.limit,
                       self.saturated, 1.0, 1, self._stages, out)
        return out

    def counters(self) -> dict:
        """``saturated_samples``: per joint, the samples whose command was clipped."""
        return {"saturated_samples": self.saturated.tolist()}

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"kind": "ideal", "torque_limit": None if self.limit is None else self.limit.tolist()}
