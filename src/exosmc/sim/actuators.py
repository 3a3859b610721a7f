"""Joint actuators of the real device: a computation delay, a rate limit, saturation, a first-order
torque loop and timing jitter, between the controller's command and the torque on the plant.

One kernel, :func:`actuate_kernel`, is the actuator of both loops. It turns the command of sample k
into the torque at every Runge-Kutta stage of the sample (the torque loop moves within a sample),
which the plant step integrates, and the torque applied on average over the sample (what is
recorded and what time-delay-estimation laws receive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exosmc.jit import compile_kernel, ready
from exosmc.packing import matrix, pack, table
from exosmc.schema import OptionError, option, validate_options
from exosmc.sim.faults import drive_fault
from exosmc.sim.slots import ACTUATOR_SIGNATURE

#: Rows of the actuator table.
TABLE_ROWS = ("rate_limit", "time_constant", "jitter")


def actuate_kernel(table, jitter, faults, k, t, state, command, limit, saturated, dt, stage_out, applied_out):
    """Sample k's actuator (time t s): ``stage_out`` (substeps, 3, n) N m at each substep's start,
    middle and end, and ``applied_out`` (n,) N m, their average over the sample (Simpson's weights
    per substep; exactly the target when the torque is held).

    table : (3, n): rate limit N m/s (0: none), torque-loop time constant s (0: none), jitter s
    (0: none). jitter : (m,) uniform draws in [0, 1) (a single 0 when off). faults : (F, 5) the
    drive faults (:func:`exosmc.sim.faults.fault_table`). state : (d + 3, n): a ring of the last
    d + 1 commands (d = the delay in samples), the last target, the loop's torque at the start of
    the sample. limit : (n,) N m (inf: none); saturated : (n,) clip counts (floats).

    The command of sample k - d (the first command before d samples) is rate-limited to +-rate dt
    from the last target and saturated; the update lands round(u_k jitter / h) substeps late
    (h = dt / substeps: the lateness uniform in [0, jitter] to the nearest substep), the last target
    holding before; the loop's torque tau follows its target as tau' = (target - tau) / T, solved
    exactly at every stage time. The drives start settled at the first sample's target (no ramp
    from zero, no lag, no lateness at k = 0). A drive fault makes the joint receive factor x tau +
    spike (:func:`exosmc.sim.faults.drive_fault`); the loop itself goes on unaware.
    """
    n = command.shape[0]
    substeps = stage_out.shape[0]
    delay = state.shape[0] - 3
    slot = k % (delay + 1)
    for i in range(n):
        state[slot, i] = command[i]
    h = dt / substeps
    late = 0
    spread = table[2, 0]
    if spread > 0.0 and k > 0:
        late = min(substeps, int(math.floor(jitter[k] * spread / h + 0.5)))
    source = (k - delay if k >= delay else 0) % (delay + 1)  # before d samples: the first command
    faulty = faults.shape[0] > 0
    for i in range(n):
        value = state[source, i]
        previous = state[delay + 1, i]
        rate = table[0, i]
        if rate > 0.0 and k > 0:
            step = rate * dt
            value = min(max(value, previous - step), previous + step)
        if value > limit[i]:
            value = limit[i]
            saturated[i] += 1.0
        elif value < -limit[i]:
            value = -limit[i]
            saturated[i] += 1.0
        constant = table[1, i]
        lagging = constant > 0.0 and k > 0
        torque = state[delay + 2, i] if lagging else value
        # the lag's decay over half a substep and a whole one, the same at every substep
        # (exp(-0 / T) = 1 at a substep's start)
        half = math.exp(-(0.5 * h) / constant) if lagging else 1.0
        whole = math.exp(-h / constant) if lagging else 1.0
        total = 0.0
        for j in range(substeps):
            target = previous if j < late else value
            for m in range(3):
                if lagging:
                    decay = 1.0 if m == 0 else (half if m == 1 else whole)
                    stage = target + (torque - target) * decay
                else:
                    stage = target
                stage_out[j, m, i] = stage
            total += (stage_out[j, 0, i] + 4.0 * stage_out[j, 1, i] + stage_out[j, 2, i]) / 6.0
            torque = stage_out[j, 2, i]
        applied_out[i] = value if (late == 0 and not lagging) else total / substeps
        state[delay + 1, i] = value
        state[delay + 2, i] = torque
        if faulty:
            factor, spike = drive_fault(faults, t, i)
            for j in range(substeps):
                for m in range(3):
                    stage_out[j, m, i] = factor * stage_out[j, m, i] + spike
            applied_out[i] = factor * applied_out[i] + spike


actuate_kernel = compile_kernel(actuate_kernel)


def drive_slot_kernel(params, state, k, t, dt, command, stage_out, applied_out):
    """The actuator-slot kernel (:data:`~exosmc.sim.slots.ACTUATOR_SIGNATURE`): :func:`actuate_kernel`
    with ``params`` the packed (table, jitter, faults, limit) and ``state`` its ring of commands
    ((d + 3) n floats) followed by the n clip counts."""
    n = command.shape[0]
    ring = state.shape[0] // n - 1
    actuate_kernel(table(params, 0), table(params, 1)[0], table(params, 2), k, t, matrix(state, ring, n),
                   command, table(params, 3)[0], state[ring * n:], dt, stage_out, applied_out)


drive_slot_kernel = compile_kernel(drive_slot_kernel, ACTUATOR_SIGNATURE)


def drive_slot(table_: np.ndarray, jitter: np.ndarray, faults: np.ndarray, limit, n: int, delay: int) -> tuple:
    """(kernel, params, state) of the actuator slot: the actuator table (3, n), jitter draws,
    drive faults (F, 5), the saturation (n,) N m or None, and a delay of ``delay`` samples."""
    limit = np.full(n, np.inf) if limit is None else np.broadcast_to(np.asarray(limit, dtype=float), (n,))
    return (ready(drive_slot_kernel), pack(table_, jitter, faults, limit), np.zeros((delay + 4) * n))


def saturation_counts(state: np.ndarray, n: int) -> dict:
    """``saturated_samples`` per joint from an actuator slot's final state."""
    return {"saturated_samples": state[-n:].astype(np.int64).tolist()}


