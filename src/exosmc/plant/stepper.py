"""Fixed-step integration of a plant over a run's sample grid, torque held (zero-order hold).

Three steppers, from fastest to most general:

- :class:`KernelStepper`, for a plant whose parts all have kernels: the compiled plant step
  (:func:`exosmc.plant.kernels.rk4_plant_step`), tau_p formed a block of samples at a time by
  :func:`~exosmc.plant.parts.perturbation.perturbation_block`: what the compiled closed loop does;
- :class:`Stepper`, for a plant with a Python torque part: tau_p sampled ahead, a block at a time,
  at every Runge-Kutta stage time formed as :func:`rk4_step` forms them; equal to the plain loop's
  bit for bit (tested);
- :class:`PlainStepper`, for any object with ``acceleration(t, q, dq, tau)``.
"""

from __future__ import annotations

import numpy as np

from exosmc.plant import kernels
from exosmc.plant.integrators import rk4_step, rk4_step_forced
from exosmc.plant.parts import perturbation


class KernelStepper:
    """Advances a plant given as a :class:`~exosmc.plant.kernels.PlantKernel` from sample k to
    k + 1 with ``substeps`` RK4 steps, with the compiled closed loop's kernels and blocks.

    Parameters
    ----------
    kernel : PlantKernel
    times : (m,) s
        The sample times t_k (uniform).
    substeps : int
        RK4 steps per sample.
    """

    #: Samples per tau_p block (the compiled loop's, so both form the same numbers).
    BLOCK = perturbation.BLOCK

    def __init__(self, kernel, times: np.ndarray, substeps: int):
        self._kernel = kernel
        self._times = np.ascontiguousarray(times, dtype=float)
        self._substeps = substeps
        dt = float(self._times[1] - self._times[0]) if len(self._times) > 1 else 0.0
        self._h = dt / substeps
        n = kernel.model.shape[0] - 1
        self._stages = np.zeros((self.BLOCK * substeps, 3, n))
        self._work = np.zeros(kernels.workspace_size(n))
        self._block = -1
        self._held = np.zeros((1, 3, n))

    def advance(self, k: int, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, stage_tau=None):
        """(q, dq) at sample k + 1 (new arrays) from (q, dq) at sample k under the torque tau (n,)
        N m held, or ``stage_tau`` (substeps, 3, n) N m at every stage (an actuator whose torque
        moves within the sample)."""
        block = k // self.BLOCK
        if block != self._block:
            first = block * self.BLOCK
            count = min(self.BLOCK, len(self._times) - 1 - first)
            perturbation.perturbation_block(*self._kernel.perturbation, self._times, first, count, self._h,
                                            self._substeps, self._stages)
            self._block = block
        q, dq = np.array(q, dtype=float), np.array(dq, dtype=float)  # stepped in place
        if stage_tau is None:
            self._held[0] = tau
            stage_tau, one = self._held, True
        else:
            one = False
        pk, stages, work, h = self._kernel, self._stages, self._work, self._h
        base = (k - block * self.BLOCK) * self._substeps
        for j in range(self._substeps):
            kernels.rk4_plant_step(pk.model, pk.friction, pk.stops, q, dq, stage_tau[0 if one else j],
                                   stages[base + j], h, work)
        return q, dq


class Stepper:
    """Advances the state of ``plant`` from sample k to k + 1 with ``substeps`` RK4 steps.

    tau_p is sampled a block of :attr:`BLOCK` samples at a time, as the run reaches it: the memory
    held does not grow with the run's length and a long run starts at once.

    Parameters
    ----------
    plant : exosmc.plant.Plant
    times : (m,) s
        The sample times t_k (uniform).
    substeps : int
        RK4 steps per sample.
    """

    #: Samples whose Runge-Kutta stage torques are sampled together.
    BLOCK = 2048

    def __init__(self, plant, times: np.ndarray, substeps: int):
        self._forced = plant.forced_acceleration_unchecked
        self._substeps = substeps
        self._times = np.asarray(times, dtype=float)
        dt = float(self._times[1] - self._times[0]) if len(self._times) > 1 else 0.0
        self._h = dt / substeps
        self._sample = plant.external_torques if plant.external_torques(self._times[:0]) is not None else None
        self._block, self._stage = -1, None

    def _sample_block(self, block: int) -> None:
        """The stage torques of samples [block * BLOCK, (block + 1) * BLOCK), as row views."""
        h, first = self._h, block * self.BLOCK
        times = self._times[first:min(first + self.BLOCK, len(self._times) - 1)]
        start = (times[:, None] + np.arange(self._substeps)[None, :] * h).reshape(-1)  # t_k + j h
        stages = np.concatenate([start, start + 0.5 * h, start + h])
        unique, where = np.unique(stages, return_inverse=True)  # a step's end is mostly the next's start
        rows = list(self._sample(unique))
        self._stage = [[rows[i] for i in part] for part in np.split(where.reshape(-1), 3)]
        self._block = block

    def advance(self, k: int, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, stage_tau=None):
        """(q, dq) at sample k + 1 from (q, dq) at sample k under the held torque tau (n,) N m
        (a Python plant takes an actuator's sample average, not its stage torques)."""
        h, forced = self._h, self._forced
        if self._sample is None:
            for _ in range(self._substeps):
                q, dq = rk4_step_forced(forced, q, dq, tau, tau, tau, h)
            return q, dq
        block = k // self.BLOCK
        if block != self._block:
            self._sample_block(block)
        start, mid, end = self._stage
        base = (k - block * self.BLOCK) * self._substeps
        for j in range(self._substeps):
            i = base + j
            q, dq = rk4_step_forced(forced, q, dq, tau + start[i], tau + mid[i], tau + end[i], h)
        return q, dq


class PlainStepper:
    """The textbook stepper for any plant seen only through ``acceleration(t, q, dq, tau)``: RK4
    evaluating the plant at every stage (the reference the fast :class:`Stepper` is tested against)."""

    def __init__(self, plant, times: np.ndarray, substeps: int):
        self._acceleration = plant.acceleration
        self._times = np.asarray(times, dtype=float)
        self._substeps = substeps
        self._h = float(self._times[1] - self._times[0]) / substeps if len(self._times) > 1 else 0.0

    def advance(self, k: int, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, stage_tau=None):
        """(q, dq) at sample k + 1, as :meth:`Stepper.advance`."""
        t0 = self._times[k]
        for j in range(self._substeps):
            q, dq = rk4_step(self._acceleration, t0 + j * self._h, q, dq, tau, self._h)
        return q, dq
