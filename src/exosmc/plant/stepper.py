"""Fixed-step integration of a plant over a run's sample grid, torque held (zero-order hold).

The plant's time-only torques (tau_p) are a known function of time: the stepper samples them ahead,
vectorised, a block of samples at a time, at every Runge-Kutta stage time, formed with the same floating-point operations as
:func:`rk4_step` forms them, instead of inside each stage. The result equals the plain loop's
(``rk4_step`` with ``plant.acceleration``) bit for bit (tested).
"""

from __future__ import annotations

import numpy as np

from exosmc.plant.integrators import rk4_step, rk4_step_forced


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

    def advance(self, k: int, q: np.ndarray, dq: np.ndarray, tau: np.ndarray):
        """(q, dq) at sample k + 1 from (q, dq) at sample k under the held torque tau (n,) N m."""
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

    def advance(self, k: int, q: np.ndarray, dq: np.ndarray, tau: np.ndarray):
        """(q, dq) at sample k + 1, as :meth:`Stepper.advance`."""
        t0 = self._times[k]
        for j in range(self._substeps):
            q, dq = rk4_step(self._acceleration, t0 + j * self._h, q, dq, tau, self._h)
        return q, dq
