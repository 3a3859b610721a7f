"""The closed loop's one body: samples k = first .. last - 1 of a run, every component a slot
(:mod:`exosmc.sim.slots`), written once.

The compiled mode is this function compiled for :data:`SIGNATURE` (every slot a kernel, passed as
a first-class function, so one compiled body serves every controller, sensor, actuator, monitor
and plant part); the reference mode is the same function run by the Python interpreter
(:data:`interpreted_body`), calling the same compiled kernels and, for a component without one, its
adapter (:mod:`exosmc.sim.adapters`). Both perform the same operations in the same order (tested bit
for bit).

Per sample k: the sensor's measurement; the law's command from it (not after a protective stop);
the safety monitor (may replace the command); the torque test (code :data:`TORQUE_NOT_FINITE` at
k) and the monitors' torque check; the actuator (the torque at every Runge-Kutta stage of the
sample and its average); the record of sample k; the previous torque for the law's next call (the
feedback slot); unless k is the last sample, the plant step to k + 1, the state test (code
:data:`STATE_DIVERGED` at k + 1, the state left in q, dq) and the monitors' state check (code
:data:`MONITOR_STOPPED`; the monitor's place and code in ``loop_state``).
"""

from __future__ import annotations

import warnings

from numba import float64, int64, types
from numba.core.errors import NumbaExperimentalFeatureWarning

from exosmc.control.kernel import LAW_SIGNATURE
from exosmc.jit import compile_kernel, python_function
from exosmc.plant.slots import PART_ARRAYS, PART_KERNELS, PART_STATES, PLANT_STEP
from exosmc.sim.monitors import state_within, torque_finite
from exosmc.sim.slots import (ACTUATOR_SIGNATURE, FEEDBACK_SIGNATURE, MONITOR_SIGNATURE, MONITORS, SAFETY_SIGNATURE,
                              SENSOR_SIGNATURE)

#: Codes of the first entry :func:`closed_loop` returns.
GOING, TORQUE_NOT_FINITE, STATE_DIVERGED, MONITOR_STOPPED = 0, 1, 2, 3
#: Entries of the loop's own state: 1.0 once the safety monitor stopped the run, the stopping
#: monitor's place and its code.
LOOP_STATE = 3


