"""Monitors: checks run after every sample that may stop a run, each returning a :class:`Stop`
(a status, a message, when and which joints) or None to go on."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class Stop:
    """Why a run stopped early.

    Attributes
    ----------
    status : str
        ``"diverged"``, or a monitor's own stop reason.
    message : str
    time : float
        s, the sample at which it was detected.
    joints : tuple of int
        1-based joints at fault.
    """

    status: str
    message: str
    time: float
    joints: tuple = ()


@runtime_checkable
class Monitor(Protocol):
    """A check of the state and the applied torque after each sample."""

    def reset(self) -> None:
        """Forget all state before a run."""

    def check_torque(self, t: float, tau: np.ndarray) -> Stop | None:
        """Look at the torque the controller commands at t s, (n,) N m."""

    def check_state(self, t: float, q: np.ndarray, dq: np.ndarray) -> Stop | None:
        """Look at the true state reached at t s."""


def first_bad(values_ok: np.ndarray) -> list[int]:
    """1-based indices where ``values_ok`` is false."""
    return (np.flatnonzero(~values_ok) + 1).tolist()


class DivergenceMonitor:
    """Stops a run whose torque becomes non-finite or whose state becomes non-finite or faster
    than ``max_speed`` rad/s.

    One cheap test per sample (a dot product); the joints are named only when it fails.
    """

    def __init__(self, max_speed: float, controller: str = "?"):
        self.max_speed = float(max_speed)
        self.controller = controller

    def reset(self) -> None:
        """Stateless."""

    def check_torque(self, t: float, tau: np.ndarray) -> Stop | None:
        """A non-finite torque stops the run."""
        if np.isfinite(tau @ tau) or np.all(np.isfinite(tau)):
            return None
        bad = first_bad(np.isfinite(tau))
        return Stop("diverged", f"{self.controller} returned a non-finite torque at t = {t:.4f} s, joint(s) {bad}",
                    t, tuple(bad))

    def check_state(self, t: float, q: np.ndarray, dq: np.ndarray) -> Stop | None:
        """A non-finite or too fast state stops the run."""
        if dq @ dq < self.max_speed**2 and np.isfinite(q @ q):
            return None
        bad = first_bad(np.isfinite(q) & (np.abs(dq) < self.max_speed))
        return Stop("diverged", f"the state diverged at t = {t:.4f} s: joint(s) {bad} non-finite or faster than "
                    f"{self.max_speed:g} rad/s (controller {self.controller})", t, tuple(bad))
