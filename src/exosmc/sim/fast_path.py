"""When :func:`exosmc.simulate` can run the whole loop compiled, and the call that does it.

The compiled loop (:func:`exosmc.sim.compiled.closed_loop`) takes a controller with a compiled
law kernel, a plant whose parts all have kernels, the ideal or encoder sensor, the ideal or device
actuator and no monitor besides divergence; :func:`blocker` names the first component that is not so, and the loop then
runs on the reference path.
"""

from __future__ import annotations

import numpy as np

from exosmc.control.contract import NeedsAppliedTorque
from exosmc.control.kernel import HasKernel
from exosmc.interrupts import checkpoint
from exosmc.jit import AVAILABLE, ready
from exosmc.plant import kernels
from exosmc.plant.parts.perturbation import BLOCK
from exosmc.sim.compiled import GOING, closed_loop
from exosmc.sim.actuators import DeviceActuator, ideal_arrays
from exosmc.sim.faults import no_faults
from exosmc.sim.sensors import EncoderSensor, ideal_table
from exosmc.sim.stages import IdealActuator, IdealSensor
from exosmc.sim.torque_sensor import command_arrays

#: Samples per call of the compiled loop: progress is reported and Ctrl-C is seen between calls
#: (each call costs about 0.3 ms of dispatch, for the law passed as a function).
CHUNK = 16 * BLOCK


def blocker(plant, controller, sensor, actuator, monitors) -> str | None:
    """Why the run cannot take the compiled loop (one line naming the component), or None."""
    if not AVAILABLE:
        return "numba is not installed (pip install 'exosmc[fast]')"
    if not isinstance(controller, HasKernel) or not controller.law_kernel.compiled:
        return f"controller {getattr(controller, 'name', '?')!r} ({type(controller).__name__}) has no compiled law kernel"
    plant_blocker = getattr(plant, "kernel_blocker", None)
    if plant_blocker is None:
        return f"the plant ({type(plant).__name__}) has no compiled kernel"
    reason = plant_blocker()
    if reason is not None:
        return reason
    if type(sensor) not in (IdealSensor, EncoderSensor):
        return f"sensor {type(sensor).__name__} has no compiled kernel"
    if type(actuator) not in (IdealActuator, DeviceActuator):
        return f"actuator {type(actuator).__name__} has no compiled kernel"
    if monitors:
        return f"monitor {type(monitors[0]).__name__} has no compiled kernel"
    return None


def run(controller, plant, sensor, actuator, times, q_d, dq_d, ddq_d, q, dq, substeps: int, max_speed: float,
        recorder, progress=None, safety=None):
    """The whole run in the compiled loop, recorded into ``recorder``.

    Returns
    -------
    code, k : int
        :data:`~exosmc.sim.compiled.GOING` and the number of samples when the run went to its end;
        otherwise the stop code and sample (see :func:`~exosmc.sim.compiled.closed_loop`).
    q, dq, command : (n,)
        The last state and command (the offending ones when it stopped).
    """
    law, pk = controller.law_kernel, plant.kernel()
    n, m = q.shape[0], times.shape[0]
    steps = m - 1
    h = float(times[1] - times[0]) / substeps if m > 1 else 0.0  # as the plant's steppers form it
    if isinstance(actuator, DeviceActuator):
        actuator_table, jitter, actuator_faults, actuator_state, limit = actuator.kernel_arrays()
    else:  # the ideal actuator: the saturated command at once
        actuator_table, jitter, actuator_faults, actuator_state = ideal_arrays(n)
        limit = np.full(n, np.inf) if actuator.limit is None else actuator.limit
    stage_tau = np.zeros((substeps, 3, n))
    if safety is not None:
        safety_table, safety_flags, bound, safety_state, _ = safety.kernel_arrays()
    else:
        safety_table, safety_flags, bound, safety_state = (np.zeros((6, n)), np.zeros(1 + n), np.zeros((1, n)),
                                                           np.zeros(n + 6))
    q, dq = np.array(q, dtype=float), np.array(dq, dtype=float)
    command = np.zeros(n)
    q_m, dq_m = np.zeros(n), np.zeros(n)
    if isinstance(sensor, EncoderSensor):
        sensor_table, noise, sensor_faults, sensor_state = sensor.kernel_arrays()
        torque_arrays = sensor.torque_arrays()
    else:  # the ideal sensor: the true state, and no torque sensor
        sensor_table, noise, sensor_faults, sensor_state = (ideal_table(n), np.zeros((1, n)), no_faults(),
                                                            np.zeros(2 * n + 1))
        torque_arrays = command_arrays(n)
    dt = float(times[1] - times[0]) if m > 1 else 1.0
    signals = np.full((m, len(law.signal_names), n), np.nan)
    stages = np.zeros((BLOCK * substeps, 3, n))
    plant_work = np.zeros(kernels.workspace_size(n))
    track = isinstance(controller, NeedsAppliedTorque)
    contiguous = [np.ascontiguousarray(a, dtype=float) for a in (times, q_d, dq_d, ddq_d)]
    k, code = 0, GOING
    loop = ready(closed_loop)
    while k <= steps:
        last = min(k + CHUNK, steps + 1)
        code, k = loop(law.function, law.model, law.gains, law.state, law.signals, law.applied, law.work, track,
                       pk.model, pk.friction, pk.stops, *pk.perturbation,
                       sensor_table, noise, sensor_faults, sensor_state, dt, *torque_arrays,
                       actuator_table, jitter, actuator_faults, actuator_state, stage_tau,
                       safety is not None, safety_table, safety_flags, bound, safety_state,
                       *contiguous, k, last, substeps, h, limit, actuator.saturated, max_speed,
                       q, dq, q_m, dq_m, recorder.q, recorder.dq, recorder.q_meas, recorder.dq_meas,
                       recorder.tau_cmd, recorder.tau, signals, command, stages, plant_work)
        if code != GOING:
            break
        checkpoint()
        if progress is not None:
            progress(min(k, steps), steps)
    if law.signal_names:
        recorder.signals = {name: signals[:, r, :] for r, name in enumerate(law.signal_names)}
    return code, k, q, dq, command
