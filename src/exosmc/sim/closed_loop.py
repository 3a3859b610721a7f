"""The closed loop's one body: samples k = first .. last - 1 of L runs side by side (lanes), every
component a slot (:mod:`exosmc.sim.slots`), written once.

The compiled mode is this function compiled for :data:`SIGNATURE` (every slot a kernel, passed as
a first-class function, so one compiled body serves every controller, sensor, actuator, monitor
and plant part); the reference mode is the same function run by the Python interpreter
(:data:`interpreted_body`), calling the same compiled kernels and, for a component without one, its
adapter (:mod:`exosmc.sim.adapters`). Both perform the same operations in the same order (tested bit
for bit).

Every array of a run's state has a lane axis first (row l is lane l's); every slot kernel is
called on one lane's rows, with its one scalar signature; the plant step takes every lane at once,
so that the rigid body runs over lanes (:func:`exosmc.plant.kernels.plant_step`). A lane's
operations do not depend on the other lanes: a run gives the same bits in any lane of any batch.

Per sample k, for every live lane: the sensor's measurement; the law's command from it (not after
a protective stop); the safety monitor (may replace the command); the torque test (the lane ends
with code :data:`TORQUE_NOT_FINITE` at k) and the monitors' torque check; the actuator (the torque
at every Runge-Kutta stage of the sample and its average); the record of sample k; the previous
torque for the law's next call (the feedback slot). Then, unless k is the last sample, the plant
step of every live lane to k + 1, and per lane the state test (code :data:`STATE_DIVERGED` at
k + 1, the state left in q, dq) and the monitors' state check (code :data:`MONITOR_STOPPED`; the
monitor's place and code in the lane's loop state). A lane that ends is masked: its state stays
as it ended and the others go on.
"""

from __future__ import annotations

import warnings

from numba import float64, int64, types
from numba.core.errors import NumbaExperimentalFeatureWarning

from exosmc.control.kernel import LAW_SIGNATURE
from exosmc.jit import compile_kernel, python_function
from exosmc.packing import row
from exosmc.plant.slots import (LANE_INPUTS, LANE_STATES, PART_ARRAYS, PART_KERNELS, PART_STATES, PLANT_STEP,
                                STEP_WORK)
from exosmc.sim.monitors import state_within, torque_finite
from exosmc.sim.slots import (ACTUATOR_SIGNATURE, FEEDBACK_SIGNATURE, MONITOR_SIGNATURE, MONITORS, SAFETY_SIGNATURE,
                              SENSOR_SIGNATURE)

#: Codes of a lane's end (the first column of ``ends``); COMPONENT_FAILED is set on the Python side
#: (:func:`exosmc.sim.assembly.run`), when a component's Python code failed at sample k.
GOING, TORQUE_NOT_FINITE, STATE_DIVERGED, MONITOR_STOPPED, COMPONENT_FAILED = 0, 1, 2, 3, 4
#: Entries of a lane's own loop state: 1.0 once the safety monitor stopped the run, the stopping
#: monitor's place and its code.
LOOP_STATE = 3


