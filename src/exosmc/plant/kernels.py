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
from exosmc.packing import pack, row, table, unpack
from exosmc.plant.integrators import rk4_combine, rk4_stage
from exosmc.plant.parts.friction import friction_lanes, friction_part
from exosmc.plant.parts.hard_stops import hard_stop_part, hard_stop_torque
from exosmc.plant.parts.perturbation import BLOCK, perturbation_block
from exosmc.plant.slots import PLANT_STEP_SIGNATURE, TORQUE_PARTS
from exosmc.simd import WIDTH, get, plus_nonzero, put

#: n-vectors of scratch per lane the plant step uses: a stage's x and v, and a part's torque.
STEP_VECTORS = 3
_X, _V, _TORQUE = range(STEP_VECTORS)
#: Slots of a group's (n, W) arrays in the plant step's scratch (G, GROUP_SLOTS, n, W): the
#: substep's start q, dq; the stage state x, v2, v3, v4; the drive's torque (actuator plus tau_p)
#: and the rigid body's (the drive plus the torque parts); a part's torque over lanes; the
#: accelerations a1 .. a4. q, dq are gathered from the lanes once a sample and carried through its
#: substeps in place.
GROUP_SLOTS = 13
(_GQ, _GDQ, _GX, _GV2, _GV3, _GV4, _GDRIVE, _GU, _GT, _GA1, _GA2, _GA3, _GA4) = range(GROUP_SLOTS)


#: Codes of a torque part's form in the plant step's ``forms``: lane by lane (its kernel on each live
#: lane), or the lane form of the friction or of the end stops (from the source of their kernels).
BY_LANE, FRICTION_FORM, HARD_STOP_FORM = 0, 1, 2
#: The torque parts the plant step runs over groups of lanes, by kernel: their form's code and the
#: rows of their table.
LANE_FORMS = {friction_part: (FRICTION_FORM, 3), hard_stop_part: (HARD_STOP_FORM, 4)}
#: Rows of a part's lane table (the most a lane form takes).
TABLE_ROWS = 4


