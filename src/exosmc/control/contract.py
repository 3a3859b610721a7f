"""What a controller is: the minimal contract outside code relies on, optional capabilities as
protocols checked with ``isinstance``, and the registration of built-in controllers.

The minimal contract: a class with a ``name`` string, a constructor ``(robot, **gains)``,
``reset()``, and ``torque(t, q, dq, q_d, dq_d, ddq_d) -> (n,)`` N m. Optional:

- ``declared_gains`` (class attribute, a tuple of :class:`exosmc.control.gains.Gain`): the gains are
  then checked against it, in the TOML and in the constructor;
- ``display_name``, ``color`` (class attributes): how figures and tables show it;
- :class:`HasSignals`, :class:`HasCounters`, :class:`HasFunnel`, :class:`NeedsAppliedTorque`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from exosmc.checks import already_joint_vectors, finite_time, joint_vectors, register_class


@runtime_checkable
class Controller(Protocol):
    """A joint-torque controller built from the nominal robot model only."""

    name: str

    def reset(self) -> None:
        """Forget all internal state (counters, previous samples) before a new run."""

    def torque(self, t: float, q: np.ndarray, dq: np.ndarray, q_d: np.ndarray, dq_d: np.ndarray,
               ddq_d: np.ndarray) -> np.ndarray:
        """Torque command, (n,) N m, from time t s, measured q (n,) rad, dq (n,) rad/s and the
        reference q_d rad, dq_d rad/s, ddq_d rad/s^2 (each (n,))."""


@runtime_checkable
class HasSignals(Protocol):
    """Per-joint internal signals of the last torque call (e.g. eps, s), recorded at every sample."""

    def signals(self) -> dict[str, np.ndarray]:
        """Name -> (n,) array; the arrays may be overwritten by the next call."""


@runtime_checkable
class HasCounters(Protocol):
    """End-of-run counters (e.g. funnel exits), read once when a run stops."""

    def counters(self) -> dict:
        """Name -> plain number, list or None."""


@runtime_checkable
class HasFunnel(Protocol):
    """A prescribed error bound: the closed loop checks the initial error against it and records it."""

    def funnel_bound(self, t) -> np.ndarray:
        """delta phi(t), rad: (n,) for scalar t, (len(t), n) for an array of times."""


@runtime_checkable
class NeedsAppliedTorque(Protocol):
    """A law that uses the previous torque (time-delay estimation): what a device controller can
    know of it, its own previous command, or a joint torque sensor's reading where one is configured."""

    def applied_torque(self, tau: np.ndarray) -> None:
        """Called by the closed loop before each ``torque`` call with the previous torque, (n,) N m:
        the command of the previous sample, or the torque sensor's reading of the torque applied
        over it (zeros before the first sample)."""


def checked_inputs(n: int, t, q, dq, q_d, dq_d, ddq_d):
    """The arguments of ``torque`` checked before they reach compiled code (the law's kernel,
    Pinocchio): t a finite float, each vector float64 (n,) and finite.

    Raises
    ------
    ValueError
        Naming the argument (and the joints, for NaN or inf).
    """
    if type(t) is float and t - t == 0.0 and already_joint_vectors(n, (q, dq, q_d, dq_d, ddq_d)):
        return t, q, dq, q_d, dq_d, ddq_d  # the closed loop's case: nothing to convert
    return (finite_time("t", t), *joint_vectors(n, q=q, dq=dq, q_d=q_d, dq_d=dq_d, ddq_d=ddq_d))


#: Built-in controllers by name, in the order their modules registered them.
REGISTERED: dict[str, type] = {}


def register(cls: type) -> type:
    """Class decorator: make a built-in controller known by its ``name``."""
    return register_class(REGISTERED, cls, "name", "controller")
