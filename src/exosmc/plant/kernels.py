"""The true plant as compiled kernels over plain arrays: its acceleration, one Runge-Kutta step,
and :func:`plant_step`, the plant's slot of the closed loop (one sample).

A plant is described by a :class:`PlantKernel`: the packed true rigid body (the parameter parts
only change it), its torque parts with kernels (friction, the end stops, your own: see
:mod:`exosmc.plant.slots`) and the tau_p tables. tau_p is formed a block of samples at a time by
:func:`~exosmc.plant.parts.perturbation.perturbation_block`, inside :func:`plant_step` only. A part
without a kernel runs through an adapter, in the reference mode of the loop
(:mod:`exosmc.plant.adapters`), where these same functions run interpreted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exosmc.jit import compile_kernel
from exosmc.model import rbd_kernels
from exosmc.packing import pack, table
from exosmc.plant.integrators import rk4_combine, rk4_stage
from exosmc.plant.parts.perturbation import BLOCK, perturbation_block
from exosmc.plant.slots import PLANT_STEP_SIGNATURE

#: n-vectors of scratch :func:`rk4_plant_step` uses before the dynamics' own.
STEP_VECTORS = 11


def workspace_size(n: int) -> int:
    """Floats of scratch :func:`rk4_plant_step` needs for n joints."""
    return STEP_VECTORS * n + rbd_kernels.workspace_size(n)


def plant_acceleration(model, parts, part_params, part_states, t, q, dq, u, ddq_out, work):
    """ddq of D(q) ddq + C(q, dq) dq + G(q) = u + sum of the torque parts, (n,) rad/s^2, written
    into ``ddq_out``.

    model : (n + 1, 26) the true rigid body, packed; parts, part_params, part_states: the torque
    parts' kernels (:data:`~exosmc.plant.slots.TORQUE_PART_SIGNATURE`), parameters and states, in
    the plant's order; t s; q, dq (n,) rad, rad/s; u (n,) N m, the actuator torque plus tau_p;
    work: scratch of 2 n + the dynamics' size.
    """
    n = q.shape[0]
    drive, torque = work[:n], work[n:2 * n]
    for i in range(n):
        drive[i] = u[i]
    for j in range(len(parts)):
        parts[j](part_params[j], part_states[j], t, q, dq, torque)
        for i in range(n):
            if torque[i] != 0.0:  # adding 0.0 would change nothing but a -0.0
                drive[i] += torque[i]
    rbd_kernels.forward_dynamics(model, q, dq, drive, ddq_out, work[2 * n:])


plant_acceleration = compile_kernel(plant_acceleration, inline="always")


def rk4_plant_step(model, parts, part_params, part_states, t, q, dq, tau, tau_p, h, work):
    """One Runge-Kutta step of the plant from t s, in place on q, dq.

    tau : (3, n) N m, the actuator torque at the step's start, middle and end; tau_p : (3, n) N m,
    the time-only torques at the same times (a row block of
    :func:`~exosmc.plant.parts.perturbation.perturbation_block`); the parts as in
    :func:`plant_acceleration`; h s; work: :func:`workspace_size`.
    """
    n = q.shape[0]
    u, x = work[0:n], work[n:2 * n]
    v2, v3, v4 = work[2 * n:3 * n], work[3 * n:4 * n], work[4 * n:5 * n]
    a1, a2, a3, a4 = work[5 * n:6 * n], work[6 * n:7 * n], work[7 * n:8 * n], work[8 * n:9 * n]
    rest = work[9 * n:]
    half = 0.5 * h
    for i in range(n):
        u[i] = tau[0, i] + tau_p[0, i]
    plant_acceleration(model, parts, part_params, part_states, t, q, dq, u, a1, rest)
    rk4_stage(q, dq, dq, a1, half, x, v2)
    for i in range(n):
        u[i] = tau[1, i] + tau_p[1, i]
    plant_acceleration(model, parts, part_params, part_states, t + half, x, v2, u, a2, rest)
    rk4_stage(q, dq, v2, a2, half, x, v3)
    plant_acceleration(model, parts, part_params, part_states, t + half, x, v3, u, a3, rest)
    rk4_stage(q, dq, v3, a3, h, x, v4)
    for i in range(n):
        u[i] = tau[2, i] + tau_p[2, i]
    plant_acceleration(model, parts, part_params, part_states, t + h, x, v4, u, a4, rest)
    rk4_combine(q, dq, v2, v3, v4, a1, a2, a3, a4, h, q, dq)


rk4_plant_step = compile_kernel(rk4_plant_step)


def plant_step(model, parts, part_params, part_states, tau_p, state, k, times, q, dq, stage_tau, work):
    """The plant from sample k to k + 1, in place on q, dq (n,): ``stage_tau.shape[0]`` RK4 steps
    under the actuator's torque ``stage_tau`` (substeps, 3, n) N m at every stage.

    tau_p : the packed tables of :func:`~exosmc.plant.parts.perturbation.perturbation_block`
    (:func:`pack_perturbation`); state : :func:`step_state_size` floats, the block of tau_p in use
    (its index, then its stage torques), formed as the run reaches it; times : (m,) s the sample
    grid (uniform); work : :func:`workspace_size`.
    """
    substeps = stage_tau.shape[0]
    n = q.shape[0]
    h = (times[1] - times[0]) / substeps
    stages = state[1:].reshape((BLOCK * substeps, 3, n))
    block = k // BLOCK
    if block != int(state[0]) - 1:
        start = block * BLOCK
        perturbation_block(table(tau_p, 0), table(tau_p, 1), table(tau_p, 2), table(tau_p, 3)[0], table(tau_p, 4),
                           table(tau_p, 5)[0, 0], times, start, min(BLOCK, times.shape[0] - 1 - start), h, substeps,
                           stages)
        state[0] = block + 1.0
    base = (k - block * BLOCK) * substeps
    t = times[k]
    for j in range(substeps):
        rk4_plant_step(model, parts, part_params, part_states, t + j * h, q, dq, stage_tau[j], stages[base + j], h,
                       work)


plant_step = compile_kernel(plant_step, PLANT_STEP_SIGNATURE)


def step_state_size(n: int, substeps: int) -> int:
    """Floats of the plant step's state: the index of the tau_p block in use and its stage torques."""
    return 1 + BLOCK * substeps * 3 * n


def pack_perturbation(amplitude, omega, phase, step_time, step_amplitude, scale) -> np.ndarray:
    """tau_p's tables (:meth:`~exosmc.plant.parts.perturbation.ExternalPerturbation.tables`) packed
    for :func:`plant_step`."""
    return pack(amplitude, omega, phase, np.reshape(step_time, (1, -1)), step_amplitude, scale)


@dataclass(frozen=True)
class PlantKernel:
    """What the plant's slot of the closed loop takes.

    Attributes
    ----------
    model : (n + 1, 26) ndarray
        The true rigid body, packed.
    parts : list of (kernel, params, state factory)
        The torque parts with kernels, in the plant's order: the kernel, its packed parameters and
        a function of n giving a fresh state for a run.
    perturbation : (P,) ndarray
        tau_p's tables packed (:func:`pack_perturbation`; no term when the plant has none).
    """

    model: np.ndarray
    parts: tuple
    perturbation: np.ndarray


def no_perturbation(n: int) -> tuple:
    """The tau_p tables of a plant without external torques."""
    empty = np.zeros((0, n))
    return empty, empty, empty, np.zeros(0), np.zeros((0, n)), 0.0
