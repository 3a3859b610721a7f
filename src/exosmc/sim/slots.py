"""The slots of the closed loop and the signature of each slot kind's kernel.

One sample of the loop (:func:`exosmc.sim.closed_loop.closed_loop`) passes through a fixed chain
of slots; each holds a component given as a kernel, its read-only parameters (its tables packed by
:func:`exosmc.packing.pack`) and a state array made fresh for each run::

    sensor -> law -> safety monitor -> monitors (torque) -> actuator -> record -> torque feedback
           -> plant step (rigid body + torque parts + tau_p) -> monitors (state)

========== ===================================================================================
slot       kernel signature (``params`` (P,) read-only, ``state`` (S,) the run's memory)
========== ===================================================================================
sensor     ``sensor(params, state, k, t, dt, q, dq, q_out, dq_out)``: what the controller measures
law        :data:`exosmc.control.kernel.LAW_SIGNATURE` (``model`` and ``gains`` are its params)
safety     ``safety(params, state, model, k, t, q_m, dq_m, q_d, command, work, reading) -> bool``:
           may replace ``command`` in place; True once it has stopped the run (the law is then
           off); ``reading`` (R,) the plant's measured interaction (the strapped wearer's cuff load
           cells, C x [force N, moment N m]; R = 0 without)
monitor    ``monitor(params, state, phase, t, q, dq, tau) -> int``: 0 to go on, a code > 0 to stop
           (phase 0: the command of sample k in ``tau``, the true state at t_k; phase 1: the true
           state reached at t_k+1)
actuator   ``actuator(params, state, k, t, dt, command, stage_out, applied_out)``: the torque at
           every Runge-Kutta component of the sample (substeps, 3, n) and its sample average (n,)
feedback   ``feedback(params, state, k, dt, command, tau, out)``: the previous torque a law that
           asks for it is given (its command, or a torque sensor's reading of ``tau``)
plant      :data:`exosmc.plant.slots.PLANT_STEP_SIGNATURE`, with the torque parts'
           :data:`~exosmc.plant.slots.TORQUE_PART_SIGNATURE`
========== ===================================================================================

k is the sample, t its time s, dt the period s; vectors are (n,) in rad, rad/s or N m. A component
object describes itself and packs its slot (``slot(run)`` -> kernel, params, state); it holds no
per-run state, so runs on several threads share it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import boolean, float64, int64, types

from exosmc.jit import compile_kernel

_input = types.Array(float64, 1, "C", readonly=True)
_model = types.Array(float64, 2, "C", readonly=True)
_vector = float64[::1]

SENSOR_SIGNATURE = types.void(_input, _vector, int64, float64, float64, _input, _input, _vector, _vector)
SAFETY_SIGNATURE = boolean(_input, _vector, _model, int64, float64, _input, _input, _input, _vector, _vector, _input)
MONITOR_SIGNATURE = int64(_input, _vector, int64, float64, _input, _input, _input)
ACTUATOR_SIGNATURE = types.void(_input, _vector, int64, float64, float64, _input, float64[:, :, ::1], _vector)
FEEDBACK_SIGNATURE = types.void(_input, _vector, int64, float64, _input, _input, _vector)

#: Monitors with kernels a run may have (the loop's tuple of monitors has this length).
MONITORS = 2


def no_safety(params, state, model, k, t, q_m, dq_m, q_d, command, work, reading):
    """The safety slot of a run without a safety monitor: never stops."""
    return False


def no_monitor(params, state, phase, t, q, dq, tau):
    """A monitor in an unused place of the tuple: always goes on."""
    return 0


no_safety = compile_kernel(no_safety, SAFETY_SIGNATURE)
no_monitor = compile_kernel(no_monitor, MONITOR_SIGNATURE)


@dataclass(frozen=True)
class RunFacts:
    """What a component needs to pack its slot for one run.

    Attributes
    ----------
    n : int
        Joints.
    samples : int
        Samples of the run (m).
    dt : float
        s, the sampling period.
    substeps : int
        RK4 steps per sample.
    rng : numpy.random.Generator or None
        The run's generator for the components' noise and jitter.
    faults : dict
        The run's fault tables by kind of component: ``"encoder"`` and ``"drive"`` (F, 5).
    nominal : exosmc.model.Robot or None
        The controller's nominal model (the safety monitor's limits and hold), None without one.
    funnel : (m, n) ndarray or None
        The controller's funnel bound at every sample, rad.
    readings : int
        Floats the plant's measured interaction holds (the strapped wearer's load cells: 6 a
        cuff), 0 without.
    reference : (q_d, dq_d, ddq_d) or None
        The task's reference at every sample, each (m, n) (what a velocity estimator is designed
        from), None when not known.
    """

    n: int
    samples: int
    dt: float
    substeps: int
    rng: object = None
    faults: dict = None
    nominal: object = None
    funnel: object = None
    readings: int = 0
    reference: tuple | None = None

    def fault_table(self, kind: str) -> np.ndarray:
        """The (F, 5) fault table of one kind of component (no rows when none)."""
        table = (self.faults or {}).get(kind)
        return np.zeros((0, 5)) if table is None else table


__all__ = ["ACTUATOR_SIGNATURE", "FEEDBACK_SIGNATURE", "MONITORS", "MONITOR_SIGNATURE", "RunFacts",
           "SAFETY_SIGNATURE", "SENSOR_SIGNATURE", "no_monitor", "no_safety"]
