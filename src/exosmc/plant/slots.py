"""The plant's slot in the closed loop: the signatures of a torque part's kernel and of the plant
step, and the padding of a plant's torque parts to a fixed count.

A torque part with a kernel (friction, the end stops, one of your own) is a function of
:data:`TORQUE_PART_SIGNATURE`::

    part(params, state, t, q, dq, out) -> None
        params  (P,)  read-only, the part's tables packed by :func:`exosmc.packing.pack`
        state   (S,)  the part's memory during a run (fresh for each run)
        t       s, the Runge-Kutta stage's time
        q, dq   (n,) rad, rad/s, the stage's state
        out     (n,) N m, written: the joint torque the part adds (friction: minus its torque)

The plant step (:func:`exosmc.plant.kernels.plant_step`) calls every part at every stage, lane
by lane; the built-in friction and end stops run instead in their lane form, from the same source,
over groups of lanes (:data:`exosmc.plant.kernels.LANE_FORMS`). A plant has at most
:data:`TORQUE_PARTS` parts with kernels (the rest of the tuple is :func:`no_torque`), so one
compiled loop serves every plant.
"""

from __future__ import annotations

import numpy as np
from numba import float64, int64, types

from exosmc.jit import compile_kernel

#: Torque parts with kernels a plant may have (the loop's tuple of parts has this length).
TORQUE_PARTS = 4

_input = types.Array(float64, 1, "C", readonly=True)
_vector, _lanes = float64[::1], float64[:, ::1]

#: The signature of a torque part's kernel (see the module docstring).
TORQUE_PART_SIGNATURE = types.void(_input, _vector, float64, _input, _input, _vector)
TORQUE_PART = types.FunctionType(TORQUE_PART_SIGNATURE)
#: Every lane's array of one slot, end to end, and where each starts (:func:`exosmc.packing.lane_rows`).
LANE_INPUTS = types.Tuple([_input, int64[::1]])
LANE_STATES = types.Tuple([_vector, int64[::1]])
#: The tuples of the plant step: the parts' kernels, their parameters and their states (lane rows).
PART_KERNELS = types.UniTuple(TORQUE_PART, TORQUE_PARTS)
PART_ARRAYS = types.UniTuple(LANE_INPUTS, TORQUE_PARTS)
PART_STATES = types.UniTuple(LANE_STATES, TORQUE_PARTS)
#: The plant step's scratch (:func:`exosmc.plant.kernels.workspace`).
STEP_WORK = types.Tuple([float64[:, :, ::1], float64[:, :, :, ::1], float64[:, :, ::1], float64[:, :, :, :, ::1],
                         int64[::1]])

#: plant_step(models, parts, used, part_params, part_states, tau_p, state, k, times, q, dq, stage_tau, live, work),
#: every lane at once: models (G, n + 1, 26, W); used: the parts called (the first of the tuple); tau_p lane rows; state, q, dq (lanes, .); stage_tau
#: (lanes, substeps, 3, n); live (lanes,) (see :func:`exosmc.plant.kernels.plant_step`).
PLANT_STEP_SIGNATURE = types.void(types.Array(float64, 4, "C", readonly=True), PART_KERNELS, int64, PART_ARRAYS,
                                  PART_STATES,
                                  LANE_INPUTS, _lanes, int64, _input, _lanes, _lanes, float64[:, :, :, ::1], _input,
                                  STEP_WORK)
PLANT_STEP = types.FunctionType(PLANT_STEP_SIGNATURE)


def no_torque(params, state, t, q, dq, out):
    """The part in an unused place of the tuple: no torque."""
    for i in range(out.shape[0]):
        out[i] = 0.0


no_torque = compile_kernel(no_torque, TORQUE_PART_SIGNATURE)

_EMPTY = np.zeros(1)
_EMPTY.setflags(write=False)


def padded_parts(parts: list) -> tuple:
    """(kernels, params, states) of one run: ``parts`` [(kernel, params, state), ...] padded with
    :func:`no_torque` to :data:`TORQUE_PARTS` places (ValueError beyond)."""
    if len(parts) > TORQUE_PARTS:
        raise ValueError(f"a plant has at most {TORQUE_PARTS} torque parts with kernels, not {len(parts)}")
    filler = [(no_torque, _EMPTY, np.zeros(1))] * (TORQUE_PARTS - len(parts))
    kernels, params, states = zip(*(list(parts) + filler))
    return tuple(kernels), tuple(params), tuple(states)


__all__ = ["LANE_INPUTS", "LANE_STATES", "PART_ARRAYS", "PART_KERNELS", "PART_STATES", "PLANT_STEP", "PLANT_STEP_SIGNATURE", "STEP_WORK", "TORQUE_PART",
           "TORQUE_PARTS", "TORQUE_PART_SIGNATURE", "no_torque", "padded_parts"]