def closed_loop(slots, params, states, grid, record, buffers, dt, max_speed, first, last, live, ends):
    """Samples k = first .. last - 1 of every live lane (see the module docstring); returns the
    number of lanes still live. A lane that ends sets its ``live`` entry to 0.0 and writes (code, k)
    into its row of ``ends`` (code :data:`GOING` and k = the number of samples when it went to its
    end).

    slots : (law, sensor, feedback, safety, actuator, plant, parts, monitors) kernels
    params : (nominal model, gains, sensor, feedback, safety, actuator, true models over lanes
        (G, n + 1, 26, W), parts, tau_p, monitors, used): the model and gains shared, the others each
        lane's, as :func:`~exosmc.packing.lane_rows` (parts and monitors: tuples of them); used
        (2,) int64: the torque parts and the monitors in use (the first places of their tuples)
    states : (law state (lanes, S), law signals (lanes, R, n), previous torque (lanes, n), law work
        (lanes, W), then as lane rows: sensor, feedback, safety, safety work, actuator; the plant
        step's (lanes, S), parts (a tuple of lane rows), plant work (a tuple), monitors (a tuple of
        lane rows), loop state (lanes, :data:`LOOP_STATE`)), updated in place
    grid : (times (m,) s, q_d, dq_d, ddq_d (m, n)), shared
    record : (q, dq, q_m, dq_m, command, tau (lanes, m, n), signals (lanes, m, R, n)); dq, q_m, dq_m,
        command and signals may have no samples (a lean record: q and tau only), and are then not
        written
    buffers : (q, dq, q_m, dq_m, command (lanes, n), stage torques (lanes, substeps, 3, n), readings
        (lanes, R): the plant's measured interaction, which the plant step writes and the safety
        monitor reads); q, dq carry the state between calls
    dt : s; max_speed : rad/s, the divergence test's bound; live : (lanes,) 1.0 for a lane that goes
    on; ends : (lanes, 2) int64
    """
    law, sensor, feedback, safety, actuator, plant, parts, monitors = slots
    nominal, gains, sensor_p, feedback_p, safety_p, actuator_p, models, part_p, tau_p, monitor_p, used = params
    (law_state, signals, applied, law_work, sensor_s, feedback_s, safety_s, safety_work, actuator_s, plant_s,
     part_s, plant_work, monitor_s, loop_s) = states
    times, q_d, dq_d, ddq_d = grid
    q_rec, dq_rec, q_m_rec, dq_m_rec, command_rec, tau_rec, signals_rec = record
    q, dq, q_m, dq_m, command, stage_tau, readings = buffers
    steps = times.shape[0] - 1
    lanes, n = q.shape
    record_all = dq_rec.shape[1] != 0
    going = 0
    for l in range(lanes):
        if live[l] != 0.0:
            going += 1
    for k in range(first, last):
        if going == 0:
            break
        t = times[k]
        for l in range(lanes):
            if live[l] == 0.0:
                continue
            sensor(row(sensor_p, l), row(sensor_s, l), k, t, dt, q[l], dq[l], q_m[l], dq_m[l])
            if loop_s[l, 0] == 0.0:  # after a protective stop the law is off
                law(nominal, t, q_m[l], dq_m[l], q_d[k], dq_d[k], ddq_d[k], applied[l], gains, law_state[l], signals[l],
                    command[l], law_work[l])
            if safety(row(safety_p, l), row(safety_s, l), nominal, k, t, q_m[l], dq_m[l], q_d[k], command[l],
                      row(safety_work, l), readings[l]):
                loop_s[l, 0] = 1.0
            if not torque_finite(command[l]):
                ends[l, 0], ends[l, 1] = TORQUE_NOT_FINITE, k
                live[l] = 0.0
                going -= 1
                continue
            stopped = False
            for j in range(used[1]):
                code = monitors[j](row(monitor_p[j], l), row(monitor_s[j], l), 0, t, q[l], dq[l], command[l])
                if code != 0:
                    loop_s[l, 1], loop_s[l, 2] = j, code
                    stopped = True
                    break
            if stopped:
                ends[l, 0], ends[l, 1] = MONITOR_STOPPED, k
                live[l] = 0.0
                going -= 1
                continue
            tau = tau_rec[l, k]
            actuator(row(actuator_p, l), row(actuator_s, l), k, t, dt, command[l], stage_tau[l], tau)
            for i in range(n):
                q_rec[l, k, i] = q[l, i]
            if record_all:
                for i in range(n):
                    dq_rec[l, k, i] = dq[l, i]
                    q_m_rec[l, k, i] = q_m[l, i]
                    dq_m_rec[l, k, i] = dq_m[l, i]
                    command_rec[l, k, i] = command[l, i]
                for r in range(signals.shape[1]):
                    for i in range(n):
                        signals_rec[l, k, r, i] = signals[l, r, i]
            feedback(row(feedback_p, l), row(feedback_s, l), k, dt, command[l], tau, applied[l])
        if k == steps:
            for l in range(lanes):
                if live[l] != 0.0:
                    ends[l, 0], ends[l, 1] = GOING, steps + 1
                    live[l] = 0.0
            return 0
        plant(models, parts, used[0], part_p, part_s, tau_p, plant_s, k, times, q, dq, stage_tau, live, plant_work)
        for l in range(lanes):
            if live[l] == 0.0:
                continue
            if not state_within(q[l], dq[l], max_speed):
                ends[l, 0], ends[l, 1] = STATE_DIVERGED, k + 1
                live[l] = 0.0
                going -= 1
                continue
            for j in range(used[1]):
                code = monitors[j](row(monitor_p[j], l), row(monitor_s[j], l), 1, times[k + 1], q[l], dq[l], command[l])
                if code != 0:
                    loop_s[l, 1], loop_s[l, 2] = j, code
                    ends[l, 0], ends[l, 1] = MONITOR_STOPPED, k + 1
                    live[l] = 0.0
                    going -= 1
                    break
    return going


_input, _model = types.Array(float64, 1, "C", readonly=True), types.Array(float64, 2, "C", readonly=True)
_lanes, _cube, _tesseract = float64[:, ::1], float64[:, :, ::1], float64[:, :, :, ::1]
_kind = types.FunctionType
with warnings.catch_warnings():  # numba: first-class function types are experimental (known; see exosmc.jit)
    warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)
    #: The compiled body's signature: one for every batch of runs.
    SIGNATURE = int64(
        types.Tuple([_kind(LAW_SIGNATURE), _kind(SENSOR_SIGNATURE), _kind(FEEDBACK_SIGNATURE), _kind(SAFETY_SIGNATURE),
                     _kind(ACTUATOR_SIGNATURE), PLANT_STEP, PART_KERNELS,
                     types.UniTuple(_kind(MONITOR_SIGNATURE), MONITORS)]),
        types.Tuple([_model, _model, LANE_INPUTS, LANE_INPUTS, LANE_INPUTS, LANE_INPUTS,
                     types.Array(float64, 4, "C", readonly=True), PART_ARRAYS, LANE_INPUTS,
                     types.UniTuple(LANE_INPUTS, MONITORS), int64[::1]]),
        types.Tuple([_lanes, _cube, _lanes, _lanes, LANE_STATES, LANE_STATES, LANE_STATES, LANE_STATES, LANE_STATES,
                     _lanes, PART_STATES, STEP_WORK, types.UniTuple(LANE_STATES, MONITORS), _lanes]),
        types.Tuple([_input, _model, _model, _model]),
        types.Tuple([_cube, _cube, _cube, _cube, _cube, _cube, _tesseract]),
        types.Tuple([_lanes, _lanes, _lanes, _lanes, _lanes, _tesseract, _lanes]),
        float64, float64, int64, int64, float64[::1], types.Array(int64, 2, "C"))

#: The same body, run by the Python interpreter: the loop's reference mode.
interpreted_body = python_function(closed_loop)
# nogil: simulate_batch runs several of these at once, one per thread
closed_loop = compile_kernel(closed_loop, SIGNATURE, nogil=True, _nrt=False)

__all__ = ["COMPONENT_FAILED", "GOING", "LOOP_STATE", "MONITOR_STOPPED", "SIGNATURE", "STATE_DIVERGED", "TORQUE_NOT_FINITE",
           "closed_loop", "interpreted_body"]
