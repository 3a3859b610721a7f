"""Monitors: checks run after every sample that may stop a run, each returning a :class:`Stop`
(a status, a message, when and which joints) or None to go on."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from exosmc.jit import compile_kernel


def torque_finite(tau) -> bool:
    """Whether every entry of tau (n,) N m is finite (the divergence monitor's torque test)."""
    for i in range(tau.shape[0]):
        if not tau[i] - tau[i] == 0.0:  # NaN and +-inf give NaN
            return False
    return True


def state_within(q, dq, max_speed) -> bool:
    """Whether q (n,) rad is finite and every |dq| (n,) rad/s is below ``max_speed`` (the divergence
    monitor's state test; a NaN speed fails it)."""
    for i in range(q.shape[0]):
        if not (q[i] - q[i] == 0.0 and abs(dq[i]) < max_speed):
            return False
    return True


torque_finite = compile_kernel(torque_finite, inline="always")
state_within = compile_kernel(state_within, inline="always")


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

    One cheap test per sample (:func:`torque_finite`, :func:`state_within`, which the compiled
    loop calls too); the joints are named only when it fails.
    """

    def __init__(self, max_speed: float, controller: str = "?"):
        self.max_speed = float(max_speed)
        self.controller = controller

    def reset(self) -> None:
        """Stateless."""

    def check_torque(self, t: float, tau: np.ndarray) -> Stop | None:
        """A non-finite torque stops the run."""
        if torque_finite(tau):
            return None
        bad = first_bad(np.isfinite(tau))
        return Stop("diverged", f"{self.controller} returned a non-finite torque at t = {t:.4f} s, joint(s) {bad}",
                    t, tuple(bad))

    def check_state(self, t: float, q: np.ndarray, dq: np.ndarray) -> Stop | None:
        """A non-finite or too fast state stops the run."""
        if state_within(q, dq, self.max_speed):
            return None
        bad = first_bad(np.isfinite(q) & (np.abs(dq) < self.max_speed))
        return Stop("diverged", f"the state diverged at t = {t:.4f} s: joint(s) {bad} non-finite or faster than "
                    f"{self.max_speed:g} rad/s (controller {self.controller})", t, tuple(bad))
