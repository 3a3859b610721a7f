"""The protocol every controller follows, so that the closed loop can run any of them."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """A joint-torque controller built from the nominal robot model only.

    Attributes
    ----------
    name : str
        Short name, as on the command line (``"ppf-ftsmc"``).
    gains : dict of str to (n,) ndarray
        The gains in use.
    """

    name: str
    gains: dict

    def torque(self, t: float, q: np.ndarray, dq: np.ndarray, q_d: np.ndarray, dq_d: np.ndarray,
               ddq_d: np.ndarray) -> np.ndarray:
        """Torque command, (n,) N m, from time t s, state q (n,) rad, dq (n,) rad/s and the
        reference q_d rad, dq_d rad/s, ddq_d rad/s^2 (each (n,))."""

    def reset(self) -> None:
        """Forget all internal state (counters, previous samples) before a new run."""

    def signals(self) -> dict[str, np.ndarray]:
        """The per-joint internal signals of the last torque call (e.g. eps, s, phi), for recording."""

    @property
    def diagnostics(self) -> dict:
        """Last internal signals and counters since reset (funnel exits, saturation)."""