@dataclass
class DeviceActuator:
    """The joint drives between the command and the plant (the saturation is ``sim.torque_limit``).

    Parameters
    ----------
    rate_limit : float
        N m/s, the largest change of the torque target per second, in [0, 1e7]; 0: none.
    time_constant : float
        s, of the first-order torque loop, in [0, 1]; 0: the target at once.
    delay_samples : int
        The command of sample k is applied from sample k + d, in [0, 100].
    jitter : float
        s, each update lands up to this late (uniform, to the nearest integration step, from the
        run's Generator), in [0, 0.05]; 0: none.
    limit : None or (n,) array
        Saturation, N m (set by :func:`exosmc.simulate` from ``torque_limit``).
    """

    kind = "device"

    rate_limit: float = option(0.0, "number", low=0.0, high=1e7, unit="N m/s", doc="torque rate limit (0: none)")
    time_constant: float = option(0.0, "number", low=0.0, high=1.0, unit="s",
                                  doc="first-order torque loop time constant (0: none)")
    delay_samples: int = option(0, "int", low=0, high=100, doc="computation delay, whole samples")
    jitter: float = option(0.0, "number", low=0.0, high=0.05, unit="s", doc="largest lateness of an update")

    def __post_init__(self):
        validate_options(self, "actuators")
        self.limit = None

    @property
    def ideal(self) -> bool:
        """Whether it applies the saturated command at once."""
        return (self.rate_limit == 0.0 and self.time_constant == 0.0 and self.delay_samples == 0
                and self.jitter == 0.0)

    def with_limit(self, limit) -> "DeviceActuator":
        """These drives with the saturation ``limit`` (n,) N m or None."""
        out = DeviceActuator(self.rate_limit, self.time_constant, self.delay_samples, self.jitter)
        out.limit = None if limit is None else np.ascontiguousarray(limit, dtype=float)
        return out

    def table(self, n: int) -> np.ndarray:
        """The (3, n) table :func:`actuate_kernel` takes."""
        out = np.zeros((len(TABLE_ROWS), n))
        out[0], out[1], out[2] = self.rate_limit, self.time_constant, self.jitter
        return out

    def check_timing(self, dt: float) -> None:
        """Refuse a jitter longer than the sample period ``dt`` s (OptionError): an update cannot land
        later than the next sample's, and capping it there would change the option without a word."""
        if self.jitter > dt:
            raise OptionError(f"actuators.jitter = {self.jitter:g} s is out of range: an update lands within its "
                              f"sample; allowed: [0, dt = {dt:g}] s")

    def slot(self, run) -> tuple:
        """(kernel, params, state) of the actuator slot for a run (:class:`~exosmc.sim.slots.RunFacts`):
        the jitter is drawn here from the run's generator, the drive faults packed."""
        self.check_timing(run.dt)
        if self.jitter > 0.0 and run.rng is None:
            raise ValueError("actuators.jitter > 0 needs a numpy.random.Generator (simulate(..., rng=))")
        jitter = run.rng.random(run.samples) if self.jitter > 0.0 else np.zeros(1)
        return drive_slot(self.table(run.n), jitter, run.fault_table("drive"), self.limit, run.n, self.delay_samples)

    def counters_of(self, state: np.ndarray, n: int) -> dict:
        """``saturated_samples``: per joint, the samples whose target was clipped in the run whose
        final actuator state is ``state``."""
        return saturation_counts(state, n)

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"kind": self.kind, "rate_limit": self.rate_limit, "time_constant": self.time_constant,
                "delay_samples": self.delay_samples, "jitter": self.jitter,
                "torque_limit": None if self.limit is None else self.limit.tolist()}
