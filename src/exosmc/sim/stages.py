"""The stages between the true plant and the controller: sensors (what the controller measures)
and actuators (what the plant receives). Each is a small object with its own state and ``reset``;
its numerical core is a function over plain arrays, so a compiled loop can call the same code.

    true plant -> Sensor.measure -> controller.torque -> Actuator.apply -> true plant
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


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


def saturate(tau: np.ndarray, limit: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """tau clipped to +-limit (N m); ``counts`` (n,) int is incremented where it clipped, in place."""
    clipped = np.abs(tau) > limit
    if clipped.any():
        counts += clipped
        return np.clip(tau, -limit, limit)
    return tau


class IdealActuator:
    """The commanded torque is applied at once and exactly, optionally clipped to a limit.

    Parameters
    ----------
    limit : None or (n,) array
        Saturation, N m; None for none.
    """

    def __init__(self, limit: np.ndarray | None = None):
        self.limit = None if limit is None else np.asarray(limit, dtype=float)
        self._saturated = np.zeros(0, dtype=int)

    def reset(self, n: int, rng=None) -> None:
        """Zero the saturation counts."""
        self._saturated = np.zeros(n, dtype=int)

    def apply(self, t: float, tau: np.ndarray) -> np.ndarray:
        """The command, clipped to the limit if there is one."""
        return tau if self.limit is None else saturate(tau, self.limit, self._saturated)

    def counters(self) -> dict:
        """``saturated_samples``: per joint, the samples whose command was clipped."""
        return {"saturated_samples": self._saturated.tolist()}

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"kind": "ideal", "torque_limit": None if self.limit is None else self.limit.tolist()}
