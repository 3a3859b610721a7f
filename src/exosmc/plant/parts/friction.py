"""Joint friction of the real actuators (harmonic drives): viscous plus smoothed Coulomb."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from exosmc.jit import compile_kernel, ready
from exosmc.packing import pack, table
from exosmc.plant.contract import PAPER_PLANT, paper_sized, register_part
from exosmc.plant.slots import TORQUE_PART_SIGNATURE
from exosmc.schema import check_length, validate_options, option
from exosmc.elementary import hyperbolic_tangent
from exosmc.simd import get, get2, put


def friction_torque(friction, dq, out):
    """tau_f = viscous dq + coulomb tanh(dq / smoothing_velocity), (n,) N m, written into ``out``.

    ``friction`` is the (3, n) table of :meth:`JointFriction.table`: rows viscous N m s/rad, coulomb
    N m, smoothing_velocity rad/s; dq (n,) rad/s. Or, for W runs side by side (:mod:`exosmc.simd`),
    the lane table (3, n, W) and lane arrays (n, W): each lane the same arithmetic."""
    for i in range(dq.shape[0]):
        v = get(dq, i)
        put(out, i, get2(friction, 0, i) * v + get2(friction, 1, i) * hyperbolic_tangent(v / get2(friction, 2, i)))


friction_torque = compile_kernel(friction_torque, inline="always")


def friction_lanes(friction, dq, out):
    """-tau_f(dq), the torque the part adds: ``friction`` the (3, n) table or its lane table (3, n, W)
    (:func:`friction_torque`). The body of the part's kernel, and the plant step's lane form of it."""
    friction_torque(friction, dq, out)
    for i in range(dq.shape[0]):
        put(out, i, -get(out, i))


friction_lanes = compile_kernel(friction_lanes, inline="always")


def friction_part(params, state, t, q, dq, out):
    """The torque-part kernel (:data:`~exosmc.plant.slots.TORQUE_PART_SIGNATURE`): -tau_f(dq), with
    ``params`` the packed table of :meth:`JointFriction.table`."""
    friction_lanes(table(params, 0), dq, out)


friction_part = compile_kernel(friction_part, TORQUE_PART_SIGNATURE)


def no_friction(n: int) -> np.ndarray:
    """The (3, n) table of a frictionless joint (zero torque at any speed)."""
    table = np.zeros((3, n))
    table[2] = 1.0
    return table


@register_part
@dataclass(frozen=True)
class JointFriction:
    """tau_f(dq) = viscous * dq + coulomb * tanh(dq / smoothing_velocity), (n,) N m.

    Parameters
    ----------
    viscous : float or (n,) array
        N m s/rad, in [0, 10].
    coulomb : float or (n,) array
        N m, in [0, 10].
    smoothing_velocity : float
        rad/s, in (0, 1]; tanh instead of sign keeps the plant an ODE with a Lipschitz right side.
    """

    part_name: ClassVar[str] = "friction"
    rank: ClassVar[int] = 2

    viscous: np.ndarray | float = option(0.0, "numbers", low=0.0, high=10.0, unit="N m s/rad",
                                         doc="viscous friction per joint")
    coulomb: np.ndarray | float = option(0.0, "numbers", low=0.0, high=10.0, unit="N m",
                                         doc="Coulomb friction per joint")
    smoothing_velocity: float = option(0.01, "number", low=0.0, high=1.0, low_open=True, unit="rad/s",
                                       doc="tanh smoothing of the Coulomb term")

    def __post_init__(self):
        object.__setattr__(self, "viscous", np.array(self.viscous, dtype=float))
        object.__setattr__(self, "coulomb", np.array(self.coulomb, dtype=float))
        validate_options(self, "friction")
        object.__setattr__(self, "_tables", {})  # n -> table, made once

    @classmethod
    def scenario_fields(cls, scenario: str, n: int) -> dict | None:
        """Harmonic-drive friction in "paper": viscous 0.5 .. 0.05 N m s/rad, Coulomb 0.8 .. 0.08 N m."""
        if scenario not in PAPER_PLANT:
            return None
        return {"viscous": paper_sized(0.5, n), "coulomb": paper_sized(0.8, n), "smoothing_velocity": 0.01}

    @classmethod
    def build(cls, fields: dict, n: int, rng) -> "JointFriction":
        """From checked fields; per-joint values must have n entries."""
        part = cls(**fields)
        for key in ("viscous", "coulomb"):
            check_length(f"friction.{key}", getattr(part, key), n)
        return part

    def table(self, n: int) -> np.ndarray:
        """The (3, n) table :func:`friction_torque` takes: viscous, coulomb, smoothing_velocity (read-only)."""
        table = self._tables.get(n)
        if table is None:
            table = np.ascontiguousarray(np.array([np.broadcast_to(self.viscous, (n,)),
                                                   np.broadcast_to(self.coulomb, (n,)),
                                                   np.full(n, float(self.smoothing_velocity))]))
            table.setflags(write=False)
            self._tables[n] = table
        return table

    def kernel_slot(self, n: int) -> tuple:
        """(kernel, params, state size): this part in the plant's slot of the closed loop."""
        return ready(friction_part), pack(self.table(n)), 1

    def torque(self, dq: np.ndarray) -> np.ndarray:
        """Friction torque opposing the motion, (n,) N m (subtracted from the actuator torque)."""
        dq = np.ascontiguousarray(dq, dtype=float)
        out = np.empty(dq.shape[0])
        friction_torque(self.table(dq.shape[0]), dq, out)
        return out

    def joint_torque(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """-tau_f(dq), (n,) N m: what friction adds to the actuator torque."""
        return -self.torque(dq)

    def scaled(self, factor: float) -> "JointFriction":
        """Friction factor times as large."""
        return JointFriction(self.viscous * factor, self.coulomb * factor, self.smoothing_velocity)

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"viscous": self.viscous.tolist(), "coulomb": self.coulomb.tolist(),
                "smoothing_velocity": self.smoothing_velocity}
