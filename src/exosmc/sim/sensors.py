"""Joint sensors of the real device: encoder quantisation, measurement noise, the velocity the
controller gets (the true one, or a filtered backward difference of the measured position), and an
optional joint torque sensor (:mod:`exosmc.sim.torque_sensor`: what a law that asks for the previous
torque is given).

One kernel, :func:`measure_kernel`, is the encoder of both loops: :class:`EncoderSensor.measure`
(the reference loop) and the compiled loop call it with the same table, noise and state; likewise
:func:`~exosmc.sim.torque_sensor.sense_torque_kernel` for the torque.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from exosmc.jit import compile_kernel, ready
from exosmc.packing import pack, table
from exosmc.schema import option, validate_options
from exosmc.sim.faults import DROPOUT, STUCK, encoder_fault, no_faults
from exosmc.sim.slots import SENSOR_SIGNATURE
from exosmc.sim.torque_sensor import feedback_slot_of, torque_table

VELOCITIES = ("true", "difference")
#: Rows of the sensor table.
TABLE_ROWS = ("step", "noise_std", "difference", "cutoff")


def measure_kernel(table, noise, faults, k, t, state, dt, q, dq, q_out, dq_out):
    """The measured (q, dq) at sample k, time t s, written into ``q_out``, ``dq_out`` (n,).

    table : (4, n): encoder step rad (0: exact), noise standard deviation rad, 1.0 for the
    velocity by difference (0.0: the true velocity), the difference's low-pass cut-off Hz (0: none).
    noise : (m, n) standard normal draws (row k is this sample's; a single row of zeros when the
    noise is off). faults : (F, 5) the encoder faults (:func:`exosmc.sim.faults.fault_table`).
    state : (2n + 1,) the last measured position, the filtered velocity, and 1.0 once a sample has
    been measured. dt : the sampling period, s.

    q_m = step round((q + std w_k + bias) / step), or the last q_m while stuck, or 0 in a dropout;
    the velocity by difference is (q_m,k - q_m,k-1) / dt through y_k = y_k-1 + a (x_k - y_k-1),
    a = 1 - exp(-2 pi f_c dt), and 0 at the first sample.
    """
    n = q.shape[0]
    started = state[2 * n] > 0.0
    row = k if noise.shape[0] > 1 else 0
    for i in range(n):
        value = q[i]
        std = table[1, i]
        if std > 0.0:
            value = value + std * noise[row, i]
        mode = 0
        if faults.shape[0] > 0:
            mode, bias = encoder_fault(faults, t, i)
            value = value + bias
        step = table[0, i]
        if step > 0.0:
            value = step * math.floor(value / step + 0.5)
        if mode == STUCK and started:
            value = state[i]
        elif mode == DROPOUT:
            value = 0.0
        q_out[i] = value
        if table[2, i] > 0.0:
            raw = (value - state[i]) / dt if started else 0.0
            cutoff = table[3, i]
            if cutoff > 0.0 and started:
                a = 1.0 - math.exp(-2.0 * math.pi * cutoff * dt)
                raw = state[n + i] + a * (raw - state[n + i])
            state[n + i] = raw
            dq_out[i] = raw
        else:
            dq_out[i] = dq[i]
        state[i] = value
    state[2 * n] = 1.0


measure_kernel = compile_kernel(measure_kernel)


def encoder_slot(params, state, k, t, dt, q, dq, q_out, dq_out):
    """The sensor-slot kernel (:data:`~exosmc.sim.slots.SENSOR_SIGNATURE`) of the encoders:
    :func:`measure_kernel` with ``params`` the packed (table, noise, faults)."""
    measure_kernel(table(params, 0), table(params, 1), table(params, 2), k, t, state, dt, q, dq, q_out, dq_out)


encoder_slot = compile_kernel(encoder_slot, SENSOR_SIGNATURE)


def ideal_table(n: int) -> np.ndarray:
    """The sensor table of a sensor that measures the true state."""
    return np.zeros((len(TABLE_ROWS), n))


def ideal_slot(n: int) -> tuple:
    """The sensor slot of the ideal sensor: the true state (the encoder kernel with an exact table,
    no noise and no faults)."""
    return ready(encoder_slot), pack(ideal_table(n), np.zeros((1, n)), no_faults()), np.zeros(2 * n + 1)


@dataclass
class EncoderSensor:
    """Incremental encoders behind the gears, optionally noisy, and the controller's velocity.

    Parameters
    ----------
    encoder_counts : int
        Counts per joint revolution after the gear, 0: exact positions; in [0, 2^32].
    noise_std : float
        Gaussian measurement noise, rad, in [0, 0.1] (drawn from the run's Generator).
    velocity : {"true", "difference"}
        The true joint velocity, or the backward difference of the measured position.
    velocity_cutoff : float
        Hz, first-order low-pass of the difference, in [0, 1e4]; 0: none.
    torque_sensor : bool
        A joint torque sensor on every joint: a law that asks for the previous torque gets its
        reading of the torque applied over the sample; without one (the default) it gets the
        command it sent (:mod:`exosmc.sim.torque_sensor`).
    torque_noise_std : float
        The torque sensor's Gaussian noise, N m, in [0, 10] (drawn from the run's Generator, after
        the encoders' noise).
    torque_cutoff : float
        Hz, the torque sensor's first-order bandwidth, in [0, 1e4]; 0: none.
    """

    kind: ClassVar[str] = "encoder"

    encoder_counts: int = option(0, "int", low=0, high=2**32, doc="counts per joint revolution (0: exact)")
    noise_std: float = option(0.0, "number", low=0.0, high=0.1, unit="rad", doc="Gaussian measurement noise")
    velocity: str = option("true", "string", choices=VELOCITIES,
                           doc='"true", or "difference" of the measured position')
    velocity_cutoff: float = option(0.0, "number", low=0.0, high=1e4, unit="Hz",
                                    doc="low-pass of the velocity by difference (0: none)")
    torque_sensor: bool = option(False, "bool", doc="a joint torque sensor: a law asking for the previous torque "
                                                    "reads it (false: it gets its own command)")
    torque_noise_std: float = option(0.0, "number", low=0.0, high=10.0, unit="N m",
                                     doc="Gaussian noise of the torque sensor")
    torque_cutoff: float = option(0.0, "number", low=0.0, high=1e4, unit="Hz",
                                  doc="first-order bandwidth of the torque sensor (0: none)")

    def __post_init__(self):
        validate_options(self, "sensors")

    @property
    def ideal(self) -> bool:
        """Whether it measures the true state (no quantisation, no noise, the true velocity) and
        has no torque sensor."""
        return (self.encoder_counts == 0 and self.noise_std == 0.0 and self.velocity == "true"
                and not self.torque_sensor)

    @property
    def step(self) -> float:
        """The encoder step, rad (0: exact)."""
        return 2.0 * math.pi / self.encoder_counts if self.encoder_counts else 0.0

    def table(self, n: int) -> np.ndarray:
        """The (4, n) table :func:`measure_kernel` takes."""
        out = ideal_table(n)
        out[0], out[1] = self.step, self.noise_std
        out[2], out[3] = (1.0 if self.velocity == "difference" else 0.0), self.velocity_cutoff
        return out

    def slot(self, run) -> tuple:
        """(kernel, params, state) of the sensor slot for a run (:class:`~exosmc.sim.slots.RunFacts`:
        its joints, samples, generator and encoder faults); the encoders' noise is drawn here."""
        if self.noise_std > 0.0 and run.rng is None:
            raise ValueError("sensors.noise_std > 0 needs a numpy.random.Generator (simulate(..., rng=))")
        n = run.n
        noise = run.rng.standard_normal((run.samples, n)) if self.noise_std > 0.0 else np.zeros((1, n))
        return ready(encoder_slot), pack(self.table(n), noise, run.fault_table("encoder")), np.zeros(2 * n + 1)

    def feedback_slot(self, run) -> tuple:
        """(kernel, params, state) of the torque-feedback slot: the torque sensor, or the law's own
        command without one; its noise is drawn here (the loop asks after :meth:`slot`, so the
        encoders' draws come first)."""
        if self.torque_sensor and self.torque_noise_std > 0.0 and run.rng is None:
            raise ValueError("sensors.torque_noise_std > 0 needs a numpy.random.Generator (simulate(..., rng=))")
        n = run.n
        torque = torque_table(n)
        if self.torque_sensor:
            torque[0], torque[1], torque[2] = 1.0, self.torque_noise_std, self.torque_cutoff
        noise = (run.rng.standard_normal((run.samples, n)) if self.torque_sensor and self.torque_noise_std > 0.0
                 else np.zeros((1, n)))
        return feedback_slot_of(torque, noise, n)

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"kind": self.kind, "encoder_counts": self.encoder_counts, "step_rad": self.step,
                "noise_std": self.noise_std, "velocity": self.velocity, "velocity_cutoff": self.velocity_cutoff,
                "torque_sensor": self.torque_sensor, "torque_noise_std": self.torque_noise_std,
                "torque_cutoff": self.torque_cutoff}
