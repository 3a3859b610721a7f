"""Components without kernels, in the reference mode of the closed loop: each adapter is a Python
function of its slot's signature (:mod:`exosmc.sim.slots`) around the component's Python contract.

- :class:`LawAdapter`: a controller with only ``torque(t, q, dq, q_d, dq_d, ddq_d)`` (and, if it
  asks, ``applied_torque(tau)``; if it has them, ``signals()``);
- :func:`sensor_adapter`: a sensor with ``reset(n, rng)`` and ``measure(t, q, dq)``;
- :func:`actuator_adapter`: an actuator with ``reset(n, rng)``, ``apply(t, tau)`` (and, if its
  torque moves within a sample, ``stage_torques()``);
- :class:`MonitorAdapter`: a monitor with ``check_torque(t, tau)`` and ``check_state(t, q, dq)``.

Every component gets copies of the arrays: nothing it does to its arguments reaches the plant,
the reference or another run. Every call into a component is made through
:func:`exosmc.failures.calling`: what it raises, or a return value of the wrong kind, is a
:class:`~exosmc.failures.ComponentError` naming it and the time (the run ends there with status
``"error"``).
"""

from __future__ import annotations

import numpy as np

from exosmc.checks import real_vector
from exosmc.control.contract import HasSignals, NeedsAppliedTorque
from exosmc.failures import calling

F64 = np.dtype(np.float64)


def as_torque(controller, command, n: int, t: float) -> np.ndarray:
    """A controller's torque as a float64 (n,) array, or ValueError saying what it returned
    (:func:`real_vector`)."""
    return real_vector(command, n, f"{controller.name}.torque", t, "N m")


class LawAdapter:
    """The law slot for ``controller`` (a Python controller), sampled every ``dt`` s over ``samples``
    samples; it keeps the controller's signals of every sample it is called at."""

    def __init__(self, controller, n: int, samples: int, dt: float):
        self.controller, self.n, self.dt = controller, n, dt
        self._applied = isinstance(controller, NeedsAppliedTorque)
        self._signals = controller.signals if isinstance(controller, HasSignals) else None
        self.signals: dict | None = None
        self._samples = samples

    def __call__(self, model, t, q, dq, q_d, dq_d, ddq_d, applied, gains, state, signals, tau_out, work):
        t = float(t)
        controller = self.controller
        who = f"controller {controller.name!r}"
        if self._applied:
            with calling(f"{who} applied_torque()", t):
                controller.applied_torque(np.array(applied))
        with calling(f"{who} torque()", t):
            command = controller.torque(t, np.array(q), np.array(dq), np.array(q_d), np.array(dq_d), np.array(ddq_d))
            tau_out[:] = as_torque(controller, command, self.n, t)
        if self._signals is not None:
            with calling(f"{who} signals()", t):
                self._record(t, self._signals())
        return 0

    def _record(self, t: float, values) -> None:
        if not values:
            return
        if not isinstance(values, dict):
            raise TypeError(f"returned {type(values).__name__}; expected a dict of name: (n,) values")
        if self.signals is None:
            self.signals = {name: np.full((self._samples, self.n), np.nan) for name in values}
        k = int(round(t / self.dt))
        for name, value in values.items():
            if name not in self.signals:
                raise KeyError(f"signal {name!r} is new at t = {t:.4f} s (the first call named {list(self.signals)})")
            self.signals[name][k] = real_vector(value, self.n, f"signal {name!r}", t, "one a joint")


def sensor_adapter(sensor):
    """The sensor slot for a Python ``sensor`` (after its ``reset``)."""

    name = type(sensor).__name__

    def measure(params, state, k, t, dt, q, dq, q_out, dq_out):
        with calling(f"sensor {name} measure()", float(t)):
            q_m, dq_m = sensor.measure(float(t), np.array(q), np.array(dq))
            n = q_out.shape[0]
            q_out[:] = real_vector(q_m, n, f"{name}.measure (the angles)", t, "rad")
            dq_out[:] = real_vector(dq_m, n, f"{name}.measure (the velocities)", t, "rad/s")

    return measure


def actuator_adapter(actuator):
    """The actuator slot for a Python ``actuator`` (after its ``reset``): its torque held over the
    sample, or its ``stage_torques()`` where it has them."""
    stages = getattr(actuator, "stage_torques", None)

    name = type(actuator).__name__

    def apply(params, state, k, t, dt, command, stage_out, applied_out):
        with calling(f"actuator {name} apply()", float(t)):
            applied_out[:] = real_vector(actuator.apply(float(t), np.array(command)), applied_out.shape[0],
                                         f"{name}.apply", t, "N m")
            if callable(stages):
                stage_out[:] = stages()
            else:
                stage_out[:] = applied_out

    return apply


class MonitorAdapter:
    """The monitor slot for a Python ``monitor``; the :class:`~exosmc.sim.monitors.Stop` it returned
    is kept in :attr:`stop`."""

    def __init__(self, monitor):
        self.monitor, self.stop = monitor, None

    def __call__(self, params, state, phase, t, q, dq, tau):
        name = type(self.monitor).__name__
        if phase == 0:
            with calling(f"monitor {name} check_torque()", float(t)):
                stop = self.monitor.check_torque(float(t), np.array(tau))
        else:
            with calling(f"monitor {name} check_state()", float(t)):
                stop = self.monitor.check_state(float(t), np.array(q), np.array(dq))
        if stop is None:
            return 0
        self.stop = stop
        return 1


__all__ = ["LawAdapter", "MonitorAdapter", "actuator_adapter", "as_torque", "sensor_adapter"]
