"""The closed loop as one compiled kernel: the reference loop of :func:`exosmc.simulate`, sample by
sample in the same order, over the same kernels (the sensor, the controller's law, the actuator,
the plant step, tau_p blocks, the divergence tests), without Python between the samples.

The law is passed as a first-class function of :data:`exosmc.control.kernel.LAW_SIGNATURE`, so
this kernel is compiled (and cached) once, whatever the controller.
"""

from __future__ import annotations

from exosmc.control.kernel import LAW_SIGNATURE
from exosmc.jit import AVAILABLE, compile_kernel
from exosmc.plant.kernels import rk4_plant_step
from exosmc.plant.parts.perturbation import BLOCK, perturbation_block
from exosmc.sim.actuators import actuate_kernel
from exosmc.sim.monitors import state_within, torque_finite
from exosmc.sim.safety import safety_step
from exosmc.sim.sensors import measure_kernel
from exosmc.sim.torque_sensor import sense_torque_kernel

#: Codes of the first entry :func:`closed_loop` returns.
GOING, TORQUE_NOT_FINITE, STATE_DIVERGED = 0, 1, 2


def closed_loop(law, nominal, gains, state, signals, applied, law_work, track_applied,
                model, friction, stops, amplitude, omega, phase, step_time, step_amplitude, scale,
                sensor, noise, sensor_faults, sensor_state, dt, torque_sensor, torque_noise, torque_state, actuator, jitter, actuator_faults, actuator_state,
                stage_tau,
                safety_on, safety, safety_flags, bound, safety_state,
                times, q_d, dq_d, ddq_d, first, last, substeps, h, limit, saturated, max_speed,
                q, dq, q_m, dq_m, q_rec, dq_rec, q_m_rec, dq_m_rec, command_rec, tau_rec, signals_rec,
                command, stages, plant_work):
    """Samples k = first .. last - 1 of a run; (code, k) with code :data:`GOING` when they all went.

    Per sample k, as :func:`exosmc.simulate`: the sensor's measurement of the state
    (:func:`~exosmc.sim.sensors.measure_kernel`); the law's command at t_k from it; the torque
    test (code :data:`TORQUE_NOT_FINITE` at k, nothing recorded at k); the actuator
    (:func:`~exosmc.sim.actuators.actuate_kernel`: the torque at every stage of the sample); the
    record of sample k; the previous torque of a law that asks for it
    (:func:`~exosmc.sim.torque_sensor.sense_torque_kernel`); unless k is the last sample, ``substeps`` RK4 steps of the plant and the
    state test at k + 1 (code :data:`STATE_DIVERGED`, the state at k + 1 left in q,
    dq). q, dq (n,) carry the state between calls; ``applied`` the previous torque a law is given
    (updated only when ``track_applied``: the laws that ask for it).
    """
    steps = times.shape[0] - 1
    n = q.shape[0]
    block = -1
    for k in range(first, last):
        measure_kernel(sensor, noise, sensor_faults, k, times[k], sensor_state, dt, q, dq, q_m, dq_m)
        if not (safety_on and safety_state[n + 1] > 0.0):  # after a protective stop the law is off
            law(nominal, times[k], q_m, dq_m, q_d[k], dq_d[k], ddq_d[k], applied, gains, state, signals, command,
                law_work)
        if safety_on:
            safety_step(safety, safety_flags, bound[k if bound.shape[0] > 1 else 0], safety_state, nominal, times[k],
                        q_m, dq_m, q_d[k], command, law_work)
        if not torque_finite(command):
            return TORQUE_NOT_FINITE, k
        tau = tau_rec[k]
        actuate_kernel(actuator, jitter, actuator_faults, k, times[k], actuator_state, command, limit, saturated, dt,
                       substeps, stage_tau, tau)
        for i in range(n):
            q_rec[k, i] = q[i]
            dq_rec[k, i] = dq[i]
            q_m_rec[k, i] = q_m[i]
            dq_m_rec[k, i] = dq_m[i]
            command_rec[k, i] = command[i]
        for r in range(signals.shape[0]):
            for i in range(n):
                signals_rec[k, r, i] = signals[r, i]
        if track_applied:  # the previous torque of the laws that ask for it: their command, or a sensor's reading
            sense_torque_kernel(torque_sensor, torque_noise, k, dt, command, tau, torque_state, applied)
        if k == steps:
            break
        if k // BLOCK != block:
            block = k // BLOCK
            start = block * BLOCK
            perturbation_block(amplitude, omega, phase, step_time, step_amplitude, scale, times, start,
                               min(BLOCK, steps - start), h, substeps, stages)
        base = (k - block * BLOCK) * substeps
        for j in range(substeps):
            rk4_plant_step(model, friction, stops, q, dq, stage_tau[j], stages[base + j], h, plant_work)
        if not state_within(q, dq, max_speed):
            return STATE_DIVERGED, k + 1
    return GOING, last


if AVAILABLE:
    from numba import boolean, float64, int64, types

    _vector, _table = float64[::1], float64[:, ::1]
    _fixed1, _fixed2 = types.Array(float64, 1, "C", readonly=True), types.Array(float64, 2, "C", readonly=True)
    _cube = float64[:, :, ::1]
    SIGNATURE = types.UniTuple(int64, 2)(
        types.FunctionType(LAW_SIGNATURE), _fixed2, _fixed2, _vector, _table, _vector, _vector, boolean,
        _fixed2, _fixed2, _fixed2, _fixed2, _fixed2, _fixed2, _fixed1, _fixed2, float64,
        _fixed2, _fixed2, _fixed2, _vector, float64, _fixed2, _fixed2, _vector, _fixed2, _fixed1, _fixed2, _table, _cube,
        boolean, _fixed2, _fixed1, _fixed2, _vector,
        _fixed1, _fixed2, _fixed2, _fixed2, int64, int64, int64, float64, _fixed1, int64[::1], float64,
        _vector, _vector, _vector, _vector, _table, _table, _table, _table, _table, _table, _cube,
        _vector, _cube, _vector)
    # nogil: simulate_batch runs several of these at once, one per thread
    closed_loop = compile_kernel(closed_loop, SIGNATURE, nogil=True)