def closed_loop(slots, params, states, grid, record, buffers, dt, max_speed, first, last):
    """Samples k = first .. last - 1 (see the module docstring); returns (code, k), code
    :data:`GOING` and ``last`` when they all went.

    slots : (law, sensor, feedback, safety, actuator, plant, parts, monitors) kernels
    params : (nominal model, gains, sensor, feedback, safety, actuator, true model, parts, tau_p,
        monitors) read-only arrays (parts and monitors: tuples)
    states : (law state, law signals (R, n), previous torque (n,), law work, sensor, feedback,
        safety, safety work, actuator, plant step, parts (tuple), plant work, monitors (tuple),
        loop state (:data:`LOOP_STATE`,)) arrays, updated in place
    grid : (times (m,) s, q_d, dq_d, ddq_d (m, n))
    record : (q, dq, q_m, dq_m, command, tau (m, n), signals (m, R, n)), written at each sample
    buffers : (q, dq, q_m, dq_m, command (n,), stage torques (substeps, 3, n)); q, dq carry the
        state between calls
    dt : s; max_speed : rad/s, the divergence test's bound
    """
    law, sensor, feedback, safety, actuator, plant, parts, monitors = slots
    nominal, gains, sensor_p, feedback_p, safety_p, actuator_p, model, part_p, tau_p, monitor_p = params
    (law_state, signals, applied, law_work, sensor_s, feedback_s, safety_s, safety_work, actuator_s, plant_s,
     part_s, plant_work, monitor_s, loop_s) = states
    times, q_d, dq_d, ddq_d = grid
    q_rec, dq_rec, q_m_rec, dq_m_rec, command_rec, tau_rec, signals_rec = record
    q, dq, q_m, dq_m, command, stage_tau = buffers
    steps = times.shape[0] - 1
    n = q.shape[0]
    for k in range(first, last):
        t = times[k]
        sensor(sensor_p, sensor_s, k, t, dt, q, dq, q_m, dq_m)
        if loop_s[0] == 0.0:  # after a protective stop the law is off
            law(nominal, t, q_m, dq_m, q_d[k], dq_d[k], ddq_d[k], applied, gains, law_state, signals, command, law_work)
        if safety(safety_p, safety_s, nominal, k, t, q_m, dq_m, q_d[k], command, safety_work):
            loop_s[0] = 1.0
        if not torque_finite(command):
            return TORQUE_NOT_FINITE, k
        for j in range(len(monitors)):
            code = monitors[j](monitor_p[j], monitor_s[j], 0, t, q, dq, command)
            if code != 0:
                loop_s[1], loop_s[2] = j, code
                return MONITOR_STOPPED, k
        tau = tau_rec[k]
        actuator(actuator_p, actuator_s, k, t, dt, command, stage_tau, tau)
        for i in range(n):
            q_rec[k, i] = q[i]
            dq_rec[k, i] = dq[i]
            q_m_rec[k, i] = q_m[i]
            dq_m_rec[k, i] = dq_m[i]
            command_rec[k, i] = command[i]
        for r in range(signals.shape[0]):
            for i in range(n):
                signals_rec[k, r, i] = signals[r, i]
        feedback(feedback_p, feedback_s, k, dt, command, tau, applied)
        if k == steps:
            break
        plant(model, parts, part_p, part_s, tau_p, plant_s, k, times, q, dq, stage_tau, plant_work)
        if not state_within(q, dq, max_speed):
            return STATE_DIVERGED, k + 1
        for j in range(len(monitors)):
            code = monitors[j](monitor_p[j], monitor_s[j], 1, times[k + 1], q, dq, command)
            if code != 0:
                loop_s[1], loop_s[2] = j, code
                return MONITOR_STOPPED, k + 1
    return GOING, last


_input, _model = types.Array(float64, 1, "C", readonly=True), types.Array(float64, 2, "C", readonly=True)
_vector, _table, _cube = float64[::1], float64[:, ::1], float64[:, :, ::1]
_kind = types.FunctionType
with warnings.catch_warnings():  # numba: first-class function types are experimental (known; see exosmc.jit)
    warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)
    #: The compiled body's signature: one for every run.
    SIGNATURE = types.UniTuple(int64, 2)(
        types.Tuple([_kind(LAW_SIGNATURE), _kind(SENSOR_SIGNATURE), _kind(FEEDBACK_SIGNATURE), _kind(SAFETY_SIGNATURE),
                     _kind(ACTUATOR_SIGNATURE), PLANT_STEP, PART_KERNELS,
                     types.UniTuple(_kind(MONITOR_SIGNATURE), MONITORS)]),
        types.Tuple([_model, _model, _input, _input, _input, _input, _model, PART_ARRAYS, _input,
                     types.UniTuple(_input, MONITORS)]),
        types.Tuple([_vector, _table, _vector, _vector, _vector, _vector, _vector, _vector, _vector, _vector, PART_STATES,
                     _vector, types.UniTuple(_vector, MONITORS), _vector]),
        types.Tuple([_input, _model, _model, _model]),
        types.Tuple([_table, _table, _table, _table, _table, _table, _cube]),
        types.Tuple([_vector, _vector, _vector, _vector, _vector, _cube]),
        float64, float64, int64, int64)

#: The same body, run by the Python interpreter: the loop's reference mode.
interpreted_body = python_function(closed_loop)
# nogil: simulate_batch runs several of these at once, one per thread
closed_loop = compile_kernel(closed_loop, SIGNATURE, nogil=True)

__all__ = ["GOING", "LOOP_STATE", "MONITOR_STOPPED", "SIGNATURE", "STATE_DIVERGED", "TORQUE_NOT_FINITE",
           "closed_loop", "interpreted_body"]
