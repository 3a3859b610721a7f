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

from exosmc.jit import compile_kernel
from exosmc.schema import option, validate_options
from exosmc.sim.faults import drive_fault, no_faults

#: Rows of the actuator table.
TABLE_ROWS = ("rate_limit", "time_constant", "jitter")


def actuate_kernel(table, jitter, faults, k, t, state, command, limit, saturated, dt, substeps, stage_out,
                   applied_out):
    """Sample k's actuator (time t s): ``stage_out`` (substeps, 3, n) N m at each substep's start,
    middle and end, and ``applied_out`` (n,) N m, their average over the sample (Simpson's weights
    per substep; exactly the target when the torque is held).

    table : (3, n): rate limit N m/s (0: none), torque-loop time constant s (0: none), jitter s
    (0: none). jitter : (m,) uniform draws in [0, 1) (a single 0 when off). faults : (F, 5) the
    drive faults (:func:`exosmc.sim.faults.fault_table`). state : (d + 3, n): a ring of the last
    d + 1 commands (d = the delay in samples), the last target, the loop's torque at the start of
    the sample. limit : (n,) N m (inf: none); saturated : (n,) int64 clip counts.

    The command of sample k - d (the first command before d samples) is rate-limited to +-rate dt
    from the last target and saturated; the update lands round(u_k jitter / h) substeps late
    (h = dt / substeps: the lateness uniform in [0, jitter] to the nearest substep), the last target
    holding before; the loop's torque tau follows its target as tau' = (target - tau) / T, solved
    exactly at every stage time. The drives start settled at the first sample's target (no ramp
    from zero, no lag, no lateness at k = 0). A drive fault makes the joint receive factor x tau +
    spike (:func:`exosmc.sim.faults.drive_fault`); the loop itself goes on unaware.
    """
    n = command.shape[0]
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
            saturated[i] += 1
        elif value < -limit[i]:
            value = -limit[i]
            saturated[i] += 1
        constant = table[1, i]
        lagging = constant > 0.0 and k > 0
        torque = state[delay + 2, i] if lagging else value
        total = 0.0
        for j in range(substeps):
            target = previous if j < late else value
            for m in range(3):
                if lagging:
                    elapsed = 0.0 if m == 0 else (0.5 * h if m == 1 else h)
                    stage = target + (torque - target) * math.exp(-elapsed / constant)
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


def ideal_arrays(n: int) -> tuple:
    """(table, jitter, faults, state) of an actuator that applies the saturated command at once."""
    return np.zeros((len(TABLE_ROWS), n)), np.zeros(1), no_faults(), np.zeros((3, n))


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
        self.saturated = np.zeros(0, dtype=np.int64)
        self._k, self._rng, self._dt, self._substeps, self._n = 0, None, 1e-3, 1, 0
        self._jitter, self._faults = np.zeros(1), no_faults()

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

    def reset(self, n: int, rng: np.random.Generator | None = None, faults: np.ndarray | None = None) -> None:
        """Zero the counts and the past commands; jitter is drawn from ``rng`` (needed for it);
        ``faults``: the (F, 5) drive-fault table of the run (None: none)."""
        if self.jitter > 0.0 and rng is None:
            raise ValueError("actuators.jitter > 0 needs a numpy.random.Generator (simulate(..., rng=))")
        self._n, self._rng, self._k = n, rng, 0
        self._faults = no_faults() if faults is None else np.ascontiguousarray(faults, dtype=float)
        self.saturated = np.zeros(n, dtype=np.int64)
        self._table = self.table(n)
        self._state = np.zeros((self.delay_samples + 3, n))
        self._jitter = np.zeros(1)
        self._limits = np.full(n, np.inf) if self.limit is None else self.limit

    def prepare(self, samples: int, dt: float, substeps: int) -> None:
        """Draw the jitter of a run of ``samples`` samples (after :meth:`reset`)."""
        self._dt, self._substeps = float(dt), int(substeps)
        self._stages = np.zeros((self._substeps, 3, self._n))
        if self.jitter > 0.0:
            self._jitter = self._rng.random(samples)

    def kernel_arrays(self) -> tuple:
        """(table, jitter, faults, state, limit): what the compiled loop hands to :func:`actuate_kernel`."""
        return self._table, self._jitter, self._faults, self._state, self._limits

    def apply(self, t: float, tau: np.ndarray) -> np.ndarray:
        """The torque applied over the next sample on average, (n,) N m; :meth:`stage_torques`
        holds it at every Runge-Kutta stage."""
        applied = np.empty(self._n)
        actuate_kernel(self._table, self._jitter, self._faults, self._k, float(t), self._state,
                       np.ascontiguousarray(tau, dtype=float),
                       self._limits, self.saturated, self._dt, self._substeps, self._stages, applied)
        self._k += 1
        return applied

    def stage_torques(self) -> np.ndarray:
        """(substeps, 3, n) N m: the torque at each stage of the last sample applied."""
        return self._stages

    def counters(self) -> dict:
        """``saturated_samples``: per joint, the samples whose target was clipped."""
        return {"saturated_samples": self.saturated.tolist()}

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"kind": self.kind, "rate_limit": self.rate_limit, "time_constant": self.time_constant,
                "delay_samples": self.delay_samples, "jitter": self.jitter,
                "torque_limit": None if self.limit is None else self.limit.tolist()}
