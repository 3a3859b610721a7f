"""A Kalman filter on a constant-acceleration model per joint, its steady-state gain precomputed.

Per joint, the state x = (q, dq, ddq) and the measurement y_k = q_m,k (the encoder's)::

    x_k+1 = F x_k + w_k,   F = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]]
    y_k   = H x_k + v_k,   H = [1, 0, 0]

with w the continuous white-noise jerk model of intensity q (Bar-Shalom, Li and Kirubarajan 2001,
"Estimation with Applications to Tracking and Navigation", section 6.2.3)::

    Q = q [[T^5/20, T^4/8, T^3/6], [T^4/8, T^3/3, T^2/2], [T^3/6, T^2/2, T]]

Each sample: predict x^- = F x, then update x = x^- + K (y_k - x^-_0), with K the steady-state
gain K = P H^T (H P H^T + R)^-1, P the prior covariance solving the discrete algebraic Riccati
equation (SciPy's ``solve_discrete_are``), computed once per run, not at each sample. The
controller gets x_1 (the velocity, from y_0 .. y_k); x_2 is the acceleration estimate.

The noise rule
--------------
- Measurement: R = sigma^2 + step^2 / 12, the encoder's noise variance plus the variance of its
  quantisation (uniform over one step), at least (1e-9 rad)^2 (an exact encoder).
- Process: q = J^2 T, so that the acceleration changes over a period by about J T (the cited
  section's rule: sqrt(q T) of the order of the largest change of the acceleration in a period),
  with J_i = ``kalman_margin`` x max_j max_t |q_d,j^(3)(t)|, the largest jerk of the task's
  reference over its joints, the same for every joint, at least :data:`JERK_FLOOR` (the margin,
  default 1000, and the one bound for all joints as in :mod:`~exosmc.sim.estimators.levant`, point
  3: with each joint's own, the wrist's filter was too slow and the runs stopped at its speed limit).
- Start: x_0 = (y_0, 0, 0) (the arm at rest); the filter runs at its steady-state gain from the
  first sample on.
"""

from __future__ import annotations

import numpy as np

from exosmc.jit import compile_kernel
from exosmc.packing import table
from exosmc.sim.encoder import encoder_stage
from exosmc.sim.estimators.bounds import derivative_bound
from exosmc.sim.slots import SENSOR_SIGNATURE

#: The smallest jerk bound the rule gives, rad/s^3.
JERK_FLOOR = 1.0
#: The smallest measurement noise standard deviation, rad.
NOISE_FLOOR = 1e-9
#: Most steps of the covariance recursion that polish the Riccati solver's gain.
POLISH_ITERATIONS = 100_000


def transition(dt: float) -> np.ndarray:
    """F, (3, 3)."""
    return np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])


def process_noise(dt: float, intensity: float) -> np.ndarray:
    """Q of the white-noise jerk model, (3, 3)."""
    return intensity * np.array([[dt**5 / 20.0, dt**4 / 8.0, dt**3 / 6.0],
                                 [dt**4 / 8.0, dt**3 / 3.0, dt**2 / 2.0],
                                 [dt**3 / 6.0, dt**2 / 2.0, dt]])


def steady_state_gain(dt: float, intensity: float, variance: float) -> np.ndarray:
    """K (3,) of the filter with process noise intensity ``intensity`` (rad^2/s^5) and measurement
    variance ``variance`` (rad^2)."""
    from scipy.linalg import solve_discrete_are

    F, Q = transition(dt), process_noise(dt, intensity)
    P = solve_discrete_are(F.T, np.array([[1.0], [0.0], [0.0]]), Q, np.array([[variance]]))
    # The solver's P is right to about 1e-11 of itself, its gain to about 1e-9 where Q is tiny
    # against R: the covariance recursion, started from it, polishes the gain to its fixed point.
    gain = P[:, 0] / (P[0, 0] + variance)
    for _ in range(POLISH_ITERATIONS):
        P = F @ (P - np.outer(gain, P[0])) @ F.T + Q
        polished = P[:, 0] / (P[0, 0] + variance)
        if np.allclose(polished, gain, rtol=1e-15, atol=0.0):
            return polished
        gain = polished
    return gain


def kalman_kernel(gain, state, dt, y, dq_out):
    """One sample of the filter per joint: predict, update with the measured ``y`` (n,) rad, and
    write the velocity estimate into ``dq_out`` (n,) rad/s.

    gain : (3, n) K of each joint (column). state : (3n + 1,): (q, dq, ddq) of joint i at
    [3i, 3i + 3), then 1.0 once a sample has been seen. dt : T, s."""
    n = y.shape[0]
    started = state[3 * n] > 0.0
    for i in range(n):
        b = 3 * i
        if started:
            state[b] = state[b] + dt * state[b + 1] + 0.5 * dt * dt * state[b + 2]
            state[b + 1] = state[b + 1] + dt * state[b + 2]
            innovation = y[i] - state[b]
            state[b] = state[b] + gain[0, i] * innovation
            state[b + 1] = state[b + 1] + gain[1, i] * innovation
            state[b + 2] = state[b + 2] + gain[2, i] * innovation
        else:
            state[b] = y[i]
            state[b + 1] = 0.0
            state[b + 2] = 0.0
        dq_out[i] = state[b + 1]
    state[3 * n] = 1.0


kalman_kernel = compile_kernel(kalman_kernel)


def kalman_slot(params, state, k, t, dt, q, dq, q_out, dq_out):
    """The sensor slot: the encoders for the position (tables 0-2, state [0, 2n + 1)), then
    :func:`kalman_kernel` (table 3, the rest of the state) for the velocity."""
    rest = encoder_stage(params, state, k, t, dt, q, dq, q_out, dq_out)
    kalman_kernel(table(params, 3), rest, dt, q_out, dq_out)


kalman_slot = compile_kernel(kalman_slot, SENSOR_SIGNATURE)


def design(sensor, run) -> tuple[np.ndarray, int]:
    """(gain table (3, n), state size) for ``run`` by the noise rule of the module docstring."""
    jerk = np.full(run.n, max(sensor.kalman_margin * derivative_bound(run.reference, run.dt, 3).max(), JERK_FLOOR))
    variance = max(sensor.noise_std**2 + sensor.step**2 / 12.0, NOISE_FLOOR**2)
    gains = np.array([steady_state_gain(run.dt, j * j * run.dt, variance) for j in jerk]).T
    return np.ascontiguousarray(gains), 3 * run.n + 1
