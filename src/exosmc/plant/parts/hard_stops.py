"""Joint hard stops: beyond Table I's limits each joint meets an end stop, a stiff spring-damper.

The stop pushes and never pulls: beyond the upper limit q_u (penetration d = q - q_u > 0),

    tau_stop = -max(0, stiffness d + damping dq),

and symmetrically below the lower limit; zero inside the limits. A joint pressed into a stop by a
torque T settles at d = T / stiffness.

Defaults, for an aluminium end stop with a rubber bumper, per joint: a 5 mm bumper of Shore A 70
rubber (E about 5 MPa) over 1 cm^2, 5 cm from the axis, is a linear spring of E A / t = 1e5 N/m, or
1e5 x 0.05^2 = 250 N m/rad at the joint; 500 N m/rad allows for a stiffer, shorter bumper. The
damping, 2 N m s/rad, is about critical (2 sqrt(k I)) for the wrist's 0.012 kg m^2 and a tenth of
it for the shoulder.

Integration: the stop's natural frequency sqrt(stiffness / D_ii) is at most sqrt(500 / 0.012) =
204 rad/s on this robot, so RK4 at 1 ms (omega h = 0.2) resolves it with one substep: a contact
run at 1 substep agrees with one at 8 to 1e-6 rad (tested). A stiffer stop needs substeps with
sqrt(stiffness / D_ii) h <= 0.2 (tested at 1e6 N m/rad on the wrist: 1 substep diverges, the
rule's 45 converge to PUSH / stiffness).

On in the "device" scenario; off in "nominal" and "paper" (the paper's plant has no stops), where
``[plant.hard_stops] enabled = true`` or ``make_plant(..., hard_stops={})`` turns them on.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from exosmc.jit import compile_kernel, ready
from exosmc.packing import pack, table
from exosmc.plant.contract import register_part
from exosmc.plant.slots import TORQUE_PART_SIGNATURE
from exosmc.schema import check_length, option, validate_options
from exosmc.simd import get, get2, put, where_positive


def hard_stop_torque(stops, q, dq, out):
    """The end stops' torque at q (n,) rad, dq (n,) rad/s, written into ``out`` (n,) N m.

    ``stops`` is the (4, n) table of :meth:`JointHardStops.table`: rows lower rad, upper rad,
    stiffness N m/rad, damping N m s/rad (stiffness 0: no stop). Or, for W runs side by side
    (:mod:`exosmc.simd`), the lane table (4, n, W) and lane arrays (n, W): each lane the same
    arithmetic. Both pushes are computed and the one that applies is selected (a stop pushes only
    when penetrated, stiffness > 0, and never pulls)."""
    for i in range(q.shape[0]):
        stiffness, damping = get2(stops, 2, i), get2(stops, 3, i)
        qi, dqi = get(q, i), get(dq, i)
        above = qi - get2(stops, 1, i)
        below = get2(stops, 0, i) - qi
        push_down = stiffness * above + damping * dqi  # beyond the upper limit, pushed back down
        push_up = stiffness * below - damping * dqi
        value = where_positive(below, where_positive(push_up, push_up, 0.0), 0.0)
        value = where_positive(above, where_positive(push_down, -push_down, 0.0), value)
        put(out, i, where_positive(stiffness, value, 0.0))


hard_stop_torque = compile_kernel(hard_stop_torque, inline="always")


def hard_stop_part(params, state, t, q, dq, out):
    """The torque-part kernel (:data:`~exosmc.plant.slots.TORQUE_PART_SIGNATURE`) of the end stops,
    with ``params`` the packed table of :meth:`JointHardStops.table`."""
    hard_stop_torque(table(params, 0), q, dq, out)


hard_stop_part = compile_kernel(hard_stop_part, TORQUE_PART_SIGNATURE)


def no_hard_stops(n: int) -> np.ndarray:
    """The (4, n) table of joints without end stops."""
    return np.zeros((4, n))


@register_part
@dataclass(frozen=True)
class JointHardStops:
    """End stops at the joint limits.

    Parameters
    ----------
    stiffness : float or (n,) array
        N m/rad, in (0, 1e6].
    damping : float or (n,) array
        N m s/rad, in [0, 1e4].
    lower, upper : None or (n,) array
        Where the stops are, rad; None: the robot's Table I limits (set when the plant is built).
    """

    part_name: ClassVar[str] = "hard_stops"
    rank: ClassVar[int] = 4

    stiffness: np.ndarray | float = option(500.0, "numbers", low=0.0, high=1e6, low_open=True, unit="N m/rad",
                                           doc="end-stop stiffness per joint (rubber bumper on aluminium)")
    damping: np.ndarray | float = option(2.0, "numbers", low=0.0, high=1e4, unit="N m s/rad",
                                         doc="end-stop damping per joint")
    lower: np.ndarray | None = option(None, "numbers", low=-10.0, high=10.0, unit="rad",
                                      doc="lower stop per joint (default: Table I)")
    upper: np.ndarray | None = option(None, "numbers", low=-10.0, high=10.0, unit="rad",
                                      doc="upper stop per joint (default: Table I)")

    def __post_init__(self):
        for name in ("stiffness", "damping", "lower", "upper"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, np.array(value, dtype=float))
        validate_options(self, "hard_stops")
        if self.lower is not None and self.upper is not None and np.any(self.lower >= self.upper):
            raise ValueError("hard_stops.lower must be below hard_stops.upper on every joint")

    @classmethod
    def scenario_fields(cls, scenario: str, n: int) -> dict | None:
        """On, with the defaults, in "device"; off in "nominal" and "paper" (the paper's plant has none)."""
        return {} if scenario == "device" else None

    @classmethod
    def build(cls, fields: dict, n: int, rng) -> "JointHardStops":
        """From checked fields; per-joint values must have n entries."""
        part = cls(**fields)
        for key in ("stiffness", "damping", "lower", "upper"):
            if getattr(part, key) is not None:
                check_length(f"hard_stops.{key}", getattr(part, key), n)
        return part

    def bind(self, robot) -> "JointHardStops":
        """These stops with the limits left unset taken from ``robot`` (Table I)."""
        lower, upper = robot.joint_limits
        return dataclasses.replace(self, lower=lower if self.lower is None else self.lower,
                                   upper=upper if self.upper is None else self.upper)

    def table(self, n: int) -> np.ndarray:
        """The (4, n) table :func:`hard_stop_torque` takes (the limits must be set: :meth:`bind`)."""
        if self.lower is None or self.upper is None:
            raise ValueError("hard_stops: the limits are not set (a plant binds them to the robot's)")
        return np.ascontiguousarray(np.array([np.broadcast_to(v, (n,)) for v in
                                              (self.lower, self.upper, self.stiffness, self.damping)]))

    def kernel_slot(self, n: int) -> tuple:
        """(kernel, params, state size): these stops in the plant's slot of the closed loop."""
        return ready(hard_stop_part), pack(self.table(n)), 1

    def joint_torque(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """The stops' torque, (n,) N m (what they add to the actuator torque)."""
        q = np.ascontiguousarray(q, dtype=float)
        out = np.empty(q.shape[0])
        hard_stop_torque(self.table(q.shape[0]), q, np.ascontiguousarray(dq, dtype=float), out)
        return out

    def scaled(self, factor: float) -> "JointHardStops":
        """The same stops: they are part of the device, not of the uncertainty."""
        return self

    def describe(self) -> dict:
        """Plain data for reports."""
        return {name: None if getattr(self, name) is None else np.asarray(getattr(self, name)).tolist()
                for name in ("stiffness", "damping", "lower", "upper")}
