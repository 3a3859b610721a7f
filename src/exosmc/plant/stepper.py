"""Fixed-step integration of a plant over a run's sample grid, torque held (zero-order hold).

The plant's time-only torques (tau_p) are a known function of time: the stepper samples them once,
vectorised, at every Runge-Kutta stage time, formed with the same floating-point operations as
:func:`rk4_step` forms them, instead of inside each stage. The result equals the plain loop's
(``rk4_step`` with ``plant.acceleration``) bit for bit (tested).
"""

from __future__ import annotations

import numpy as np

from exosmc.plant.integrators import rk4_step, rk4_step_forced


class Stepper:
    """Advances the state of ``plant`` from sample k to k + 1 with ``substeps`` RK4 steps.

    Parameters
    ----------
    plant : exosmc.plant.Plant
    times : (m,) s
        The sample times t_k (uniform).
    substeps : int
        RK4 steps per sample.
    """

    def __init__(self, plant, times: np.ndarray, substeps: int):
        self._forced = plant.forced_acceleration_unchecked
        self._substeps = substeps
        times = np.asarray(times, dtype=float)
        dt = float(times[1] - times[0]) if len(times) > 1 else 0.0
        self._h = dt / substeps
        self._stage = None
        if len(times) > 1:
            h = self._h
            start = (times[:-1, None] + np.arange(substeps)[None, :] * h).reshape(-1)  # t_k + j h
            stages = np.concatenate([start, start + 0.5 * h, start + h])
            unique, where = np.unique(stages, return_inverse=True)  # a step's end is mostly the next's start
            sampled = plant.external_torques(unique)
            if sampled is not None:
                rows = list(sampled)
                self._stage = [[rows[i] for i in part] for part in np.split(where.reshape(-1), 3)]

    def advance(self, k: int, q: np.ndarray, dq: np.ndarray, tau: np.ndarray):
        """(q, dq) at sample k + 1 from (q, dq) at sample k under the held torque tau (n,) N m."""
        h, forced = self._h, self._forced
        if self._stage is None:
            for _ in range(self._substeps):
                q, dq = rk4_step_forced(forced, q, dq, tau, tau, tau, h)
            return q, dq
        start, mid, end = self._stage
        for j in range(self._substeps):
            i = k * self._substeps + j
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