def workspace(lanes: int, n: int, parts=(), params=()) -> tuple:
    """The plant step's scratch for ``lanes`` lanes of n joints: (vectors (STEP_VECTORS, lanes, n),
    groups (G, GROUP_SLOTS, n, W): the Runge-Kutta step of each group of W =
    :data:`~exosmc.simd.WIDTH` lanes, the rigid-body kernels' scratch (G, S, W), tables
    (TORQUE_PARTS, G, TABLE_ROWS, n, W): the lane table of each part with a lane form, forms
    (TORQUE_PARTS,) int64: :data:`BY_LANE` for a part run lane by lane, else its lane form's code
    (:data:`LANE_FORMS`)), with G = ceil(lanes / W).

    parts : the kernels of the torque parts in use; params : per part, every lane's packed
    parameters (the table of a part with a lane form is its first; a group's unused lanes repeat
    the last lane's)."""
    groups = -(-lanes // WIDTH)
    places = max(TORQUE_PARTS, len(parts))  # more parts than the compiled loop's places: interpreted
    tables = np.zeros((places, groups, TABLE_ROWS, n, WIDTH))
    forms = np.full(places, BY_LANE, dtype=np.int64)
    for p, (kernel, each) in enumerate(zip(parts, params)):
        form = LANE_FORMS.get(kernel)
        if form is None:
            continue
        forms[p] = form[0]
        rows = [unpack(packed)[0] for packed in each]
        rows += [rows[-1]] * (groups * WIDTH - len(rows))
        for l, table_ in enumerate(rows):
            tables[p, l // WIDTH, :form[1], :, l % WIDTH] = table_
    return (np.zeros((STEP_VECTORS, lanes, n)), np.zeros((groups, GROUP_SLOTS, n, WIDTH)),
            np.zeros((groups, rbd_kernels.workspace_size(n), WIDTH)), tables, forms)


def lane_models(models: list) -> np.ndarray:
    """The true rigid bodies of the lanes, each (n + 1, 26) packed, as the rigid-body kernels take
    them over lanes: (G, n + 1, 26, W), read-only; a group's unused lanes repeat the last model."""
    groups = -(-len(models) // WIDTH)
    padded = list(models) + [models[-1]] * (groups * WIDTH - len(models))
    stacked = np.stack([np.stack(padded[g * WIDTH:(g + 1) * WIDTH], axis=-1) for g in range(groups)])
    stacked = np.ascontiguousarray(stacked, dtype=float)
    stacked.setflags(write=False)
    return stacked


def plant_accelerations(models, parts, used, part_params, part_states, t, live, work, x, v, a):
    """Per lane: ddq of D(q) ddq + C(q, dq) dq + G(q) = u + sum of the torque parts, at the stage
    state in group slots ``x``, ``v`` (rad, rad/s), written into group slot ``a`` (rad/s^2); u is
    the drive's torque in its group slot (the actuator's plus tau_p, N m).

    models : (G, n + 1, 26, W) the true rigid bodies over lanes (:func:`lane_models`); parts, the
    first ``used`` of which are called, part_params, part_states: the torque parts' kernels (:data:`~exosmc.plant.slots.TORQUE_PART_SIGNATURE`)
    and, per part, every lane's parameters and state (:func:`~exosmc.packing.lane_rows`); t s;
    live (lanes,) 1.0 for a lane that goes on; work: the :func:`workspace`. A part with a lane
    form (friction, the end stops) runs over every group at once from its lane table, the others
    lane by lane, live lanes only (a lane not live gets accelerations that are not used). The
    rigid body is one kernel (:func:`exosmc.model.rbd_kernels.forward_dynamics`) over every group
    of WIDTH lanes; each lane's bits are those of the kernels on that lane alone.
    """
    vectors, groups, dynamics, tables, forms = work
    lanes, n = vectors.shape[1], vectors.shape[2]
    torque_in = _GDRIVE if used == 0 else _GU  # without parts the rigid body takes the drive's torque as it is
    if used > 0:
        for g in range(groups.shape[0]):
            drive, u = groups[g, _GDRIVE], groups[g, _GU]
            for i in range(n):
                put(u, i, get(drive, i))
    xs, vs, torque = vectors[_X], vectors[_V], vectors[_TORQUE]
    for p in range(used):
        form = forms[p]
        if form != BY_LANE:
            for g in range(groups.shape[0]):
                out, u = groups[g, _GT], groups[g, _GU]
                if form == FRICTION_FORM:
                    friction_lanes(tables[p, g], groups[g, v], out)
                else:
                    hard_stop_torque(tables[p, g], groups[g, x], groups[g, v], out)
                for i in range(n):
                    put(u, i, plus_nonzero(get(u, i), get(out, i)))
            continue
        for l in range(lanes):
            if live[l] != 0.0:
                g, j = l // WIDTH, l % WIDTH
                for i in range(n):  # the lane's stage state as the part takes it, (n,) each
                    xs[l, i] = groups[g, x, i, j]
                    vs[l, i] = groups[g, v, i, j]
                parts[p](row(part_params[p], l), row(part_states[p], l), t, xs[l], vs[l], torque[l])
                for i in range(n):
                    groups[g, _GU, i, j] = plus_nonzero(groups[g, _GU, i, j], torque[l, i])
    for g in range(groups.shape[0]):
        rbd_kernels.forward_dynamics(models[g], groups[g, x], groups[g, v], groups[g, torque_in], groups[g, a],
                                     dynamics[g])


plant_accelerations = compile_kernel(plant_accelerations, inline="always")


def _drive(stage_tau, tau_p, j, row, stage, live, groups):
    """The drive's group slot = the actuator's torque at a stage of substep j plus tau_p's (row
    ``row`` of the lane's block of tau_p stages), for every live lane."""
    lanes, n = stage_tau.shape[0], stage_tau.shape[3]
    for l in range(lanes):
        if live[l] != 0.0:
            g, k = l // WIDTH, l % WIDTH
            for i in range(n):
                groups[g, _GDRIVE, i, k] = stage_tau[l, j, stage, i] + tau_p[l, 1 + (row * 3 + stage) * n + i]


_drive = compile_kernel(_drive, inline="always")


def _stages(groups, velocity, acceleration, c, x_out, v_out):
    """:func:`~exosmc.plant.integrators.rk4_stage` of every group, over its lanes (group slots)."""
    for g in range(groups.shape[0]):
        rk4_stage(groups[g, _GQ], groups[g, _GDQ], groups[g, velocity], groups[g, acceleration], c, groups[g, x_out],
                  groups[g, v_out])


_stages = compile_kernel(_stages, inline="always")


def rk4_plant_step(models, parts, used, part_params, part_states, t, stage_tau, j, tau_p, row, h, live, work):
    """One Runge-Kutta step of every group of lanes from t s, in place on the groups' q, dq slots
    (:func:`plant_step` gathers them from the lanes and writes the live lanes' back).

    stage_tau : (lanes, substeps, 3, n) N m, the actuator's torque at the start, middle and end of
    each substep (this step is substep j); tau_p : the plant step's state (lanes, S), whose row
    ``row`` of stage torques is this step's; h s; the rest as in :func:`plant_accelerations`.
    Each lane's arithmetic is that of :mod:`~exosmc.plant.integrators` on the lane alone.
    """
    groups = work[1]
    half = 0.5 * h
    _drive(stage_tau, tau_p, j, row, 0, live, groups)
    plant_accelerations(models, parts, used, part_params, part_states, t, live, work, _GQ, _GDQ, _GA1)
    _stages(groups, _GDQ, _GA1, half, _GX, _GV2)
    _drive(stage_tau, tau_p, j, row, 1, live, groups)
    plant_accelerations(models, parts, used, part_params, part_states, t + half, live, work, _GX, _GV2, _GA2)
    _stages(groups, _GV2, _GA2, half, _GX, _GV3)
    plant_accelerations(models, parts, used, part_params, part_states, t + half, live, work, _GX, _GV3, _GA3)
    _stages(groups, _GV3, _GA3, h, _GX, _GV4)
    _drive(stage_tau, tau_p, j, row, 2, live, groups)
    plant_accelerations(models, parts, used, part_params, part_states, t + h, live, work, _GX, _GV4, _GA4)
    for g in range(groups.shape[0]):
        rk4_combine(groups[g, _GQ], groups[g, _GDQ], groups[g, _GV2], groups[g, _GV3], groups[g, _GV4], groups[g, _GA1],
                    groups[g, _GA2], groups[g, _GA3], groups[g, _GA4], h, groups[g, _GQ], groups[g, _GDQ])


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
    groups = work[1]
    lanes, n = q.shape
    for l in range(lanes):
        g, i_lane = l // WIDTH, l % WIDTH
        for i in range(n):
            groups[g, _GQ, i, i_lane] = q[l, i]
            groups[g, _GDQ, i, i_lane] = dq[l, i]
    for j in range(substeps):
        rk4_plant_step(models, parts, used, part_params, part_states, t + j * h, stage_tau, j, state, base + j, h,
                       live, work)
    for l in range(lanes):
        if live[l] != 0.0:
            g, i_lane = l // WIDTH, l % WIDTH
            for i in range(n):
                q[l, i] = groups[g, _GQ, i, i_lane]
                dq[l, i] = groups[g, _GDQ, i, i_lane]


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
