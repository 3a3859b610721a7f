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
from exosmc.packing import pack, row, table
from exosmc.plant.integrators import rk4_combine, rk4_stage
from exosmc.plant.parts.perturbation import BLOCK, perturbation_block
from exosmc.plant.slots import PLANT_STEP_SIGNATURE
from exosmc.simd import WIDTH

#: n-vectors of scratch per lane the plant step uses: u, x, v2, v3, v4, a1 .. a4 and a part's torque.
STEP_VECTORS = 10
_U, _X, _V2, _V3, _V4, _A1, _A2, _A3, _A4, _TORQUE = range(STEP_VECTORS)


def workspace(lanes: int, n: int) -> tuple:
    """The plant step's scratch for ``lanes`` lanes of n joints: (vectors (STEP_VECTORS, lanes, n),
    groups (G, 4, n, W): the state, velocity, drive and acceleration of each group of W =
    :data:`~exosmc.simd.WIDTH` lanes for the rigid-body kernels, their scratch (G, S, W)), with
    G = ceil(lanes / W)."""
    groups = -(-lanes // WIDTH)
    return (np.zeros((STEP_VECTORS, lanes, n)), np.zeros((groups, 4, n, WIDTH)),
            np.zeros((groups, rbd_kernels.workspace_size(n), WIDTH)))


def lane_models(models: list) -> np.ndarray:
    """The true rigid bodies of the lanes, each (n + 1, 26) packed, as the rigid-body kernels take
    them over lanes: (G, n + 1, 26, W), read-only; a group's unused lanes repeat the last model."""
    groups = -(-len(models) // WIDTH)
    padded = list(models) + [models[-1]] * (groups * WIDTH - len(models))
    stacked = np.stack([np.stack(padded[g * WIDTH:(g + 1) * WIDTH], axis=-1) for g in range(groups)])
    stacked = np.ascontiguousarray(stacked, dtype=float)
    stacked.setflags(write=False)
    return stacked


def plant_accelerations(models, parts, used, part_params, part_states, t, x, v, u, live, work, a_out):
    """Per lane l: ddq of D(q) ddq + C(q, dq) dq + G(q) = u + sum of the torque parts, at x[l], v[l],
    written into a_out[l] (rad/s^2); lanes not ``live`` are not asked of their parts.

    models : (G, n + 1, 26, W) the true rigid bodies over lanes (:func:`lane_models`); parts, the
    first ``used`` of which are called, part_params, part_states: the torque parts' kernels (:data:`~exosmc.plant.slots.TORQUE_PART_SIGNATURE`)
    and, per part, every lane's parameters and state (:func:`~exosmc.packing.lane_rows`); t s; x, v (lanes, n) rad, rad/s; u (lanes,
    n) N m, the actuator torque plus tau_p; live (lanes,) 1.0 for a lane that goes on; work: the
    :func:`workspace`. The rigid body is one kernel (:func:`exosmc.model.rbd_kernels.forward_dynamics`)
    over every group of WIDTH lanes, each lane's bits those of the kernel on that lane alone.
    """
    vectors, groups, dynamics = work
    torque = vectors[_TORQUE]
    lanes, n = x.shape
    for l in range(lanes):
        g, j = l // WIDTH, l % WIDTH
        if live[l] != 0.0:
            for i in range(n):
                groups[g, 2, i, j] = u[l, i]
            for p in range(used):
                parts[p](row(part_params[p], l), row(part_states[p], l), t, x[l], v[l], torque[l])
                for i in range(n):
                    if torque[l, i] != 0.0:  # adding 0.0 would change nothing but a -0.0
                        groups[g, 2, i, j] += torque[l, i]
        for i in range(n):
            groups[g, 0, i, j] = x[l, i]
            groups[g, 1, i, j] = v[l, i]
    for g in range(groups.shape[0]):
        rbd_kernels.forward_dynamics(models[g], groups[g, 0], groups[g, 1], groups[g, 2], groups[g, 3], dynamics[g])
    for l in range(lanes):
        g, j = l // WIDTH, l % WIDTH
        for i in range(n):
            a_out[l, i] = groups[g, 3, i, j]


plant_accelerations = compile_kernel(plant_accelerations, inline="always")


def _drive(stage_tau, tau_p, j, row, stage, live, u):
    """u[l] = the actuator's torque at a stage of substep j plus tau_p's (row ``row`` of the lane's
    block of tau_p stages), for every live lane."""
    lanes, n = u.shape
    for l in range(lanes):
        if live[l] != 0.0:
            for i in range(n):
                u[l, i] = stage_tau[l, j, stage, i] + tau_p[l, 1 + (row * 3 + stage) * n + i]


_drive = compile_kernel(_drive, inline="always")


def _stages(q, dq, v_prev, a_prev, c, x_out, v_out, live):
    """:func:`~exosmc.plant.integrators.rk4_stage` of every live lane (rows of the (lanes, n) arrays)."""
    for l in range(q.shape[0]):
        if live[l] != 0.0:
            rk4_stage(q[l], dq[l], v_prev[l], a_prev[l], c, x_out[l], v_out[l])


_stages = compile_kernel(_stages, inline="always")


def rk4_plant_step(models, parts, used, part_params, part_states, t, q, dq, stage_tau, j, tau_p, row, h, live, work):
    """One Runge-Kutta step of every live lane from t s, in place on q, dq (lanes, n).

    stage_tau : (lanes, substeps, 3, n) N m, the actuator's torque at the start, middle and end of
    each substep (this step is substep j); tau_p : the plant step's state (lanes, S), whose row
    ``row`` of stage torques is this step's; h s; the rest as in :func:`plant_accelerations`.
    """
    vectors = work[0]
    u, x, v2, v3, v4 = vectors[_U], vectors[_X], vectors[_V2], vectors[_V3], vectors[_V4]
    a1, a2, a3, a4 = vectors[_A1], vectors[_A2], vectors[_A3], vectors[_A4]
    half = 0.5 * h
    _drive(stage_tau, tau_p, j, row, 0, live, u)
    plant_accelerations(models, parts, used, part_params, part_states, t, q, dq, u, live, work, a1)
    _stages(q, dq, dq, a1, half, x, v2, live)
    _drive(stage_tau, tau_p, j, row, 1, live, u)
    plant_accelerations(models, parts, used, part_params, part_states, t + half, x, v2, u, live, work, a2)
    _stages(q, dq, v2, a2, half, x, v3, live)
    plant_accelerations(models, parts, used, part_params, part_states, t + half, x, v3, u, live, work, a3)
    _stages(q, dq, v3, a3, h, x, v4, live)
    _drive(stage_tau, tau_p, j, row, 2, live, u)
    plant_accelerations(models, parts, used, part_params, part_states, t + h, x, v4, u, live, work, a4)
    for l in range(q.shape[0]):
        if live[l] != 0.0:
            rk4_combine(q[l], dq[l], v2[l], v3[l], v4[l], a1[l], a2[l], a3[l], a4[l], h, q[l], dq[l])


rk4_plant_step = compile_kernel(rk4_plant_step)


def perturbation_stages(tau_p, state, k, times, h, substeps, live):
    """Form each live lane's block of tau_p stage torques that holds sample k, if it is not the one
    in its state already; returns the row of sample k's first substep in the block.

    tau_p : each lane's tables (lane rows) of :func:`~exosmc.plant.parts.perturbation.perturbation_block`;
    state : (lanes, >= :func:`step_state_size`), the block's index + 1 then its (BLOCK * substeps, 3,
    n) stage torques N m; times : (m,) s; h s, the substep; live : (lanes,)."""
    n = (state.shape[1] - 1) // (BLOCK * substeps * 3)
    block = k // BLOCK
    for l in range(state.shape[0]):
        if live[l] != 0.0 and block != int(state[l, 0]) - 1:
            start = block * BLOCK
            p = row(tau_p, l)
            perturbation_block(table(p, 0), table(p, 1), table(p, 2), table(p, 3)[0], table(p, 4), table(p, 5)[0, 0],
                               times, start, min(BLOCK, times.shape[0] - 1 - start), h, substeps,
                               state[l, 1:1 + BLOCK * substeps * 3 * n].reshape((BLOCK * substeps, 3, n)))
            state[l, 0] = block + 1.0
    return (k - block * BLOCK) * substeps


perturbation_stages = compile_kernel(perturbation_stages, inline="always")


def plant_step(models, parts, used, part_params, part_states, tau_p, state, k, times, q, dq, stage_tau, live, work):
    """Every live lane's plant from sample k to k + 1, in place on q, dq (lanes, n):
    ``stage_tau.shape[1]`` RK4 steps under the actuator's torque ``stage_tau`` (lanes, substeps, 3,
    n) N m at every stage.

    tau_p : each lane's tables (lane rows) of :func:`~exosmc.plant.parts.perturbation.perturbation_block`
    (:func:`pack_perturbation`); state : (lanes, :func:`step_state_size`), each lane's block of
    tau_p in use (its index, then its stage torques), formed as the run reaches it
    (:func:`perturbation_stages`); times : (m,) s the sample grid (uniform); live : (lanes,) 1.0 for
    a lane that goes on; work : :func:`workspace`.
    """
    substeps = stage_tau.shape[1]
    h = (times[1] - times[0]) / substeps
    base = perturbation_stages(tau_p, state, k, times, h, substeps, live)
    t = times[k]
    for j in range(substeps):
        rk4_plant_step(models, parts, used, part_params, part_states, t + j * h, q, dq, stage_tau, j, state, base + j,
                       h, live, work)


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
