"""Joint sensors of the real device: encoder quantisation, measurement noise, the velocity the
controller gets (the true one, a filtered backward difference of the measured position, or an
estimator's: :mod:`exosmc.sim.estimators`), and an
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

from exosmc.jit import ready
from exosmc.packing import pack
from exosmc.schema import option, validate_options
from exosmc.sim.encoder import TABLE_ROWS, encoder_slot, ideal_slot, ideal_table, measure_kernel
from exosmc.sim.torque_sensor import feedback_slot_of, torque_table

from exosmc.sim.estimators import high_gain, kalman, levant

#: The velocity estimators by name: (module with ``design(sensor, run)``, its slot kernel).
ESTIMATORS = {"levant": (levant, levant.levant_slot), "kalman": (kalman, kalman.kalman_slot),
              "high-gain": (high_gain, high_gain.high_gain_slot)}
VELOCITIES = ("true", "difference", *ESTIMATORS)

#: The estimators' options (each named for its estimator).
ESTIMATOR_OPTIONS = ("levant_order", "levant_margin", "kalman_margin", "high_gain_epsilon", "high_gain_saturation")


@dataclass
class EncoderSensor:
    """Incremental encoders behind the gears, optionally noisy, and the controller's velocity.

    Parameters
    ----------
    encoder_counts : int
        Counts per joint revolution after the gear, 0: exact positions; in [0, 2^32].
    noise_std : float
        Gaussian measurement noise, rad, in [0, 0.1] (drawn from the run's Generator).
    velocity : {"true", "difference", "levant", "kalman", "high-gain"}
        The true joint velocity, the backward difference of the measured position, or an estimate
        from the measured position (:mod:`exosmc.sim.estimators`: Levant's differentiator, a Kalman
        filter, a high-gain observer).
    velocity_cutoff : float
        Hz, first-order low-pass of the difference, in [0, 1e4]; 0: none.
    levant_order : int
        The differentiator's order r, in [1, 4] (2: velocity and acceleration).
    levant_margin : float
        L = margin x the largest |q_d^(r+1)| of the task's reference over its joints, in [0.01, 1e6].
    kalman_margin : float
        The Kalman filter's jerk bound J = margin x the reference's largest |q_d^(3)|, in [0.01, 1e6].
    high_gain_epsilon : float
        s, the high-gain observer's eps (poles at -1/eps), in [1e-4, 1].
    high_gain_saturation : float
        rad/s, its output's saturation, in [0, 100]; 0: 2 max |dq_d,i| + 1 rad/s from the reference.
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
                           doc='"true", "difference" of the measured position, or an estimator of it: "levant", '
                               '"kalman", "high-gain"')
    velocity_cutoff: float = option(0.0, "number", low=0.0, high=1e4, unit="Hz",
                                    doc="low-pass of the velocity by difference (0: none)")
    levant_order: int = option(2, "int", low=1, high=max(levant.ORDERS), doc="order of Levant's differentiator")
    levant_margin: float = option(1e4, "number", low=0.01, high=1e6,
                                  doc="Levant's L = margin x the reference's largest (order+1)-th derivative")
    kalman_margin: float = option(1000.0, "number", low=0.01, high=1e6,
                                  doc="the Kalman filter's jerk bound = margin x the reference's largest jerk")
    high_gain_epsilon: float = option(0.001, "number", low=1e-4, high=1.0, unit="s",
                                      doc="the high-gain observer's eps (both poles at -1/eps)")
    high_gain_saturation: float = option(0.0, "number", low=0.0, high=100.0, unit="rad/s",
                                         doc="saturation of the high-gain observer's velocity (0: twice the "
                                             "reference's peak speed + 1 rad/s)")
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
        encoders = (self.table(n), noise, run.fault_table("encoder"))
        if self.velocity in ESTIMATORS:
            module, kernel = ESTIMATORS[self.velocity]
            design, size = module.design(self, run)
            return ready(kernel), pack(*encoders, design), np.zeros(2 * n + 1 + size)
        return ready(encoder_slot), pack(*encoders), np.zeros(2 * n + 1)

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

    def _estimator_options(self) -> dict:
        """The options of the chosen estimator (none for the true velocity and the difference)."""
        prefix = {"levant": "levant_", "kalman": "kalman_", "high-gain": "high_gain_"}.get(self.velocity)
        return {} if prefix is None else {name: getattr(self, name) for name in ESTIMATOR_OPTIONS
                                          if name.startswith(prefix)}

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"kind": self.kind, "encoder_counts": self.encoder_counts, "step_rad": self.step,
                "noise_std": self.noise_std, "velocity": self.velocity, "velocity_cutoff": self.velocity_cutoff,
                **self._estimator_options(),
                "torque_sensor": self.torque_sensor, "torque_noise_std": self.torque_noise_std,
                "torque_cutoff": self.torque_cutoff}
